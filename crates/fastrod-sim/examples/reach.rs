//! One reach of the octopus arm to a grid target (default 21): controller, dynamic run,
//! timings. `cargo run --release -p fastrod-sim --example reach -- [idx] [duration s]`

use fastrod_sim::{ReachOptions, ReachSpec, SimulationSetup, simulate_reach};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let idx: usize = args.get(1).map_or(21, |s| s.parse().expect("index"));
    let duration: f64 = args.get(2).map_or(15.0001, |s| s.parse().expect("seconds"));
    let setup = SimulationSetup::preset("octopus").expect("preset");
    let spec = ReachSpec::grid(idx, setup.arm.length());
    let options = ReachOptions {
        final_time: duration,
        ..ReachOptions::default()
    };
    let r = simulate_reach(&setup, &spec, 0, &options, None).expect("reach");
    println!(
        "{}: controller {} iterations in {:.2} s ({:.1} µs/iteration); run {} steps in {:.2} s = {:.0} steps/s; reached {} at {:?} s, closest {:.2} mm; {} frames",
        spec.name,
        r.controller_iterations,
        r.controller_wall.as_secs_f64(),
        r.controller_wall.as_secs_f64() / r.controller_iterations as f64 * 1e6,
        r.run.steps,
        r.run.wall.as_secs_f64(),
        r.run.steps as f64 / r.run.wall.as_secs_f64(),
        r.reached,
        r.reach_time,
        r.min_distance * 1e3,
        r.run.frames.len()
    );
}
