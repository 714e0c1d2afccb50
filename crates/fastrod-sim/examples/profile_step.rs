//! A fixed number of octopus steps with reach-like activations (or, with `all`, every muscle
//! active as in `octopus_steps`), for profilers (`perf record`, `valgrind --tool=callgrind`).
//! `cargo run --release -p fastrod-sim --example profile_step -- [steps] [all]`

use fastrod_sim::{SimulationSetup, Stepper};

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .map_or(20_000, |s| s.parse().expect("a step count"));
    let setup = SimulationSetup::preset("octopus").expect("preset");
    let (mut rod, model) = setup.build();
    let inputs: Vec<f64> = if std::env::args().nth(2).as_deref() == Some("all") {
        (0..model.actuators.len())
            .map(|i| 0.2 + 0.1 * i as f64)
            .collect()
    } else {
        vec![0.9, 1.0, 1.0, 1.0, 0.0, 0.0, 0.35]
    };
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let mut t = 0.0;
    for _ in 0..steps {
        t = stepper.step(&mut rod, &model, &inputs, t);
    }
    println!("t = {t:.4} s, tip {:?}", rod.position[100].0);
}
