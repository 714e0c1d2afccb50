//! The per-frame paths allocate nothing once their solver is made: basis LM, full-strain
//! LM, FB, and the one-frame reconstructor with every solver (network + refinement with an
//! occluded marker, the uncertainty, frames from flat arrays), counted by a global
//! allocator.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use std::sync::Arc;

use common::*;
use fastrod_core::MarkerNoise;
use fastrod_core::{Arm, InitialGuess};
use fastrod_solve::{
    Basis, BasisLm, CoefficientPrior, FbOptions, FilterOptions, ForwardBackward, FullLm, Inputs,
    LmOptions, ProcessNoise, Reconstructor, ReconstructorOptions, SolverKind, Temporal,
};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

/// The MAP refinement's prior, noise and process noise (unit Gaussians, the reference noise).
fn map_inputs(options: ReconstructorOptions) -> ReconstructorOptions {
    let p = 4 * 6;
    let mut identity = vec![0.0; p * p];
    for j in 0..p {
        identity[j * p + j] = 1.0;
    }
    let process = ProcessNoise::new(identity.clone(), identity, 0.01).unwrap();
    options
        .with_noise(Some(MarkerNoise::REFERENCE))
        .with_prior(Some(Arc::new(
            CoefficientPrior::diagonal(vec![0.0; p], &vec![1.0; p]).unwrap(),
        )))
        .with_filter(FilterOptions {
            process: Some(Arc::new(process)),
            ..FilterOptions::default()
        })
}

