//! The one-frame reconstructor as a stream would use it: the constructors and their default
//! solvers, warm start across calls and `reset`, forks, occluded and all-masked frames,
//! frames from flat arrays, the options (`η`, covariance and information), and bad frames
//! named by their index in the stream.

mod common;

use std::sync::Arc;

use common::*;
use fastrod_core::{Arm, FrameError, InitialGuess, MarkerFrame};
use fastrod_solve::{
    Basis, FrameStatus, Inputs, MarkerStatus, Reconstructor, ReconstructorOptions, SolveError,
    SolverKind,
};

/// A BR2 sequence with noise, a cosine basis (p = 9) and a linear guess on it.
struct Case {
    arm: Arm,
    frames: Vec<MarkerFrame>,
    inputs: Inputs,
}

fn case(frames: usize) -> Case {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_basis(&arm, 3);
    let strains = trajectory(&arm, frames, 21);
    let rec = recording(&arm, &strains, (0.002, 0.01), 22);
    let guess: Arc<dyn InitialGuess> = Arc::new(LinearGuess::fit(&arm, &map, 400, 3));
    let inputs = Inputs {
        arm: arm.clone(),
        basis: Some(Basis::new(&arm, &map).unwrap()),
        guess: Some(guess),
    };
    Case {
        arm,
        frames: rec.frames,
        inputs,
    }
}

#[test]
fn constructors_pick_the_best_solver_their_inputs_allow() {
    let c = case(2);
    let best = |inputs: Inputs| {
        Reconstructor::new(inputs, ReconstructorOptions::default())
            .unwrap()
            .solver()
    };
    assert_eq!(best(c.inputs.clone()), SolverKind::NnLm);
    let basis = c.inputs.basis.clone().unwrap();
    assert_eq!(best(Inputs::with_basis(basis.clone())), SolverKind::Lm);
    assert_eq!(best(Inputs::with_arm(c.arm.clone())), SolverKind::LmFull);
    let guess = c.inputs.guess.clone().unwrap();
    let r = Reconstructor::with_guess(guess, ReconstructorOptions::new(SolverKind::Lm)).unwrap();
    assert_eq!((r.solver(), r.parameters()), (SolverKind::Lm, 9));
    let r = Reconstructor::with_basis(basis, ReconstructorOptions::new(SolverKind::Fb)).unwrap();
    assert_eq!((r.solver(), r.parameters()), (SolverKind::Fb, 0));
    // a solver the inputs cannot serve
    for solver in [SolverKind::Nn, SolverKind::NnLm, SolverKind::Lm] {
        let e =
            Reconstructor::with_arm(c.arm.clone(), ReconstructorOptions::new(solver)).unwrap_err();
        assert!(
            matches!(e, SolveError::MissingInput { .. }),
            "{solver}: {e}"
        );
    }
    // a network for another arm
    let octopus = Arm::preset("octopus").unwrap();
    let other = LinearGuess::fit(&octopus, &cosine_basis(&octopus, 2), 50, 1);
    let e = Reconstructor::new(
        Inputs {
            guess: Some(Arc::new(other)),
            ..c.inputs.clone()
        },
        ReconstructorOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, SolveError::BasisMismatch { .. }), "{e}");
}

#[test]
fn warm_start_carries_across_calls_and_reset_forgets_it() {
    // a slow motion: consecutive frames close to each other
    let c = case(60);
    // lm converges: the warm start saves iterations; lm-full and FB stop at their caps
    // from either start on these noisy frames: their warm start shows in J
    for solver in [SolverKind::Lm, SolverKind::LmFull, SolverKind::Fb] {
        let options = ReconstructorOptions::new(solver).with_fb(fastrod_solve::FbOptions {
            max_iterations: 200,
            ..fastrod_solve::FbOptions::default()
        });
        let mut warm = Reconstructor::new(c.inputs.clone(), options.clone()).unwrap();
        let mut cold =
            Reconstructor::new(c.inputs.clone(), options.clone().with_warm_start(false)).unwrap();
        let (mut warm_iterations, mut cold_iterations) = (0, 0);
        let (mut warm_j, mut cold_j) = (0.0, 0.0);
        for f in &c.frames[..6] {
            let (w, k) = (warm.reconstruct(f).unwrap(), cold.reconstruct(f).unwrap());
            warm_iterations += w.iterations;
            cold_iterations += k.iterations;
            warm_j += w.objective();
            cold_j += k.objective();
        }
        eprintln!(
            "{solver}: warm {warm_iterations} iterations, J {warm_j:.6e}; cold {cold_iterations}, J {cold_j:.6e}"
        );
        if solver == SolverKind::Lm {
            assert!(warm_iterations < cold_iterations, "{solver}");
        } else {
            assert!(warm_j < cold_j, "{solver}");
        }
        // after reset the next frame is solved as by a fresh reconstructor (and a fork)
        warm.reset();
        let after_reset = warm.reconstruct(&c.frames[6]).unwrap().clone();
        let mut fresh = Reconstructor::new(c.inputs.clone(), options).unwrap();
        let first = fresh.reconstruct(&c.frames[6]).unwrap();
        assert_eq!(first.strain, after_reset.strain, "{solver}");
        assert_eq!(first.posture, after_reset.posture, "{solver}");
        assert_eq!(first.terms, after_reset.terms, "{solver}");
        assert_eq!(first.iterations, after_reset.iterations, "{solver}");
        let mut fork = warm.fork();
        let forked = fork.reconstruct(&c.frames[6]).unwrap();
        assert_eq!(forked.strain, after_reset.strain, "{solver}");
        assert_eq!(forked.iterations, after_reset.iterations, "{solver}");
    }
}

