mod common;
use common::*;
use fastrod_core::{Arm, Objective, Workspace};
use fastrod_solve::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
#[ignore]
fn explore() {
    for (name, per) in [("br2", 3), ("octopus", 4)] {
        let arm = Arm::preset(name).unwrap();
        let map = cosine_basis(&arm, per);
        let basis = Basis::new(&arm, &map).unwrap();
        let obj = Objective::new(&arm);
        let mut ws = Workspace::new(&arm);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // noise-free in-basis
        for _ in 0..3 {
            let truth = basis_coefficients(&map, &mut rng, 1.0);
            let s = map.apply(&truth);
            let f = fastrod_core::MarkerFrame::exact(&arm, &s);
            let jt = obj.value(&arm, &s, &f, &mut ws).value;
            let mut lm = BasisLm::new(&basis, LmOptions::default()).unwrap();
            let mut c = vec![0.0; map.parameters()];
            let t = std::time::Instant::now();
            let r = lm.solve(&f, &mut c).unwrap();
            let dt = t.elapsed();
            let err: f64 = c
                .iter()
                .zip(&truth)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "{name} exact: J_true {jt:.4e} J {:.4e} it {} stop {:?} |c-c*| {err:.2e} {dt:?}",
                r.terms.value, r.iterations, r.stop
            );
        }
        // noisy out-of-basis, cold lm, lm-full, fb
        for _ in 0..2 {
            let s = smooth_strain(&arm, &mut rng, 1.0);
            let f = noisy_frame(&arm, &s, (0.002, 0.01), &mut rng);
            let jt = obj.value(&arm, &s, &f, &mut ws).value;
            let mut lm = BasisLm::new(&basis, LmOptions::default()).unwrap();
            let mut c = vec![0.0; map.parameters()];
            let t = std::time::Instant::now();
            let r = lm.solve(&f, &mut c).unwrap();
            eprintln!(
                "{name} noisy lm cold: J_true {jt:.4e} J {:.4e} it {} stop {:?} {:?}",
                r.terms.value,
                r.iterations,
                r.stop,
                t.elapsed()
            );
            let mut full = FullLm::new(&arm, LmOptions::default()).unwrap();
            let mut z = arm.rest_strain().clone();
            let t = std::time::Instant::now();
            let r = full.solve(&f, &mut z).unwrap();
            eprintln!(
                "{name} noisy lm-full cold: J {:.4e} it {} stop {:?} {:?}",
                r.terms.value,
                r.iterations,
                r.stop,
                t.elapsed()
            );
            for fixed in [true, false] {
                let mut fb = ForwardBackward::new(
                    &arm,
                    FbOptions {
                        fixed_base: fixed,
                        ..FbOptions::default()
                    },
                )
                .unwrap();
                let mut z = arm.rest_strain().clone();
                let t = std::time::Instant::now();
                match fb.solve(&f, &mut z) {
                    Ok(r) => eprintln!(
                        "{name} noisy fb cold fixed={fixed}: J {:.4e} it {} conv {} {:?}",
                        r.terms.value,
                        r.iterations,
                        r.converged,
                        t.elapsed()
                    ),
                    Err(e) => eprintln!("{name} fb: {e}"),
                }
            }
        }
    }
}

#[test]
#[ignore]
fn explore_fb() {
    for name in ["br2", "octopus"] {
        let arm = Arm::preset(name).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let s = smooth_strain(&arm, &mut rng, 1.0);
        let f = noisy_frame(&arm, &s, (0.002, 0.01), &mut rng);
        for step in [0.3, 1.0, 1.9] {
            let mut line = format!("{name} step {step}:");
            for cap in [1u32, 10, 100, 1000, 10000, 100000] {
                let mut fb = ForwardBackward::new(
                    &arm,
                    FbOptions {
                        step,
                        tolerance: 0.0,
                        max_iterations: cap,
                        ..FbOptions::default()
                    },
                )
                .unwrap();
                let mut z = arm.rest_strain().clone();
                match fb.solve(&f, &mut z) {
                    Ok(r) => line += &format!(" {cap}:{:.3e}", r.terms.value),
                    Err(e) => {
                        line += &format!(" {cap}: {e}");
                        break;
                    }
                }
            }
            let mut fb = ForwardBackward::new(
                &arm,
                FbOptions {
                    step,
                    ..FbOptions::default()
                },
            )
            .unwrap();
            let mut z = arm.rest_strain().clone();
            let r = fb.solve(&f, &mut z).unwrap();
            line += &format!(" | rule: {} it J {:.3e}", r.iterations, r.terms.value);
            eprintln!("{line}");
        }
    }
}

#[test]
#[ignore]
fn explore_fb_vs_full() {
    for (name, n) in [("br2", 12), ("octopus", 12), ("br2", 30)] {
        let arm = small_arm(name, n);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = smooth_strain(&arm, &mut rng, 1.0);
        let f = noisy_frame(&arm, &s, (0.002, 0.01), &mut rng);
        let mut full = FullLm::new(
            &arm,
            LmOptions {
                tolerance: 1e-14,
                ..LmOptions::default()
            },
        )
        .unwrap();
        let mut z = arm.rest_strain().clone();
        let r = full.solve(&f, &mut z).unwrap();
        let mut line = format!(
            "{name} n={n}: lm-full J {:.6e} it {} |",
            r.terms.value, r.iterations
        );
        for cap in [1000u32, 10000, 100000, 300000] {
            let mut fb = ForwardBackward::new(
                &arm,
                FbOptions {
                    tolerance: 0.0,
                    max_iterations: cap,
                    fixed_base: false,
                    step: 1.5,
                    ..FbOptions::default()
                },
            )
            .unwrap();
            let mut z = arm.rest_strain().clone();
            let t = std::time::Instant::now();
            let r = fb.solve(&f, &mut z).unwrap();
            line += &format!(" {cap}:{:.6e} ({:?})", r.terms.value, t.elapsed());
        }
        eprintln!("{line}");
    }
}

#[test]
#[ignore]
fn explore_fb_vs_full_eta() {
    for (name, n, eta) in [
        ("br2", 8, 1.0),
        ("octopus", 8, 1.0),
        ("br2", 8, 10.0),
        ("octopus", 8, 10.0),
        ("br2", 16, 1.0),
    ] {
        let mut spec = small_arm(name, n).spec().clone();
        spec.reconstruction.eta = eta;
        let arm = Arm::from_spec(spec).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = smooth_strain(&arm, &mut rng, 1.0);
        let f = noisy_frame(&arm, &s, (0.01, 0.05), &mut rng);
        let mut full = FullLm::new(
            &arm,
            LmOptions {
                tolerance: 1e-14,
                ..LmOptions::default()
            },
        )
        .unwrap();
        let mut z = arm.rest_strain().clone();
        let r = full.solve(&f, &mut z).unwrap();
        let mut line = format!(
            "{name} n={n} eta={eta}: lm-full J {:.8e} it {} {:?} |",
            r.terms.value, r.iterations, r.stop
        );
        for cap in [1000u32, 10000, 30000, 100000] {
            let mut fb = ForwardBackward::new(
                &arm,
                FbOptions {
                    tolerance: 0.0,
                    max_iterations: cap,
                    fixed_base: false,
                    step: 1.5,
                    ..FbOptions::default()
                },
            )
            .unwrap();
            let mut z = arm.rest_strain().clone();
            let t = std::time::Instant::now();
            let r = fb.solve(&f, &mut z).unwrap();
            line += &format!(" {cap}:{:.8e} ({:?})", r.terms.value, t.elapsed());
        }
        eprintln!("{line}");
    }
}
