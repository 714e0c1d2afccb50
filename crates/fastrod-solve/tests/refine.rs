//! Network + refinement with a trained BR2 model on held-out frames: the refined answer
//! reaches the converged optimum's `J` within 1 % in at most 3 iterations; occluded
//! markers are served (one or two masked) or flagged (all masked, or any for the network
//! alone).

mod common;

use std::sync::Arc;

use common::*;
use fastrod_learn::Model;
use fastrod_solve::{
    Basis, BasisLm, FrameStatus, Inputs, LmOptions, MarkerStatus, ReconstructOptions,
    Reconstructor, ReconstructorOptions, SolveError, SolverKind, reconstruct,
};

/// The solvers' inputs of a trained model.
fn model_inputs(model: &Model) -> Inputs {
    Inputs::with_guess(Arc::new(model.clone()))
}

#[test]
fn refinement_reaches_the_optimum_within_one_percent_in_three_iterations() {
    let model = br2_model();
    let rec = br2_held_out(3, 12, 77);
    let basis = Basis::new(model.arm(), model.basis().map()).unwrap();
    let mut refiner = Reconstructor::new(
        model_inputs(&model),
        ReconstructorOptions::new(SolverKind::NnLm),
    )
    .unwrap();
    let mut converged = BasisLm::new(
        &basis,
        LmOptions {
            tolerance: 1e-13,
            ..LmOptions::default()
        },
    )
    .unwrap();
    let p = basis.parameters();
    let (mut worst, mut worst_network, mut most) = (0.0_f64, 0.0_f64, 0);
    for f in &rec.frames {
        let r = refiner.reconstruct(f).unwrap();
        assert_eq!(r.coefficients.len(), p);
        let mut optimum = r.coefficients.clone();
        let opt = converged.solve(f, &mut optimum).unwrap();
        assert!(opt.stop.converged());
        worst = worst.max(r.terms.value / opt.terms.value - 1.0);
        worst_network = worst_network.max(r.network_objective / opt.terms.value - 1.0);
        most = most.max(r.iterations);
        assert!(r.markers.iter().all(|m| *m == MarkerStatus::Fitted));
    }
    eprintln!(
        "{} held-out frames: the network's J up to {:.1} % above the optimum, refined {worst:.2e}, at most {most} iterations",
        rec.len(),
        100.0 * worst_network
    );
    assert!(worst < 0.01, "refined J {worst:e} above the optimum");
    assert!(most <= 3);
    assert!(
        worst_network > worst,
        "the refinement did not improve on the network"
    );
}

#[test]
fn occluded_markers_are_served_by_the_refinement_and_flagged_otherwise() {
    let model = br2_model();
    let mut rec = br2_held_out(2, 10, 78);
    // frame 3: one marker masked; frame 5: two; frame 7: all
    rec.frames[3].valid[1] = false;
    rec.frames[5].valid[0] = false;
    rec.frames[5].valid[2] = false;
    rec.frames[7].valid = vec![false; 3];
    // an occluded marker may hold anything
    rec.frames[3].position[1].0[0] = f64::NAN;
    let nnlm = reconstruct(
        &model_inputs(&model),
        &rec,
        &ReconstructOptions::new(SolverKind::NnLm),
    )
    .unwrap();
    let f = &nnlm.reconstruction.frames;
    for t in [3, 5] {
        assert!(!f[t].flagged, "frame {t}");
        assert!(
            f[t].objective.is_finite() && f[t].error.is_finite(),
            "frame {t}"
        );
        assert!(f[t].iterations >= 1);
    }
    assert!(f[7].flagged && f[7].objective.is_nan() && f[7].error.is_nan());
    assert_eq!(nnlm.summary.flagged, 1);
    // occluded frames are reconstructed close to the truth
    let truth = rec.truth.as_ref().unwrap();
    for t in [3, 5] {
        let d = f[t].posture.max_position_diff(&truth[t].posture);
        eprintln!(
            "frame {t}: worst node error {:.2} mm with markers masked",
            d * 1e3
        );
        assert!(d < 0.03, "frame {t}: {d} m");
    }
    let s = &nnlm.summary.truth.unwrap();
    eprintln!("{}", nnlm.summary.report());
    assert!(s.centreline.mean < 0.01);
    // the network alone flags every frame with a masked marker
    let nn = reconstruct(
        &model_inputs(&model),
        &rec,
        &ReconstructOptions::new(SolverKind::Nn),
    )
    .unwrap();
    let flagged: Vec<usize> = (0..rec.len())
        .filter(|&t| nn.reconstruction.frames[t].flagged)
        .collect();
    assert_eq!(flagged, vec![3, 5, 7]);
    assert_eq!(nn.reconstruction.frames[0].iterations, 0);
    // the one-frame reconstructor flags a frame without any valid marker (and `nn` one
    // with an occluded marker), with the rest posture and NaN
    let basis = Basis::new(model.arm(), model.basis().map()).unwrap();
    for (solver, t, status) in [
        (SolverKind::NnLm, 7, FrameStatus::NoValidMarkers),
        (SolverKind::Nn, 7, FrameStatus::NoValidMarkers),
        (SolverKind::Nn, 3, FrameStatus::Occluded),
    ] {
        let mut one =
            Reconstructor::new(model_inputs(&model), ReconstructorOptions::new(solver)).unwrap();
        let r = one.reconstruct(&rec.frames[t]).unwrap();
        assert_eq!(r.status, status, "{solver} frame {t}");
        assert!(r.flagged() && r.objective().is_nan() && r.error().is_nan());
        assert!(r.coefficients.iter().all(|c| c.is_nan()));
        assert_eq!(r.markers[1], MarkerStatus::Occluded);
        let rest = fastrod_core::integrate(model.arm(), model.arm().rest_strain());
        assert_eq!(r.posture.max_position_diff(&rest), 0.0);
    }
    // the bench with a model's inputs
    let report = fastrod_solve::bench_reconstruct(
        &model_inputs(&model),
        &rec,
        &fastrod_solve::BenchOptions {
            solvers: Some(vec![
                fastrod_solve::BenchSolver::Nn,
                fastrod_solve::BenchSolver::NnLm,
            ]),
            ..fastrod_solve::BenchOptions::default()
        },
    )
    .unwrap();
    assert_eq!(
        report
            .row(fastrod_solve::BenchSolver::NnLm)
            .unwrap()
            .summary
            .flagged,
        1
    );
    // nn and nn+lm need the model
    let e = reconstruct(
        &Inputs::with_basis(basis),
        &rec,
        &ReconstructOptions::new(SolverKind::NnLm),
    )
    .unwrap_err();
    assert!(
        matches!(e, SolveError::MissingInput { .. }) && e.to_string().contains("`Inputs::guess`"),
        "{e}"
    );
}
