//! The reconstruction of a recording with every solver: the output schema round trip,
//! ground-truth errors, parallel runs equal to sequential ones, chunked warm runs, and bad
//! input (options out of range, a basis or model for another arm, a recording for another
//! arm, NaN frames).

mod common;

use common::*;
use fastrod_core::{Arm, LinearStrainMap};
use fastrod_io::{MarkerRecording, Reconstruction};
use std::sync::Arc;

use fastrod_solve::{
    Basis, FbOptions, Inputs, LmOptions, ReconstructOptions, SolveError, SolverKind,
    check_recording, reconstruct,
};

/// A BR2 recording of a slow motion with ground truth, and a basis of 3 cosine modes per
/// curvature (p = 9).
struct Br2 {
    arm: Arm,
    rec: MarkerRecording,
    map: LinearStrainMap,
    basis: Basis,
}

impl Br2 {
    fn new(frames: usize) -> Br2 {
        let arm = Arm::preset("br2").unwrap();
        let strains = trajectory(&arm, frames, 11);
        let rec = recording(&arm, &strains, (0.002, 0.01), 12);
        let map = cosine_basis(&arm, 3);
        let basis = Basis::new(&arm, &map).unwrap();
        Br2 {
            arm,
            rec,
            map,
            basis,
        }
    }

    /// The arm and the basis, no network.
    fn inputs(&self) -> Inputs {
        Inputs {
            arm: self.arm.clone(),
            basis: Some(self.basis.clone()),
            guess: None,
        }
    }
}

/// The settings of `solver` with the fast FB and `edit` applied.
fn options(solver: SolverKind, edit: impl FnOnce(&mut ReconstructOptions)) -> ReconstructOptions {
    let mut o = ReconstructOptions::new(solver);
    o.frame.fb = fast_fb();
    if solver == SolverKind::NnMap {
        // the MAP refinement: the reference noise, a unit Gaussian prior on the 9 coefficients
        o.frame.map.noise = Some(fastrod_core::MarkerNoise::REFERENCE);
        o.frame.map.prior = Some(Arc::new(
            fastrod_solve::CoefficientPrior::diagonal(vec![0.0; 9], &[1.0; 9]).unwrap(),
        ));
    }
    edit(&mut o);
    o
}

fn fast_fb() -> FbOptions {
    FbOptions {
        max_iterations: 300,
        ..FbOptions::default()
    }
}

#[test]
fn every_solver_writes_the_reconstruction_schema() {
    let br2 = Br2::new(6);
    let rec = &br2.rec;
    let guess = LinearGuess::fit(&br2.arm, &br2.map, 400, 1);
    let inputs = Inputs {
        guess: Some(Arc::new(guess)),
        ..br2.inputs()
    };
    let dir = tempfile::tempdir().unwrap();
    for solver in SolverKind::ALL {
        let o = options(solver, |_| {});
        let out = reconstruct(&inputs, rec, &o).unwrap();
        eprintln!("{}", out.summary.report());
        let r = &out.reconstruction;
        assert_eq!(r.frames.len(), 6);
        assert_eq!(r.solver, solver.name());
        let p = if solver.needs_basis() { 9 } else { 0 };
        assert!(
            r.frames
                .iter()
                .all(|f| f.coefficients.len() == p && !f.flagged)
        );
        assert!(
            r.frames
                .iter()
                .all(|f| f.objective.is_finite() && f.latency_s > 0.0)
        );
        if solver != SolverKind::Nn {
            assert!(r.frames.iter().all(|f| f.iterations > 0));
        }
        let t = out.summary.truth.expect("ground truth");
        assert!(t.centreline.mean.is_finite() && t.kappa_rms.is_finite() && t.nu_rms.is_nan());
        let path = dir.path().join(format!("{}.npz", solver.name()));
        r.write_npz(&path).unwrap();
        let back = Reconstruction::read_npz(&path).unwrap();
        assert_eq!(back.frames.len(), 6);
        assert_eq!(back.solver, solver.name());
        for (a, b) in back.frames.iter().zip(&r.frames) {
            assert_eq!(a.objective, b.objective);
            assert_eq!(a.iterations, b.iterations);
        }
    }
}