#[test]
fn occluded_markers_are_served_and_an_all_masked_frame_is_flagged() {
    let c = case(6);
    let mut occluded = c.frames[3].clone();
    occluded.valid[1] = false;
    occluded.position[1].0[0] = f64::NAN; // an occluded marker may hold anything
    let mut none = c.frames[4].clone();
    none.valid = vec![false; 3];
    for solver in SolverKind::ALL {
        let options = ReconstructorOptions::new(solver).with_fb(fastrod_solve::FbOptions {
            max_iterations: 300,
            ..fastrod_solve::FbOptions::default()
        });
        let mut r = Reconstructor::new(c.inputs.clone(), options.clone()).unwrap();
        for f in &c.frames[..3] {
            r.reconstruct(f).unwrap();
        }
        let res = r.reconstruct(&occluded).unwrap();
        assert_eq!(
            res.markers,
            [
                MarkerStatus::Fitted,
                MarkerStatus::Occluded,
                MarkerStatus::Fitted
            ]
        );
        if solver == SolverKind::Nn {
            assert_eq!(res.status, FrameStatus::Occluded);
        } else {
            assert_eq!(res.status, FrameStatus::Reconstructed, "{solver}");
            assert_eq!(res.terms.valid_markers, 2);
            assert!(res.objective().is_finite(), "{solver}");
            assert!(res.marker_misfit[1].is_nan() && res.marker_misfit[0].is_finite());
            // Φ is the sum of the markers' misfits
            let phi: f64 = res.marker_misfit.iter().filter(|m| m.is_finite()).sum();
            assert!((phi / res.mismatch() - 1.0).abs() < 1e-12, "{solver}");
        }
        // a frame without markers is flagged, and the warm state stays: the next frame
        // comes out as if the flagged one had not been there
        let flagged = r.reconstruct(&none).unwrap();
        assert_eq!(flagged.status, FrameStatus::NoValidMarkers);
        assert!(flagged.flagged() && flagged.objective().is_nan() && flagged.iterations == 0);
        assert!(flagged.markers.iter().all(|m| *m == MarkerStatus::Occluded));
        let next = r.reconstruct(&c.frames[5]).unwrap().clone();
        let mut without = Reconstructor::new(c.inputs.clone(), options).unwrap();
        for f in c.frames[..3].iter().chain([&occluded]) {
            without.reconstruct(f).unwrap();
        }
        let expected = without.reconstruct(&c.frames[5]).unwrap();
        assert_eq!(next.strain, expected.strain, "{solver}");
        assert_eq!(next.terms, expected.terms, "{solver}");
    }
}

