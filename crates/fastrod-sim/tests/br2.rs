//! The BR2 arm with its three FREE chambers against `e1_br2_bend_twist.npz` (COBRA's model
//! with the ced7301 constants; p_bend = min(30t, 30) psi, p_CW = min(25t, 25) psi, 1.5 s):
//! every frame's positions to 1e-9 m, and the simulator's own force-evaluation strains to
//! `frame_kappa`/`frame_sigma` (PyElastica's mid-step values) to 1e-9.

mod common;

use common::*;
use fastrod_core::Vec3;
use fastrod_sim::{
    BR2_MAX_PRESSURE_PSI, Protocol, RunOptions, Schedule, SimulationSetup, Stepper, br2_chambers,
    simulate_run,
};

#[test]
fn br2_constants_are_the_published_ones() {
    let mut case = Case::open("e1_br2_bend_twist.npz");
    let chambers = br2_chambers();
    for (c, key) in chambers
        .iter()
        .zip(["offset_bend", "offset_cw", "offset_ccw"])
    {
        let o = case.list(key, &[]);
        let d = (c.offset - Vec3::new(o[0], o[1], o[2])).max_abs();
        assert!(d < 1e-18, "{key}: {d:e}");
    }
    assert_eq!(chambers[0].force_per_psi, case.scalar("k_bend_N_per_psi"));
    assert_eq!(
        chambers[1].couple_per_psi,
        case.scalar("k_twist_Nm_per_psi")
    );
    assert_eq!(
        chambers[2].couple_per_psi,
        -case.scalar("k_twist_Nm_per_psi")
    );
    assert_eq!(BR2_MAX_PRESSURE_PSI, case.scalar("pressure_max_psi"));
}

/// The reference's own loop: pressures set before every step, frames every 3333 steps.
#[test]
fn e1_frames_and_force_evaluation_strains() {
    let mut case = Case::open("e1_br2_bend_twist.npz");
    let setup = SimulationSetup::preset("br2").unwrap();
    let (mut rod, model) = setup.build();
    let mut stepper = Stepper::new(&rod, &model, 1e-5);
    let times = case.list("frame_time", &[]);
    let mut t = 0.0_f64;
    let (mut worst_x, mut worst_k, mut worst_s) = (0.0_f64, 0.0_f64, 0.0_f64);
    for step in 0..=150_000_usize {
        if step % 3333 == 0 {
            let f = step / 3333;
            assert_eq!(t, times[f], "frame {f} time");
            let x = case.vecs("frame_position", &[f]);
            let ex = max_dist(&rod.position, &x);
            let ek = abs_err_vec(&rod.fields.kappa, &case.vecs("frame_kappa", &[f]));
            let es = abs_err_vec(&rod.fields.sigma, &case.vecs("frame_sigma", &[f]));
            worst_x = worst_x.max(ex);
            worst_k = worst_k.max(ek);
            worst_s = worst_s.max(es);
            assert!(ex < 1e-9, "frame {f}: positions off by {ex:e} m");
            assert!(ek < 1e-9, "frame {f}: kappa off by {ek:e} 1/m");
            assert!(es < 1e-9, "frame {f}: sigma off by {es:e}");
        }
        if step == 150_000 {
            break;
        }
        let p = [(30.0 * t).min(30.0), (25.0 * t).min(25.0), 0.0];
        t = stepper.step(&mut rod, &model, &p, t);
    }
    println!("e1: worst positions {worst_x:.2e} m, kappa {worst_k:.2e} 1/m, sigma {worst_s:.2e}");
    let mean_kappa = rod.fields.kappa.iter().fold(Vec3::ZERO, |s, k| s + *k) * (1.0 / 99.0);
    println!("e1: mean kappa at 1.5 s = {:?}", mean_kappa.0);
    assert!((mean_kappa - Vec3::new(-0.04, 16.9, -14.2)).max_abs() < 0.1);
}

/// The same run through the library's schedule and recorder: frames at 30 Hz, posture to
/// 1e-9 m, and the recorded strains are the exact strains of the recorded pose.
#[test]
fn e1_through_simulate_run() {
    let mut case = Case::open("e1_br2_bend_twist.npz");
    let setup = SimulationSetup::preset("br2").unwrap();
    let schedule = Schedule::from_keyframes(&[
        ("bend", vec![(0.0, 0.0), (1.0, 30.0)]),
        ("twist_cw", vec![(0.0, 0.0), (1.0, 25.0)]),
    ]);
    let protocol = Protocol::single("e1", schedule, 1.5);
    let result = simulate_run(&setup, &protocol.runs[0], 0, &RunOptions::default(), None).unwrap();
    let times = case.list("frame_time", &[]);
    assert_eq!(result.frames.len(), times.len());
    for (f, frame) in result.frames.iter().enumerate() {
        assert_eq!(frame.time, times[f]);
        let x = case.vecs("frame_position", &[f]);
        let ex = max_dist(&frame.posture.position, &x);
        assert!(ex < 1e-9, "frame {f}: {ex:e} m");
        let back = fastrod_core::integrate(&setup.arm, &frame.strain);
        let round_trip = back.max_position_diff(&frame.posture);
        assert!(
            round_trip < 1e-12,
            "frame {f}: strains reproduce the pose to {round_trip:e} m"
        );
    }
}