#[test]
fn parallel_and_chunked_runs_match_the_sequential_one() {
    let br2 = Br2::new(10);
    let (rec, inputs) = (&br2.rec, br2.inputs());
    // cold solvers: frames are independent
    for solver in [SolverKind::Lm, SolverKind::Fb] {
        let o = options(solver, |o| o.frame.warm_start = false);
        let par = reconstruct(&inputs, rec, &o).unwrap();
        let mut one_thread = o.clone();
        one_thread.recording.parallel = false;
        let seq = reconstruct(&inputs, rec, &one_thread).unwrap();
        for (a, b) in par
            .reconstruction
            .frames
            .iter()
            .zip(&seq.reconstruction.frames)
        {
            assert_eq!(a.objective, b.objective, "{solver}");
            assert_eq!(a.strain, b.strain, "{solver}");
        }
    }
    // warm: in order by default; chunks of 5 start cold at frames 0 and 5
    let seq = reconstruct(&inputs, rec, &options(SolverKind::Lm, |_| {})).unwrap();
    let chunked = reconstruct(
        &inputs,
        rec,
        &options(SolverKind::Lm, |o| o.recording.chunk = 5),
    )
    .unwrap();
    let cold = reconstruct(
        &inputs,
        rec,
        &options(SolverKind::Lm, |o| o.frame.warm_start = false),
    )
    .unwrap();
    let (s, c, k) = (
        &seq.reconstruction.frames,
        &chunked.reconstruction.frames,
        &cold.reconstruction.frames,
    );
    assert_eq!(c[5].iterations, k[5].iterations);
    assert_eq!(c[3].iterations, s[3].iterations);
    let warm_iterations: u32 = s[1..].iter().map(|f| f.iterations).sum();
    let cold_iterations: u32 = k[1..].iter().map(|f| f.iterations).sum();
    assert!(warm_iterations < cold_iterations);
    // the same optimum either way
    for t in 0..10 {
        assert!((s[t].objective / c[t].objective - 1.0).abs() < 1e-6);
    }
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    let br2 = Br2::new(4);
    let (rec, inputs) = (&br2.rec, br2.inputs());
    let lm = options(SolverKind::Lm, |_| {});
    // settings out of range
    for (o, needle) in [
        (
            options(SolverKind::Lm, |o| o.frame.lm.max_iterations = 0),
            "`ReconstructorOptions::lm.max_iterations`",
        ),
        (
            options(SolverKind::Lm, |o| o.frame.refine.tolerance = 2.0),
            "`ReconstructorOptions::refine.tolerance`",
        ),
        (
            options(SolverKind::Lm, |o| o.frame.fb.step = -0.5),
            "`ReconstructorOptions::fb.step`",
        ),
    ] {
        let e = reconstruct(&inputs, rec, &o).unwrap_err();
        assert!(
            matches!(e, SolveError::InvalidOption { .. }) && e.to_string().contains(needle),
            "{e}"
        );
    }
    // lm without a basis
    let e = reconstruct(
        &Inputs {
            basis: None,
            ..inputs.clone()
        },
        rec,
        &lm,
    )
    .unwrap_err();
    assert!(
        matches!(e, SolveError::MissingInput { .. }) && e.to_string().contains("`Inputs::basis`"),
        "{e}"
    );
    // a basis made for another arm
    let octopus = Arm::preset("octopus").unwrap();
    let other = Basis::new(&octopus, &cosine_basis(&octopus, 2)).unwrap();
    let e = reconstruct(
        &Inputs {
            basis: Some(other),
            ..inputs.clone()
        },
        rec,
        &lm,
    )
    .unwrap_err();
    assert!(matches!(e, SolveError::BasisMismatch { .. }), "{e}");
    // a network made for another arm
    let guess = LinearGuess::fit(&octopus, &cosine_basis(&octopus, 2), 100, 1);
    let nn = options(SolverKind::Nn, |_| {});
    let e = reconstruct(
        &Inputs {
            guess: Some(Arc::new(guess)),
            ..inputs.clone()
        },
        rec,
        &nn,
    )
    .unwrap_err();
    assert!(
        matches!(e, SolveError::BasisMismatch { .. }) && e.to_string().contains("octopus"),
        "{e}"
    );
    // a recording for another arm (marker layout)
    let e = reconstruct(
        &Inputs::with_arm(octopus),
        rec,
        &options(SolverKind::LmFull, |_| {}),
    )
    .unwrap_err();
    assert!(
        matches!(e, SolveError::RecordingMismatch { .. }) && e.to_string().contains("markers"),
        "{e}"
    );
    // a NaN in a valid marker, named by frame
    let mut bad = rec.clone();
    bad.frames[2].lab_from_material[1].0[0][0] = f64::NAN;
    let e = check_recording(&br2.arm, &bad).unwrap_err();
    assert!(matches!(e, SolveError::Frame { frame: 2, .. }), "{e}");
    let e = reconstruct(&inputs, &bad, &lm).unwrap_err();
    assert!(
        e.to_string().starts_with("frame 2:") && e.to_string().contains("NaN"),
        "{e}"
    );
    // FB diverging on a frame is reported with its frame
    let wild = options(SolverKind::Fb, |o| o.frame.fb.step = 64.0);
    let e = reconstruct(&inputs, rec, &wild).unwrap_err();
    assert!(e.to_string().contains("`FbOptions::step`"), "{e}");
    // the solver names parse and refuse
    assert_eq!("nn+lm".parse::<SolverKind>().unwrap(), SolverKind::NnLm);
    assert!(
        "lbfgs"
            .parse::<SolverKind>()
            .unwrap_err()
            .contains("lm-full")
    );
}

