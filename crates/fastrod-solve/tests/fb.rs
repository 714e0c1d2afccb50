//! The forward–backward baseline: it reaches the same `J` as Levenberg–Marquardt on the
//! full strain given enough iterations, its default step is stable on both presets from
//! the straight rod, the base strain stays fixed, warm starts help, bad settings.

mod common;

use common::*;
use fastrod_core::{Arm, StrainComponent};
use fastrod_solve::{FbOptions, ForwardBackward, FullLm, LmOptions, SolveError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// An 8-element BR2-like arm with `η = 1` (energy and markers of similar weight), so
/// that gradient descent converges in tens of thousands of iterations (~20 ms).
fn balanced_arm(name: &str) -> Arm {
    let mut spec = small_arm(name, 8).spec().clone();
    spec.reconstruction.eta = 1.0;
    Arm::from_spec(spec).unwrap()
}

#[test]
fn fb_and_full_strain_lm_reach_the_same_objective() {
    let arm = balanced_arm("br2");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let s = smooth_strain(&arm, &mut rng, 1.0);
    let frame = noisy_frame(&arm, &s, (0.01, 0.05), &mut rng);
    let mut full = FullLm::new(
        &arm,
        LmOptions {
            tolerance: 1e-14,
            ..LmOptions::default()
        },
    )
    .unwrap();
    let mut z = arm.rest_strain().clone();
    let lm = full.solve(&frame, &mut z).unwrap();
    assert!(lm.stop.converged());
    let mut fb = ForwardBackward::new(
        &arm,
        FbOptions {
            tolerance: 0.0,
            max_iterations: 60_000,
            fixed_base: false,
            step: 1.5,
            ..FbOptions::default()
        },
    )
    .unwrap();
    let mut w = arm.rest_strain().clone();
    let r = fb.solve(&frame, &mut w).unwrap();
    let rel = r.terms.value / lm.terms.value - 1.0;
    eprintln!(
        "J: lm-full {:.8e} ({} iterations), fb {:.8e} ({} iterations), relative {rel:.2e}",
        lm.terms.value, lm.iterations, r.terms.value, r.iterations
    );
    assert!((0.0..1e-4).contains(&rel), "FB is {rel:e} above LM");
    // and the same strains, up to the slow modes
    let diff = w.max_abs_diff(&z);
    let scale = z.kappa.iter().map(|v| v.max_abs()).fold(0.0, f64::max);
    assert!(diff < 0.05 * scale, "strains differ by {diff} of {scale}");
}

#[test]
fn default_step_is_stable_on_both_presets_from_the_straight_rod() {
    for name in ["br2", "octopus"] {
        let arm = Arm::preset(name).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let s = smooth_strain(&arm, &mut rng, 1.0);
        let frame = noisy_frame(&arm, &s, (0.002, 0.01), &mut rng);
        let start = {
            let obj = fastrod_core::Objective::new(&arm);
            let mut ws = fastrod_core::Workspace::new(&arm);
            obj.value(&arm, arm.rest_strain(), &frame, &mut ws).value
        };
        let mut previous = start;
        for cap in [1u32, 10, 100, 1000, 3000] {
            let mut fb = ForwardBackward::new(
                &arm,
                FbOptions {
                    max_iterations: cap,
                    tolerance: 0.0,
                    ..FbOptions::default()
                },
            )
            .unwrap();
            let mut z = arm.rest_strain().clone();
            let r = fb.solve(&frame, &mut z).unwrap();
            eprintln!("{name}: J after {cap} iterations {:.4e}", r.terms.value);
            assert!(
                r.terms.value < previous,
                "{name}: J rose to {} at {cap}",
                r.terms.value
            );
            previous = r.terms.value;
        }
        assert!(
            previous < 0.01 * start,
            "{name}: J fell only to {previous} from {start}"
        );
        // even close to the bound
        let mut fb = ForwardBackward::new(
            &arm,
            FbOptions {
                step: 1.9,
                max_iterations: 2000,
                ..FbOptions::default()
            },
        )
        .unwrap();
        let mut z = arm.rest_strain().clone();
        assert!(fb.solve(&frame, &mut z).is_ok());
    }
}

#[test]
fn the_base_strain_stays_fixed_and_warm_starts_help() {
    let arm = Arm::preset("br2").unwrap();
    // consecutive frames of a slow motion
    let strains = trajectory(&arm, 100, 5);
    let rec = recording(&arm, &strains[..2], (0.002, 0.01), 6);
    let mut fb = ForwardBackward::new(
        &arm,
        FbOptions {
            max_iterations: 200_000,
            ..FbOptions::default()
        },
    )
    .unwrap();
    let mut z = arm.rest_strain().clone();
    z.kappa[0].0[1] = 0.25;
    let cold = fb.solve(&rec.frames[0], &mut z).unwrap();
    assert!(cold.converged);
    assert_eq!(z.kappa[0].0[1], 0.25, "the base strain moved");
    assert!(fb.component_step(StrainComponent::Nu1) == 0.0);
    assert!(fb.component_step(StrainComponent::Kappa1) > 0.0);
    let warm = fb.solve(&rec.frames[1], &mut z).unwrap();
    eprintln!(
        "FB: cold {} iterations (J {:.3e}), warm {} (J {:.3e})",
        cold.iterations, cold.terms.value, warm.iterations, warm.terms.value
    );
    assert!(warm.converged);
    assert!(warm.iterations < cold.iterations);
}

#[test]
fn bad_settings_and_inputs_are_refused() {
    let arm = Arm::preset("br2").unwrap();
    for (o, needle) in [
        (
            FbOptions {
                step: -1.0,
                ..FbOptions::default()
            },
            "`FbOptions::step`",
        ),
        (
            FbOptions {
                step: f64::INFINITY,
                ..FbOptions::default()
            },
            "`FbOptions::step`",
        ),
        (
            FbOptions {
                step: 0.0,
                ..FbOptions::default()
            },
            "`FbOptions::step`",
        ),
        (
            FbOptions {
                tolerance: f64::NAN,
                ..FbOptions::default()
            },
            "`FbOptions::tolerance`",
        ),
        (
            FbOptions {
                max_iterations: 0,
                ..FbOptions::default()
            },
            "`FbOptions::max_iterations`",
        ),
    ] {
        let e = ForwardBackward::new(&arm, o).unwrap_err();
        assert!(matches!(e, SolveError::InvalidOption { .. }));
        assert!(e.to_string().contains(needle), "{e}");
    }
    let mut fb = ForwardBackward::new(
        &arm,
        FbOptions {
            max_iterations: 5,
            require_convergence: true,
            ..FbOptions::default()
        },
    )
    .unwrap();
    let frame = fastrod_core::MarkerFrame::exact(&arm, &trajectory(&arm, 2, 1)[1]);
    let mut z = arm.rest_strain().clone();
    match fb.solve(&frame, &mut z) {
        Err(SolveError::NotConverged { iterations, .. }) => assert_eq!(iterations, 5),
        other => panic!("{other:?}"),
    }
    let mut bad = arm.rest_strain().clone();
    bad.kappa[3].0[0] = f64::NAN;
    let e = fb.solve(&frame, &mut bad).unwrap_err();
    assert!(matches!(e, SolveError::Diverged { .. }), "{e}");
    // a step far beyond the stable range is caught, with the advice
    let mut wild = ForwardBackward::new(
        &arm,
        FbOptions {
            step: 64.0,
            ..FbOptions::default()
        },
    )
    .unwrap();
    let mut z = arm.rest_strain().clone();
    let e = wild.solve(&frame, &mut z).unwrap_err();
    assert!(
        matches!(e, SolveError::Diverged { .. }) && e.to_string().contains("`FbOptions::step`"),
        "{e}"
    );
}
