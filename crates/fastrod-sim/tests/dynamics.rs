//! Dynamics `c1` (release of the bent REF rod, undamped) and `c2` (the same with gravity and
//! the old-protocol damper `damping_constant = 0.05`): tip trajectories every 10 steps over
//! 0.5 s to 1e-9 m.

mod common;

use common::*;
use fastrod_core::Vec3;
use fastrod_sim::{Damping, Gravity, Model, OneEndFixed, Rod, Stepper};

fn release(file: &str, damped: bool) {
    let mut case = Case::open(file);
    let mut rod = Rod::new(&ref_arm());
    case.load_state(&mut rod, "init_", &[]);
    let mut model = Model {
        boundary: Some(OneEndFixed::at_base_of(&rod)),
        ..Model::default()
    };
    if damped {
        model.forcings.push(Box::new(Gravity {
            acceleration: Vec3::new(0.0, 0.0, -9.80665),
        }));
        model.dampers.push(Damping::DampingConstant {
            damping_constant: 0.05,
        });
    }
    let tip_time = case.list("tip_time", &[]);
    let tip = case.array("tip_position");
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    for (i, &tt) in tip_time.iter().enumerate() {
        if i > 0 {
            for _ in 0..10 {
                t = stepper.step(&mut rod, &model, &[], t);
            }
        }
        assert_eq!(t, tt, "time of sample {i}");
        let want = Vec3::new(tip[[i, 0]], tip[[i, 1]], tip[[i, 2]]);
        let err = (rod.position[100] - want).norm();
        worst = worst.max(err);
        assert!(err < 1e-9, "{file}: tip at t = {t} off by {err:e} m");
    }
    let final_err = max_dist(&rod.position, &case.vecs("final_position", &[]));
    println!(
        "{file}: {} tip samples, worst {worst:.2e} m; final nodes {final_err:.2e} m",
        tip_time.len()
    );
    assert!(final_err < 1e-9);
}

#[test]
fn c1_release_undamped() {
    release("c1_release_undamped.npz", false);
}

#[test]
fn c2_release_gravity_old_damper() {
    release("c2_release_gravity_damped.npz", true);
}
