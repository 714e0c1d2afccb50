//! Steps per second of the octopus arm: rod + legacy damping, + drag, + muscles (all 13
//! active). `cargo run --release -p fastrod-sim --example octopus_steps -- [config…]`: the
//! configurations named (default: all five).

use std::time::Instant;

use fastrod_sim::{SimulationSetup, Stepper};

/// CPU time of this thread [s] (Linux: `/proc/thread-self/stat`, clock ticks of 10 ms), so
/// that a loaded machine does not count the time other processes run.
fn thread_cpu() -> f64 {
    let s = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let after = s.rsplit_once(')').map_or("", |x| x.1);
    let f: Vec<&str> = after.split_whitespace().collect();
    // fields 14, 15 (utime, stime) are the 12th and 13th after the name
    let tick = |i: usize| {
        f.get(i)
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    let setup = SimulationSetup::preset("octopus").expect("preset");
    // activations like the controller's for grid target 21 (max per group)
    let reach = [0.9, 1.0, 1.0, 1.0, 0.0, 0.0, 0.35];
    let named: Vec<String> = std::env::args().skip(1).collect();
    for config in [
        "damping",
        "damping+drag",
        "damping+muscles",
        "all",
        "reach-like",
    ] {
        if !named.is_empty() && !named.iter().any(|c| c == config) {
            continue;
        }
        let (mut rod, mut model) = setup.build();
        let full = config == "all" || config == "reach-like";
        if !config.contains("drag") && !full {
            model.forcings.clear();
        }
        if !config.contains("muscles") && !full {
            model.actuators.clear();
        }
        let inputs: Vec<f64> = if config == "reach-like" {
            reach.to_vec()
        } else {
            (0..model.actuators.len())
                .map(|i| 0.2 + 0.1 * i as f64)
                .collect()
        };
        let mut stepper = Stepper::new(&rod, &model, 1e-5);
        let mut t = 0.0;
        for _ in 0..20_000 {
            t = stepper.step(&mut rod, &model, &inputs, t);
        }
        // 40 blocks of 5,000 steps; the fastest block is the least disturbed by other
        // processes (on a shared machine)
        let (blocks, per_block) = (40, 5_000);
        let n = blocks * per_block;
        let mut fastest = f64::INFINITY;
        let (start, cpu) = (Instant::now(), thread_cpu());
        for _ in 0..blocks {
            let block = Instant::now();
            for _ in 0..per_block {
                t = stepper.step(&mut rod, &model, &inputs, t);
            }
            fastest = fastest.min(block.elapsed().as_secs_f64() / per_block as f64);
        }
        let s = start.elapsed().as_secs_f64();
        let c = thread_cpu() - cpu;
        println!(
            "{config:>16}: {:.0} steps/s wall ({:.2} µs/step), {:.0} steps/s of CPU time, \
             fastest block {:.2} µs/step",
            n as f64 / s,
            s / n as f64 * 1e6,
            n as f64 / c,
            fastest * 1e6
        );
    }
}