#[test]
fn frames_from_flat_arrays_equal_frames_as_structs() {
    let c = case(3);
    let m = c.arm.marker_count();
    let frame = &c.frames[1];
    let mut position = vec![0.0; 3 * m];
    let mut director = vec![0.0; 9 * m];
    for i in 0..m {
        position[3 * i..3 * i + 3].copy_from_slice(&frame.position[i].0);
        for a in 0..3 {
            // row a: the director d_(a+1), column a of R
            director[9 * i + 3 * a..9 * i + 3 * a + 3]
                .copy_from_slice(&frame.lab_from_material[i].column(a).0);
        }
    }
    let mut r = Reconstructor::new(c.inputs.clone(), ReconstructorOptions::default()).unwrap();
    let from_struct = r.reconstruct(frame).unwrap().clone();
    r.reset();
    let from_arrays = r.reconstruct_arrays(&position, &director, None).unwrap();
    assert_eq!(from_arrays.strain, from_struct.strain);
    assert_eq!(from_arrays.coefficients, from_struct.coefficients);
    // NaN marks an occluded marker when no mask is given; a mask wins
    position[3] = f64::NAN;
    let res = r.reconstruct_arrays(&position, &director, None).unwrap();
    assert_eq!(res.markers[1], MarkerStatus::Occluded);
    let e = r
        .reconstruct_arrays(&position, &director, Some(&[true, true, true]))
        .unwrap_err();
    assert!(
        matches!(
            e,
            SolveError::Frame {
                source: FrameError::NonFinite { marker: 1, .. },
                ..
            }
        ),
        "{e}"
    );
    // arrays of the wrong length
    let e = r
        .reconstruct_arrays(&position[..6], &director, None)
        .unwrap_err();
    assert!(
        matches!(
            e,
            SolveError::Frame {
                source: FrameError::Length {
                    field: "position",
                    ..
                },
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn bad_frames_are_named_by_their_index_in_the_stream() {
    let c = case(4);
    let mut r = Reconstructor::new(c.inputs.clone(), ReconstructorOptions::default()).unwrap();
    r.reconstruct(&c.frames[0]).unwrap();
    r.reconstruct(&c.frames[1]).unwrap();
    let mut bad = c.frames[2].clone();
    bad.lab_from_material[0].0[0][1] += 0.1;
    let e = r.reconstruct(&bad).unwrap_err();
    assert!(
        matches!(
            e,
            SolveError::Frame {
                frame: 2,
                source: FrameError::NotOrthonormal { marker: 0, .. }
            }
        ),
        "{e}"
    );
    let e = r.reconstruct(&MarkerFrame::empty(8)).unwrap_err();
    assert!(
        matches!(
            e,
            SolveError::Frame {
                frame: 3,
                source: FrameError::MarkerCount { .. }
            }
        ),
        "{e}"
    );
    // the stream goes on
    assert!(!r.reconstruct(&c.frames[3]).unwrap().flagged());
}

#[test]
fn options_eta_covariance_and_information() {
    let c = case(2);
    let f = &c.frames[1];
    for solver in [SolverKind::NnLm, SolverKind::Lm] {
        let mut r = Reconstructor::new(
            c.inputs.clone(),
            ReconstructorOptions::new(solver).with_covariance(true),
        )
        .unwrap();
        let p = r.parameters();
        let res = r.reconstruct(f).unwrap();
        let (cov, info) = (res.covariance().unwrap(), res.information().unwrap());
        // H·H⁻¹ = I
        for i in 0..p {
            for j in 0..p {
                let e: f64 = (0..p).map(|k| info[i * p + k] * cov[k * p + j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((e - want).abs() < 1e-8, "{solver} ({i}, {j}): {e}");
            }
        }
        assert!(res.strain_variance().is_none());
    }
    let mut full = Reconstructor::new(
        c.inputs.clone(),
        ReconstructorOptions::new(SolverKind::LmFull).with_covariance(true),
    )
    .unwrap();
    let res = full.reconstruct(f).unwrap();
    assert!(res.covariance().is_none());
    assert!(res.strain_variance().unwrap().iter().all(|v| *v > 0.0));
    // without covariance: none of them
    let mut plain =
        Reconstructor::new(c.inputs.clone(), ReconstructorOptions::new(SolverKind::Lm)).unwrap();
    let res = plain.reconstruct(f).unwrap();
    assert!(res.covariance().is_none() && res.information().is_none());
    // η weighs the markers: a larger η fits them closer
    let mut heavy = Reconstructor::new(
        c.inputs.clone(),
        ReconstructorOptions::new(SolverKind::Lm).with_eta(Some(1e6)),
    )
    .unwrap();
    let strong = heavy.reconstruct(f).unwrap();
    assert_eq!(strong.terms.eta, 1e6);
    assert!(strong.mismatch() < res.mismatch());
    for eta in [0.0, -1.0, f64::NAN] {
        let e = Reconstructor::new(
            c.inputs.clone(),
            ReconstructorOptions::default().with_eta(Some(eta)),
        )
        .unwrap_err();
        assert!(
            matches!(e, SolveError::InvalidOption { .. }) && e.to_string().contains("eta"),
            "{e}"
        );
    }
}
