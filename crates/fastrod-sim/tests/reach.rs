//! The reaching protocol (docs/models.md §2.4): a short reach records 30 Hz frames with the
//! controller's activations ramped in; a target at the arm stops the run after one step; a
//! target out of reach runs to the time limit and says so; bad inputs get clear errors.

use fastrod_core::Vec3;
use fastrod_sim::{
    ReachOptions, ReachSpec, SimulationSetup, WaterDrag, grid_target, out_of_reach, simulate_reach,
    simulate_reaches, target_pose,
};

fn short(final_time: f64) -> ReachOptions {
    ReachOptions {
        final_time,
        ..ReachOptions::default()
    }
}

#[test]
fn reach_to_target_21_ramps_the_controllers_activations() {
    let setup = SimulationSetup::preset("octopus").unwrap();
    let spec = ReachSpec::grid(21, setup.arm.length());
    let r = simulate_reach(&setup, &spec, 0, &short(0.2), None).unwrap();
    assert_eq!(r.controller_iterations, 53_540);
    assert!(r.controller_converged);
    assert_eq!(
        r.groups,
        ["TM", "LM0", "LM1", "LM2", "LM3", "OM_pos", "OM_neg"]
    );
    // COOMM's activations: LM3 and OM_pos idle, LM0–LM2 saturated somewhere
    let max: Vec<f64> = r
        .activations
        .iter()
        .map(|a| a.iter().copied().fold(0.0, f64::max))
        .collect();
    assert_eq!(max[4], 0.0);
    assert_eq!(max[5], 0.0);
    assert!(max[1] == 1.0 && max[2] == 1.0 && max[3] == 1.0, "{max:?}");
    assert!(!r.reached && r.reach_time.is_none());
    // frames every 3333 steps from t = 0: 0, 33.33 ms, …, 199.98 ms
    assert_eq!(r.run.frames.len(), 7);
    assert!((r.run.frames[6].time - 6.0 * 3333e-5).abs() < 1e-9);
    assert_eq!(r.run.steps, 20_000);
    // the arm moved towards the target: its tip went up in +y, +z
    let tip = r.run.frames.last().unwrap().posture.tip();
    let rest = r.run.frames[0].posture.tip();
    println!("tip after 0.2 s {:?} (rest {:?})", tip.0, rest.0);
    assert!(r.min_distance < (rest - spec.target).norm());
}

#[test]
fn a_target_at_the_arm_stops_the_run_after_one_step() {
    let setup = SimulationSetup::preset("octopus").unwrap();
    // 3 mm from node 50, off the arm's axis so that the controller's frame exists
    let spec = ReachSpec::point(Vec3::new(0.1, 0.002, 0.002));
    let mut options = short(1.0);
    options.controller.max_iterations = 2000;
    let r = simulate_reach(&setup, &spec, 0, &options, None).unwrap();
    assert!(r.reached);
    assert_eq!(r.run.steps, 1);
    assert!((r.reach_time.unwrap() - 1e-5).abs() < 1e-15);
    assert_eq!(r.run.frames.len(), 1);
}

#[test]
fn unreachable_targets_run_to_the_limit_and_are_reported() {
    let setup = SimulationSetup::preset("octopus").unwrap();
    let far = Vec3::new(1.0, 1.0, 1.0);
    let msg = out_of_reach(&setup, far, 0.006).expect("out of reach");
    assert!(msg.contains("cannot be reached"), "{msg}");
    assert!(out_of_reach(&setup, grid_target(21, 0.2), 0.006).is_none());
    let reaches = [ReachSpec::point(far), ReachSpec::grid(21, 0.2)];
    let options = ReachOptions {
        final_time: 0.01,
        controller: fastrod_sim::ControllerOptions {
            max_iterations: 500,
            ..Default::default()
        },
        ..ReachOptions::default()
    };
    let o = simulate_reaches(&setup, &reaches, &options, None).unwrap();
    assert_eq!(o.reaches.len(), 2);
    assert!(o.failures.is_empty());
    assert_eq!(o.warnings.len(), 1);
    assert_eq!(o.unreached().len(), 2);
    assert_eq!(o.reaches[0].run.steps, 1000);
    assert!(!o.reaches[1].controller_converged);
    assert_eq!(o.reaches[1].controller_iterations, 500);
}

#[test]
fn bad_targets_and_protocols_have_clear_errors() {
    let setup = SimulationSetup::preset("octopus").unwrap();
    let opts = ReachOptions::default().controller;
    let e = target_pose(&setup, Vec3::new(f64::NAN, 0.1, 0.1), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("target") && e.contains("finite"), "{e}");
    let e = target_pose(&setup, Vec3::new(0.15, 0.0, 0.0), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("axis"), "{e}");
    let r = simulate_reach(
        &setup,
        &ReachSpec::point(Vec3::new(0.15, 0.0, 0.0)),
        3,
        &short(0.01),
        None,
    );
    assert!(r.unwrap_err().to_string().contains("run 3"));
    let e = ReachSpec::protocol("reach28", 0.2).unwrap_err().to_string();
    assert!(e.contains("reach27, reach64"), "{e}");
    // a setup without muscles cannot reach
    let br2 = SimulationSetup::preset("br2").unwrap();
    let e = simulate_reaches(&br2, &[ReachSpec::grid(21, 0.288)], &short(0.01), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("muscle"), "{e}");
    let bad = ReachOptions {
        target_radius: -1.0,
        ..ReachOptions::default()
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("target_radius")
    );
}

/// The drag opposes the motion, quadratically: twice the speed, four times the force.
#[test]
fn water_drag_opposes_the_velocity() {
    use fastrod_sim::{ExternalLoads, Forcing};
    let setup = SimulationSetup::preset("octopus").unwrap();
    let (mut rod, _) = setup.build();
    let drag = WaterDrag::coomm(0.2, 100, 0.012, 0.0012);
    let v = Vec3::new(0.0, 0.3, -0.1);
    let force = |rod: &fastrod_sim::Rod| {
        let mut loads = ExternalLoads::zeros(100);
        drag.apply(rod, 0.0, &mut loads);
        loads.forces.iter().fold(Vec3::ZERO, |s, f| s + *f)
    };
    rod.velocity.fill(v);
    let f1 = force(&rod);
    rod.velocity.fill(v * 2.0);
    let f2 = force(&rod);
    assert!(f1.dot(v) < 0.0, "{f1:?}");
    assert!((f2 - f1 * 4.0).max_abs() < 1e-12 * f2.max_abs());
    // the transverse coefficient on the whole arm: Σ c⊥ 2 r l |v|v per axis
    let (r, l) = (&rod.fields.radius, &rod.fields.lengths);
    let area: f64 = (0..100).map(|k| 2.0 * r[k] * l[k]).sum();
    let want = Vec3::new(0.0, -0.3 * 0.3, 0.1 * 0.1) * (drag.scale_per * area);
    assert!(
        (f1 - want).max_abs() < 1e-9 * want.max_abs(),
        "{f1:?} vs {want:?}"
    );
}
