//! The energy-shaping controller for one grid target (default 21): iterations, wall and CPU
//! time per iteration. `cargo run --release -p fastrod-sim --example controller -- [idx] [max iterations]`

use std::time::Instant;

use fastrod_sim::{
    ControllerOptions, EnergyShapingController, MuscleGroup, SimulationSetup, TargetPose,
    grid_target,
};

/// CPU time of this thread [s] (Linux: `/proc/thread-self/stat`, clock ticks of 10 ms), so
/// that a loaded machine does not count the time other processes run.
fn thread_cpu() -> f64 {
    let s = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let after = s.rsplit_once(')').map_or("", |x| x.1);
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| {
        f.get(i)
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    let idx: usize = std::env::args()
        .nth(1)
        .map_or(21, |s| s.parse().expect("a grid index"));
    let setup = SimulationSetup::preset("octopus").expect("preset");
    let (rod, model) = setup.build();
    let groups: Vec<MuscleGroup> = model.muscle_groups().into_iter().cloned().collect();
    let x = grid_target(idx, setup.arm.length());
    let target = TargetPose::coomm(x, rod.position[0], rod.position[100], true).expect("target");
    let max_iterations: usize = std::env::args()
        .nth(2)
        .map_or(100_000, |s| s.parse().expect("an iteration count"));
    let options = ControllerOptions {
        max_iterations,
        ..ControllerOptions::default()
    };
    let mut c = EnergyShapingController::new(&rod, &groups, target, options);
    let (t, cpu) = (Instant::now(), thread_cpu());
    let r = c.run();
    let (wall, cpu) = (t.elapsed().as_secs_f64(), thread_cpu() - cpu);
    println!(
        "target {idx}: {} iterations (converged {}), {wall:.2} s wall ({:.1} µs/iteration), {cpu:.2} s CPU ({:.1} µs/iteration); static tip {:?}",
        r.iterations,
        r.converged,
        wall / r.iterations as f64 * 1e6,
        cpu / r.iterations as f64 * 1e6,
        r.static_tip.0
    );
}
