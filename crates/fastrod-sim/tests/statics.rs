//! Statics `a1` (gravity), `a2` (ramped tip force), `b1` (uniform bending couple), `b2`
//! (uniform twisting couple): the REF cantilever settled with PyElastica's uniform damper
//! (γ = 40/s, dt = 1e-5 s, 1.5 s = 150 000 steps); final states to 1e-9 m.

mod common;

use common::*;
use fastrod_core::Vec3;
use fastrod_sim::{
    Actuator, Damping, EndpointForces, Forcing, Gravity, Model, OneEndFixed, Rod, Schedule,
    Stepper, UniformInternalCouple,
};

const TOL_M: f64 = 1e-9;

fn settle(
    forcings: Vec<Box<dyn Forcing>>,
    actuators: Vec<Box<dyn Actuator>>,
    schedule: Schedule,
) -> Rod {
    let mut rod = Rod::new(&ref_arm());
    let model = Model {
        boundary: Some(OneEndFixed::at_base_of(&rod)),
        forcings,
        dampers: vec![Damping::Uniform {
            uniform_damping_constant: 40.0,
        }],
        actuators,
    };
    let names = model.actuator_names();
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let mut t = 0.0;
    let mut inputs = vec![0.0; names.len()];
    for _ in 0..150_000 {
        for (u, n) in inputs.iter_mut().zip(&names) {
            *u = schedule.signal(n).map_or(0.0, |s| s.value(t));
        }
        t = stepper.step(&mut rod, &model, &inputs, t);
    }
    rod
}

fn compare_final(case: &mut Case, rod: &Rod) {
    let x = case.vecs("position", &[]);
    let err = max_dist(&rod.position, &x);
    let q = case.directors("director", &[]);
    let qerr = rel_err_mat(&rod.material_from_lab, &q);
    let kerr = abs_err_vec(&rod.fields.kappa, &case.vecs("kappa", &[]));
    println!(
        "{}: max |x − x_ref| = {err:.2e} m, directors {qerr:.2e}, kappa {kerr:.2e} 1/m, tip {:?}",
        case.name, rod.position[100].0
    );
    assert!(err < TOL_M, "{}: positions off by {err:e} m", case.name);
    assert!(qerr < TOL_M, "{}: directors off by {qerr:e}", case.name);
}

#[test]
fn a1_gravity_cantilever() {
    let mut case = Case::open("a1_gravity.npz");
    let rod = settle(
        vec![Box::new(Gravity {
            acceleration: Vec3::new(0.0, 0.0, -9.80665),
        })],
        vec![],
        Schedule::idle(),
    );
    compare_final(&mut case, &rod);
}

#[test]
fn a2_tip_force_cantilever() {
    let mut case = Case::open("a2_tipforce.npz");
    let rod = settle(
        vec![Box::new(EndpointForces {
            start: Vec3::ZERO,
            end: Vec3::new(0.0, 0.0, -0.2),
            ramp_up_time: 0.2,
        })],
        vec![],
        Schedule::idle(),
    );
    compare_final(&mut case, &rod);
}

fn couple_case(file: &str) {
    let mut case = Case::open(file);
    let couple = case.list("internal_couple_material", &[]);
    let rod = settle(
        vec![],
        vec![Box::new(UniformInternalCouple {
            name: "couple".into(),
            couple: Vec3::new(couple[0], couple[1], couple[2]),
        })],
        // the reference ramps min(1, t/0.2) at the mid-step time, this at the step's start:
        // the settled state is the same
        Schedule::from_keyframes(&[("couple", vec![(0.0, 0.0), (0.2, 1.0)])]),
    );
    compare_final(&mut case, &rod);
    let exact = case.list("kappa_exact", &[]);
    let k = rod.fields.kappa[50];
    assert!(
        (k - Vec3::new(exact[0], exact[1], exact[2])).max_abs() < 1e-6,
        "{k:?}"
    );
}

#[test]
fn b1_uniform_bending_couple() {
    couple_case("b1_bend.npz");
}

#[test]
fn b2_uniform_twisting_couple() {
    couple_case("b2_twist.npz");
}
