//! The COOMM octopus arm against `f1_octopus_muscles.npz`: 13 muscles in 7 groups with
//! fixed test activations ramped over 0.2 s and updated every 200 steps, water drag and
//! PyElastica-0.2 rod-internal damping, 0.5 s; every 30 Hz frame's node positions to 1e-9 m.

mod common;

use common::*;
use fastrod_sim::{
    Fidelity, MuscleGeometry, OCTOPUS_MUSCLE_GROUPS, SimulationSetup, Stepper, WaterDrag,
};

/// Runs f1 with the given fidelity; returns the largest position error over the frames.
fn f1_run(fidelity: Fidelity) -> f64 {
    let mut case = Case::open("f1_octopus_muscles.npz");
    let setup = SimulationSetup::preset("octopus").expect("preset");
    let (mut rod, mut model) = setup.build();
    // the rod's constants are PyElastica's (α_c = 0.964, G = E/3, tapered)
    let shear = case.diagonals("param_shear_matrix");
    assert!(rel_err_vec(rod.shear_matrix(), &shear) < 1e-14);
    let bend = case.diagonals("param_bend_matrix");
    assert!(rel_err_vec(rod.bend_matrix(), &bend) < 1e-14);
    // muscle rest lengths of the initial state (not 1 on a taper)
    for name in OCTOPUS_MUSCLE_GROUPS {
        let want = case.array(&format!("muscle_rest_length_{name}"));
        let group = model.muscle_group_mut(name).expect("group");
        for (m, muscle) in group.muscles.iter().enumerate() {
            for (k, l) in muscle.rest_length.iter().enumerate() {
                let w = want[[m, k]];
                assert!(
                    (l - w).abs() < 1e-13,
                    "{name}[{m}] rest length {k}: {l} vs {w}"
                );
            }
        }
        let profile = case.list(&format!("activation_{name}"), &[]);
        assert_eq!(group.set_activation(&profile), 0);
    }
    // COOMM's drag coefficients
    let drag = WaterDrag::coomm(0.2, 100, 0.012, 0.0012);
    assert!((drag.scale_per / case.scalar("drag_scale_per") - 1.0).abs() < 1e-14);
    assert!((drag.scale_tan / case.scalar("drag_scale_tan") - 1.0).abs() < 1e-14);
    let geo = MuscleGeometry::of_rod(&rod);
    assert!(geo.radius.iter().all(|r| r.is_finite()));

    let frames = case.array("frame_position");
    let times = case.list("frame_time", &[]);
    let dt = case.scalar("dt");
    let ramp = case.scalar("activation_ramp_time");
    // `controller_step_skip`, `record_step_skip` (int64 in the file): 500 Hz and 30 Hz
    let (ctrl, rec) = (200, 3333);
    let mut stepper = Stepper::new(&rod, &model, dt).with_fidelity(fidelity);
    let mut inputs = vec![0.0; model.actuators.len()];
    let mut t = 0.0_f64;
    let mut worst = 0.0_f64;
    let steps = (0.5 / dt).round() as usize;
    for step in 0..=steps {
        if step % ctrl == 0 {
            inputs.fill((t / ramp).min(1.0));
        }
        if step % rec == 0 {
            let f = step / rec;
            assert!((t - times[f]).abs() < 1e-12, "frame {f} time");
            let want = vecs_of(&frames, &[f]);
            let err = max_dist(&rod.position, &want);
            worst = worst.max(err);
            assert!(
                err < 1e-9,
                "frame {f} (t = {t:.4} s): positions off by {err:e} m"
            );
        }
        if step == steps {
            break;
        }
        t = stepper.step(&mut rod, &model, &inputs, t);
    }
    let tip = rod.position[100];
    let want = case.vecs("final_position", &[])[100];
    println!(
        "f1 ({fidelity:?}): worst frame position error {worst:.2e} m; tip {:?} vs {:?}",
        tip.0, want.0
    );
    worst
}

#[test]
fn f1_octopus_muscles_every_frame_to_1e_9_m() {
    let worst = f1_run(Fidelity::Fast);
    assert!(worst < 1e-9);
}

#[test]
fn f1_octopus_muscles_exact_fidelity() {
    let worst = f1_run(Fidelity::Exact);
    assert!(worst < 1e-9);
}
