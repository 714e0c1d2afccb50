//! Times the full built-in BR2 protocol (46 runs, 160 simulated seconds at dt = 1e-5, 30 Hz)
//! on all cores rayon sees: `cargo run --release --example br2_protocol [-- threads]`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use fastrod_sim::{ProgressEvent, Protocol, RunOptions, SimulationSetup, simulate_protocol};

fn main() {
    if let Some(threads) = std::env::args().nth(1).and_then(|s| s.parse().ok()) {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .expect("thread pool");
    }
    let setup = SimulationSetup::preset("br2").expect("preset");
    let protocol = Protocol::builtin("br2", 1.0).expect("protocol");
    let options = RunOptions::default();
    let steps = AtomicU64::new(0);
    let progress = |e: ProgressEvent| {
        if let ProgressEvent::Steps(s) = e {
            steps.fetch_add(s, Ordering::Relaxed);
        }
    };
    let _ = &progress;
    let start = Instant::now();
    let outcome =
        simulate_protocol(&setup, &protocol, &options, Some(&progress)).expect("protocol");
    let wall = start.elapsed().as_secs_f64();
    let frames: usize = outcome.runs.iter().map(|r| r.frames.len()).sum();
    let steps = steps.load(Ordering::Relaxed);
    println!(
        "br2 protocol: {} runs ({} failed), {frames} frames, {:.0} simulated s, {steps} steps in {wall:.1} s wall on {} threads: {:.0} steps/s in all",
        outcome.runs.len(),
        outcome.failures.len(),
        protocol.simulated_seconds(),
        rayon::current_num_threads(),
        steps as f64 / wall
    );
}
