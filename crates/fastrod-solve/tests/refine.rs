//! Network + refinement with a trained BR2 model on held-out frames: the refined answer
//! reaches the converged optimum's `J` within 1 % in at most 3 iterations; occluded
//! markers are served (one or two masked) or flagged (all masked, or any for the network
//! alone).

mod common;

use common::*;
use fastrod_solve::{
    Basis, BasisLm, Inputs, LmOptions, ReconstructOptions, Refiner, SolveError, SolverKind,
    reconstruct, reconstruct_with_model,
};

#[test]
fn refinement_reaches_the_optimum_within_one_percent_in_three_iterations() {
    let model = br2_model();
    let rec = br2_held_out(3, 12, 77);
    let basis = Basis::new(model.arm(), model.basis().map()).unwrap();
    let mut refiner = Refiner::new(&model, &basis, Some(LmOptions::refinement())).unwrap();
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
        let mut c = vec![0.0; p];
        let r = refiner.reconstruct(f, &mut c).unwrap();
        let mut optimum = c.clone();
        let opt = converged.solve(f, &mut optimum).unwrap();
        assert!(opt.stop.converged());
        worst = worst.max(r.terms.value / opt.terms.value - 1.0);
        worst_network = worst_network.max(r.network_objective / opt.terms.value - 1.0);
        most = most.max(r.iterations());
        assert_eq!(r.filled, 0);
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
    let nnlm = reconstruct_with_model(&model, &rec, &ReconstructOptions::default()).unwrap();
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
    let nn = reconstruct_with_model(
        &model,
        &rec,
        &ReconstructOptions {
            solver: SolverKind::Nn,
            ..ReconstructOptions::default()
        },
    )
    .unwrap();
    let flagged: Vec<usize> = (0..rec.len())
        .filter(|&t| nn.reconstruction.frames[t].flagged)
        .collect();
    assert_eq!(flagged, vec![3, 5, 7]);
    assert_eq!(nn.reconstruction.frames[0].iterations, 0);
    // a single-frame refiner refuses a frame without any valid marker
    let basis = Basis::new(model.arm(), model.basis().map()).unwrap();
    let mut refiner = Refiner::new(&model, &basis, Some(LmOptions::refinement())).unwrap();
    let mut c = vec![0.0; basis.parameters()];
    assert!(matches!(
        refiner.reconstruct(&rec.frames[7], &mut c),
        Err(SolveError::NoValidMarkers { .. })
    ));
    // the bench with a model's inputs
    let report = fastrod_solve::bench_reconstruct(
        &Inputs::with_model(&model),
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
        &Inputs {
            arm: model.arm(),
            basis: Some(&basis),
            guess: None,
        },
        &rec,
        &ReconstructOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(e, SolveError::MissingInput { .. }) && e.to_string().contains("--model"),
        "{e}"
    );
}
