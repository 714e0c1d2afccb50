//! Steps per second of the 100-element rod: bare (clamped base only), with gravity and the
//! old-protocol damper, and the BR2 arm with its three chambers pressurised. Each starts
//! from a bent, moving BR2 state (20 ms after a fast pressure ramp), so that every rotation
//! has a non-zero angle. Criterion's throughput is in steps/s.
//!
//! The octopus arm (muscles, water drag, legacy ν damping) from a moving state: at rest
//! inputs (drag and damping only), with the activation pattern of a reach (the controller's
//! largest activation per group for grid target 21: TM 0.9, LM0–LM2 1, LM3 0, OM_pos 0,
//! OM_neg 0.35), and with all 13 muscles active. The energy-shaping controller: one
//! iteration (throughput 1 = iterations/s), and a whole target (grid target 21, 53,540
//! iterations).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fastrod_core::Vec3;
use fastrod_sim::{
    ControllerOptions, Damping, EnergyShapingController, Fidelity, Gravity, Model, MuscleGroup,
    OneEndFixed, Rod, SimulationSetup, Stepper, TargetPose, grid_target,
};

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

/// The octopus arm 20 ms into a reach-like activation.
fn moving_octopus_state() -> (Rod, Model) {
    let setup = SimulationSetup::preset("octopus").expect("preset");
    let (mut rod, model) = setup.build();
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let mut t = 0.0_f64;
    let a = [0.9, 1.0, 1.0, 1.0, 0.0, 0.0, 0.35];
    for _ in 0..2000 {
        t = stepper.step(&mut rod, &model, &a, t);
    }
    (rod, model)
}

fn bench_octopus(c: &mut Criterion) {
    let (start, model) = moving_octopus_state();
    let mut group = c.benchmark_group("octopus_step");
    group.throughput(Throughput::Elements(1));
    let configs: [(&str, [f64; 7]); 3] = [
        ("drag_damping_100", [0.0; 7]),
        (
            "reach_muscles_drag_100",
            [0.9, 1.0, 1.0, 1.0, 0.0, 0.0, 0.35],
        ),
        (
            "all_muscles_drag_100",
            [0.2, 0.5, 0.3, 0.4, 0.25, 0.3, 0.35],
        ),
    ];
    for (name, inputs) in configs {
        let mut rod = start.clone();
        let mut stepper = Stepper::new(&rod, &model, 1e-5);
        let mut t = 0.0;
        group.bench_function(name, |b| {
            b.iter(|| {
                t = stepper.step(&mut rod, &model, &inputs, t);
                if t > 0.05 {
                    rod = start.clone();
                    t = 0.0;
                }
            })
        });
    }
    group.finish();
}

fn octopus_controller() -> EnergyShapingController {
    let setup = SimulationSetup::preset("octopus").expect("preset");
    let (rod, model) = setup.build();
    let groups: Vec<MuscleGroup> = model.muscle_groups().into_iter().cloned().collect();
    let x = grid_target(21, setup.arm.length());
    let target = TargetPose::coomm(x, rod.position[0], rod.position[100], true).expect("target");
    EnergyShapingController::new(&rod, &groups, target, ControllerOptions::default())
}

fn bench_controller(c: &mut Criterion) {
    let mut group = c.benchmark_group("controller");
    group.throughput(Throughput::Elements(1));
    let mut ctl = octopus_controller();
    for _ in 0..5000 {
        ctl.iterate();
    }
    let fresh = ctl.clone();
    group.bench_function("iteration", |b| {
        b.iter(|| {
            if ctl.iterate() {
                ctl = fresh.clone();
            }
        })
    });
    group.sample_size(10);
    group.bench_function("target_21", |b| {
        b.iter(|| {
            let r = octopus_controller().run();
            assert_eq!(r.iterations, 53_540);
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench_steps, bench_octopus, bench_controller
}
criterion_main!(benches);
