//! Steps the BR2 arm (three chambers pressurised) for a given number of steps on one thread
//! and prints the steps per second: `cargo run --release --example step_loop -- 300000`
//! (append `bare` for the clamped rod alone).

use std::time::Instant;

use fastrod_sim::{SimulationSetup, Stepper};

fn main() {
    let steps: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(300_000);
    let bare = std::env::args().nth(2).as_deref() == Some("bare");
    let (mut rod, mut model) = SimulationSetup::preset("br2").expect("preset").build();
    if bare {
        // clamped base only
        model.forcings.clear();
        model.dampers.clear();
        model.actuators.clear();
    }
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let mut t = 0.0_f64;
    let start = Instant::now();
    for _ in 0..steps {
        let p = [
            (30.0 * t).min(30.0),
            (25.0 * t).min(25.0),
            (10.0 * t).min(10.0),
        ];
        let inputs: &[f64] = if bare { &[] } else { &p };
        t = stepper.step(&mut rod, &model, inputs, t);
    }
    let wall = start.elapsed().as_secs_f64();
    println!(
        "{steps} BR2 steps in {wall:.3} s: {:.0} steps/s; tip {:?}",
        steps as f64 / wall,
        rod.position.last().unwrap().0
    );
}
