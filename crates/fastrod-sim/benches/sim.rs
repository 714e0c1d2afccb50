//! Steps per second of the 100-element rod: bare (clamped base only), with gravity and the
//! old-protocol damper, and the BR2 arm with its three chambers pressurised. Each starts
//! from a bent, moving BR2 state (20 ms after a fast pressure ramp), so that every rotation
//! has a non-zero angle. Criterion's throughput is in steps/s.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fastrod_core::Vec3;
use fastrod_sim::{Damping, Fidelity, Gravity, Model, OneEndFixed, Rod, SimulationSetup, Stepper};

fn moving_br2_state() -> Rod {
    let setup = SimulationSetup::preset("br2").expect("preset");
    let (mut rod, model) = setup.build();
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let mut t = 0.0_f64;
    for _ in 0..2000 {
        let p = [(3000.0 * t).min(30.0), (2500.0 * t).min(25.0), 0.0];
        t = stepper.step(&mut rod, &model, &p, t);
    }
    rod
}

fn bench_steps(c: &mut Criterion) {
    let start = moving_br2_state();
    let mut group = c.benchmark_group("step");
    group.throughput(Throughput::Elements(1));
    let configs: Vec<(&str, Model, Vec<f64>)> = {
        let bare = Model {
            boundary: Some(OneEndFixed::at_base_of(&Rod::new(
                &fastrod_core::Arm::preset("br2").unwrap(),
            ))),
            ..Model::default()
        };
        let gravity_damper = Model {
            boundary: bare.boundary,
            forcings: vec![Box::new(Gravity {
                acceleration: Vec3::new(0.0, 0.0, -9.80665),
            })],
            dampers: vec![Damping::DampingConstant {
                damping_constant: 0.05,
            }],
            ..Model::default()
        };
        let (_, br2) = SimulationSetup::preset("br2").unwrap().build();
        vec![
            ("bare_100", bare, vec![]),
            ("gravity_damper_100", gravity_damper, vec![]),
            ("br2_100", br2, vec![30.0, 25.0, 10.0]),
        ]
    };
    for trig in [Fidelity::Fast, Fidelity::Exact] {
        for (name, model, inputs) in &configs {
            let mut rod = start.clone();
            let mut stepper = Stepper::new(&rod, model, 1e-5).with_fidelity(trig);
            let mut t = 0.0;
            let id = match trig {
                Fidelity::Fast => name.to_string(),
                Fidelity::Exact => format!("{name}_libm"),
            };
            group.bench_function(id, |b| {
                b.iter(|| {
                    t = stepper.step(&mut rod, model, inputs, t);
                    // keep the state bounded: restart from the moving state now and then
                    if t > 0.05 {
                        rod = start.clone();
                        t = 0.0;
                    }
                })
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench_steps
}
criterion_main!(benches);