#[test]
fn per_frame_solves_do_not_allocate() {
    let arm = Arm::preset("octopus").unwrap();
    let map = cosine_basis(&arm, 4);
    let basis = Basis::new(&arm, &map).unwrap();
    let strains = trajectory(&arm, 60, 4);
    let rec = recording(&arm, &strains[..4], (0.002, 0.01), 5);
    let guess = LinearGuess::fit(&arm, &map, 200, 2);
    let mut lm = BasisLm::new(
        &basis,
        LmOptions {
            huber: Some(0.02),
            covariance: true,
            ..LmOptions::default()
        },
    )
    .unwrap();
    let mut full = FullLm::new(&arm, LmOptions::default()).unwrap();
    let mut full_variance = FullLm::new(
        &arm,
        LmOptions {
            covariance: true,
            ..LmOptions::default()
        },
    )
    .unwrap();
    let mut zv = arm.rest_strain().clone();
    let mut fb = ForwardBackward::new(
        &arm,
        FbOptions {
            max_iterations: 50,
            ..FbOptions::default()
        },
    )
    .unwrap();
    let guess: Arc<dyn InitialGuess> = Arc::new(guess);
    let inputs = Inputs {
        arm: arm.clone(),
        basis: Some(basis.clone()),
        guess: Some(guess),
    };
    let mut refiner =
        Reconstructor::new(inputs.clone(), ReconstructorOptions::new(SolverKind::NnLm)).unwrap();
    // every solver through the reconstructor, with the uncertainty where there is one
    let mut reconstructors: Vec<Reconstructor> = SolverKind::ALL
        .into_iter()
        .map(|solver| {
            let options = ReconstructorOptions::new(solver)
                .with_covariance(solver != SolverKind::Nn && solver != SolverKind::Fb)
                .with_fb(FbOptions {
                    max_iterations: 50,
                    ..FbOptions::default()
                });
            Reconstructor::new(inputs.clone(), map_inputs(options)).unwrap()
        })
        .collect();
    assert!(reconstructors.last().unwrap().filter().is_none());
    // and the MAP refinement tracked by the temporal filter
    reconstructors.push(
        Reconstructor::new(
            inputs.clone(),
            map_inputs(
                ReconstructorOptions::new(SolverKind::NnMap)
                    .with_covariance(true)
                    .with_temporal(Temporal::Filter),
            ),
        )
        .unwrap(),
    );
    assert!(reconstructors.last().unwrap().filter().is_some());
    // a frame as flat arrays (positions, directors as rows, NaN for an occluded marker)
    let m = arm.marker_count();
    let mut position = vec![0.0; 3 * m];
    let mut director = vec![0.0; 9 * m];
    for (i, (x, r)) in rec.frames[2]
        .position
        .iter()
        .zip(&rec.frames[2].lab_from_material)
        .enumerate()
    {
        position[3 * i..3 * i + 3].copy_from_slice(&x.0);
        for a in 0..3 {
            director[9 * i + 3 * a..9 * i + 3 * a + 3].copy_from_slice(&r.column(a).0);
        }
    }
    position[3] = f64::NAN;
    let mut c = vec![0.0; map.parameters()];
    let mut z = arm.rest_strain().clone();
    let mut w = arm.rest_strain().clone();
    let mut occluded = rec.frames[3].clone();
    occluded.valid[2] = false;
    // first use: buffers settle
    lm.solve(&rec.frames[0], &mut c).unwrap();
    full.solve(&rec.frames[0], &mut z).unwrap();
    full_variance.solve(&rec.frames[0], &mut zv).unwrap();
    fb.solve(&rec.frames[0], &mut w).unwrap();
    refiner.reconstruct(&rec.frames[0]).unwrap();
    refiner.reconstruct(&occluded).unwrap();
    for r in &mut reconstructors {
        r.reconstruct(&rec.frames[0]).unwrap();
        r.reconstruct(&occluded).unwrap();
        r.reconstruct_arrays(&position, &director, None).unwrap();
    }
    for f in &rec.frames[1..] {
        assert_eq!(
            count(|| {
                lm.solve(f, &mut c).unwrap();
            }),
            0,
            "basis LM"
        );
        assert_eq!(
            count(|| {
                full.solve(f, &mut z).unwrap();
            }),
            0,
            "full-strain LM"
        );
        assert_eq!(
            count(|| {
                full_variance.solve(f, &mut zv).unwrap();
            }),
            0,
            "full-strain LM with variances"
        );
        assert_eq!(
            count(|| {
                fb.solve(f, &mut w).unwrap();
            }),
            0,
            "FB"
        );
        assert_eq!(
            count(|| {
                refiner.reconstruct(f).unwrap();
            }),
            0,
            "nn+lm"
        );
        for r in &mut reconstructors {
            assert_eq!(
                count(|| {
                    r.reconstruct(f).unwrap();
                }),
                0,
                "{}",
                r.solver()
            );
        }
    }
    assert_eq!(
        count(|| {
            refiner.reconstruct(&occluded).unwrap();
        }),
        0,
        "occluded"
    );
    for r in &mut reconstructors {
        let solver = r.solver();
        assert_eq!(
            count(|| {
                let result = r.reconstruct_arrays(&position, &director, None).unwrap();
                assert_eq!(result.flagged(), solver == SolverKind::Nn);
            }),
            0,
            "{solver} from arrays"
        );
        if matches!(
            solver,
            SolverKind::NnLm | SolverKind::NnMap | SolverKind::Lm
        ) {
            assert!(r.result().covariance().is_some() && r.result().information().is_some());
        }
    }
    // a wild marker: the outlier test rejects it and solves the frame again (saved and
    // restored warm state, the filter's too), still without allocating
    let mut wild = rec.frames[3].clone();
    wild.position[5] += fastrod_core::Vec3::new(1.0, 0.0, 0.0);
    for r in &mut reconstructors {
        let solver = r.solver();
        assert_eq!(
            count(|| {
                r.reconstruct(&wild).unwrap();
            }),
            0,
            "{solver} with a wild marker"
        );
        if matches!(solver, SolverKind::NnLm | SolverKind::NnMap) {
            assert_eq!(r.result().rejected(), 1, "{solver}");
        }
    }
    let full = &reconstructors[4];
    assert_eq!(full.solver(), SolverKind::LmFull);
    assert!(full.result().strain_variance().is_some());
}
