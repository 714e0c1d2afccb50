//! COOMM's energy-shaping controller for grid target 21, x* = (0.12, 0.12, 0.12) m
//! (docs/models.md §2.3): with COOMM's quirks it converges after 53,540 iterations with the
//! static tip at (0.11879, 0.11963, 0.11962) m; without the costate quirk after 52,797.

use std::time::Instant;

use fastrod_core::Vec3;
use fastrod_sim::{
    ControllerOptions, CoommQuirks, EnergyShapingController, MuscleGroup, SimulationSetup,
    TargetPose,
};

fn controller(quirks: CoommQuirks) -> EnergyShapingController {
    let setup = SimulationSetup::preset("octopus").expect("preset");
    let (rod, model) = setup.build();
    let groups: Vec<MuscleGroup> = model.muscle_groups().into_iter().cloned().collect();
    let target = TargetPose::coomm(
        Vec3::new(0.12, 0.12, 0.12),
        rod.position[0],
        rod.position[100],
        quirks.unnormalised_target_frame,
    )
    .expect("a target off the axis");
    let options = ControllerOptions {
        quirks,
        ..ControllerOptions::default()
    };
    EnergyShapingController::new(&rod, &groups, target, options)
}

#[test]
fn target_21_with_coomms_quirks() {
    let mut c = controller(CoommQuirks::COOMM);
    let t = Instant::now();
    let r = c.run();
    let wall = t.elapsed().as_secs_f64();
    let tip = r.static_tip;
    let max: Vec<f64> = r
        .activations
        .iter()
        .map(|a| a.iter().copied().fold(0.0, f64::max))
        .collect();
    println!(
        "COOMM quirks: {} iterations (converged {}), {:.2} s ({:.2} µs/iteration), static tip {:?}, max activation per group {max:.2?}",
        r.iterations,
        r.converged,
        wall,
        wall / r.iterations as f64 * 1e6,
        tip.0
    );
    assert!(r.converged);
    assert_eq!(r.iterations, 53_540);
    let want = Vec3::new(0.11879, 0.11963, 0.11962);
    assert!((tip - want).max_abs() < 1e-5, "static tip {:?}", tip.0);
}

/// The costate step length with `|σ + e3|` (the one quirk docs/models.md §2.3 gives a count for):
/// 52,797 iterations.
#[test]
fn target_21_without_the_costate_quirk() {
    let quirks = CoommQuirks {
        costate_double_e3: false,
        ..CoommQuirks::COOMM
    };
    let r = controller(quirks).run();
    println!(
        "without the costate quirk: {} iterations, static tip {:?}",
        r.iterations, r.static_tip.0
    );
    assert!(r.converged);
    assert_eq!(r.iterations, 52_797);
}

/// The method as written (every quirk off): it converges too, to a tip as close to the
/// target.
#[test]
fn target_21_without_any_quirk() {
    let r = controller(CoommQuirks::NONE).run();
    let d = (r.static_tip - Vec3::new(0.12, 0.12, 0.12)).norm();
    println!(
        "no quirks: {} iterations (converged {}), static tip {:?}, {:.2} mm from the target",
        r.iterations,
        r.converged,
        r.static_tip.0,
        d * 1e3
    );
    assert!(r.converged);
    assert!(d < 5e-3, "static tip {:.2} mm from the target", d * 1e3);
}