#[test]
fn covariance_per_frame_when_asked() {
    let br2 = Br2::new(3);
    let (rec, inputs) = (&br2.rec, br2.inputs());
    let o = options(SolverKind::Lm, |o| o.frame.lm.covariance = true);
    let out = reconstruct(&inputs, rec, &o).unwrap();
    let cov = out.covariance.expect("covariances");
    assert_eq!(cov.len(), 3);
    assert!(
        cov.iter()
            .all(|c| c.len() == 81 && c[0] > 0.0 && c.iter().all(|v| v.is_finite()))
    );
    let none = reconstruct(&inputs, rec, &options(SolverKind::Lm, |_| {})).unwrap();
    assert!(none.covariance.is_none() && none.variance.is_none());
    // lm-full: the strains' variances instead
    let full = reconstruct(
        &inputs,
        rec,
        &options(SolverKind::LmFull, |o| o.frame.lm.covariance = true),
    )
    .unwrap();
    assert!(full.covariance.is_none());
    let var = full.variance.expect("variances");
    let big_n = fastrod_solve::FullLm::new(&inputs.arm, LmOptions::default())
        .unwrap()
        .variables();
    assert_eq!(var.len(), 3);
    assert!(
        var.iter()
            .all(|v| v.len() == big_n && v.iter().all(|x| x.is_finite() && *x > 0.0))
    );
}

/// Regression: at the jump between two runs of a recording, warm `lm` in a PCA basis
/// slid from the previous answer into a coiled rod (`|c| ≈ 3000`, `J` 700× the cold
/// answer's) and the warm chain stayed there for the rest of the run; a warm frame now
/// starts from whichever of the previous answer and the cold start fits it better.
#[test]
fn warm_solvers_recover_at_a_jump_between_runs() {
    use fastrod_learn::synthetic::br2_like;
    let arm = Arm::preset("br2").unwrap();
    let basis = Basis::new(&arm, br2_pca_basis(&arm).map()).unwrap();
    let full = MarkerRecording::from_dataset(&br2_like(&arm, 4, 50, 99), &HELD_OUT_NOISE, 7);
    // the last frames of run 2 and the first of run 3
    let mut rec = full.clone();
    rec.frames = full.frames[90..110].to_vec();
    rec.time = full.time[90..110].to_vec();
    rec.truth = full.truth.as_ref().map(|t| t[90..110].to_vec());
    let inputs = Inputs::with_basis(basis);
    for solver in [SolverKind::Lm, SolverKind::LmFull] {
        let warm = reconstruct(&inputs, &rec, &ReconstructOptions::new(solver)).unwrap();
        let cold = reconstruct(
            &inputs,
            &rec,
            &options(solver, |o| o.frame.warm_start = false),
        )
        .unwrap();
        for (t, (w, c)) in warm
            .reconstruction
            .frames
            .iter()
            .zip(&cold.reconstruction.frames)
            .enumerate()
        {
            assert!(
                w.objective <= 1.01 * c.objective,
                "{solver} frame {t}: warm J {} vs cold {}",
                w.objective,
                c.objective
            );
        }
    }
}
