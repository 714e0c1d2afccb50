//! Steps the BR2 arm (three chambers pressurised) for a given number of steps on one thread
//! and prints the steps per second: `cargo run --release --example step_loop -- 300000`
//! (append `bare` for the clamped rod alone, `gravity-damper` for the clamp with gravity and
//! the old-protocol damper; append `moving` to start, as the `sim` bench does, from the BR2
//! state 20 ms after a fast pressure ramp, so that every rotation has a non-zero angle, and
//! restart from it every 0.05 s).
//! Deterministic, for instruction counts:
//! `valgrind --tool=callgrind target/release/examples/step_loop 2000 bare moving`.

use std::time::Instant;

use fastrod_core::Vec3;
use fastrod_sim::{Damping, Gravity, Rod, SimulationSetup, Stepper};

/// The bench's start: 2000 steps of a fast ramp to 30 psi bend, 25 psi twist.
fn moving_br2_state() -> Rod {
    let (mut rod, model) = SimulationSetup::preset("br2").expect("preset").build();
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let mut t = 0.0_f64;
    for _ in 0..2000 {
        let p = [(3000.0 * t).min(30.0), (2500.0 * t).min(25.0), 0.0];
        t = stepper.step(&mut rod, &model, &p, t);
    }
    rod
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let steps: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(300_000);
    let has = |a: &str| args.iter().skip(2).any(|x| x == a);
    let (bare, gravity_damper, moving) = (has("bare"), has("gravity-damper"), has("moving"));
    let (rest, mut model) = SimulationSetup::preset("br2").expect("preset").build();
    if bare || gravity_damper {
        // clamped base only
        model.forcings.clear();
        model.dampers.clear();
        model.actuators.clear();
    }
    if gravity_damper {
        model.forcings.push(Box::new(Gravity {
            acceleration: Vec3::new(0.0, 0.0, -9.80665),
        }));
        model.dampers.push(Damping::DampingConstant {
            damping_constant: 0.05,
        });
    }
    let start_state = if moving { moving_br2_state() } else { rest };
    let mut rod = start_state.clone();
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let actuated = !model.actuators.is_empty();
    let mut t = 0.0_f64;
    let start = Instant::now();
    for _ in 0..steps {
        let p = [
            (30.0 * t).min(30.0),
            (25.0 * t).min(25.0),
            (10.0 * t).min(10.0),
        ];
        let inputs: &[f64] = if actuated { &p } else { &[] };
        t = stepper.step(&mut rod, &model, inputs, t);
        if moving && t > 0.05 {
            // as the bench: keep the state bounded, restart from the moving state
            rod = start_state.clone();
            t = 0.0;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    println!(
        "{steps} steps in {wall:.3} s: {:.0} steps/s; tip {:?}",
        steps as f64 / wall,
        rod.position.last().unwrap().0
    );
}
