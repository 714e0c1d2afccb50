//! Levenberg–Marquardt in a basis and on the full strain: convergence to the optimum of
//! `J` (noise-free in-basis frames reach `J` of their true strains), the closed-form
//! Jacobian and gradient of the full-strain solver against finite differences and the
//! adjoint, the posterior covariance (in a basis) and variances (full strain, against a
//! dense inverse), the Huber weight, warm starts, bad settings.

mod common;

use common::*;
use fastrod_core::dense as cholesky;
use fastrod_core::objective::{energy_weights, residuals};
use fastrod_core::{Arm, MarkerFrame, NormalEquations, Objective, Strain, Vec3, Workspace, so3};
use fastrod_solve::{Basis, BasisLm, FullLm, LmOptions, SolveError, StopReason};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn tight() -> LmOptions {
    LmOptions {
        tolerance: 1e-13,
        gradient_tolerance: 1e-11,
        ..LmOptions::default()
    }
}

#[test]
fn noise_free_frames_in_the_basis_reach_the_true_strains_objective() {
    for (name, per) in [("br2", 3), ("octopus", 4)] {
        let arm = Arm::preset(name).unwrap();
        let map = cosine_basis(&arm, per);
        let basis = Basis::new(&arm, &map).unwrap();
        let obj = Objective::new(&arm);
        let mut ws = Workspace::new(&arm);
        let mut lm = BasisLm::new(&basis, tight()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..4 {
            let truth = basis_coefficients(&map, &mut rng, 1.0);
            let strain = map.apply(&truth);
            let frame = MarkerFrame::exact(&arm, &strain);
            let j_true = obj.value(&arm, &strain, &frame, &mut ws).value;
            let mut c = vec![0.0; map.parameters()];
            let r = lm.solve(&frame, &mut c).unwrap();
            eprintln!(
                "{name}: J(truth) {j_true:.6e}, J {:.6e} after {} iterations ({:?})",
                r.terms.value, r.iterations, r.stop
            );
            assert!(r.stop.converged(), "{name}: {:?}", r.stop);
            assert!(r.iterations <= 15, "{name}: {} iterations", r.iterations);
            // the optimum is at most J(truth) (Φ = 0 there) and within 0.1 % of it
            assert!(r.terms.value <= j_true * (1.0 + 1e-9));
            assert!(
                r.terms.value >= 0.999 * j_true,
                "{name}: {} vs {j_true}",
                r.terms.value
            );
            let err = c
                .iter()
                .zip(&truth)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-2, "{name}: coefficients off by {err}");
            // the workspace holds the answer's posture
            let again = obj.value(&arm, &map.apply(&c), &frame, &mut ws);
            assert!((again.value - r.terms.value).abs() <= 1e-12 * r.terms.value);
            assert!(lm.workspace().posture.max_position_diff(&ws.posture) < 1e-15);
        }
    }
}

#[test]
fn warm_starts_converge_in_a_few_iterations() {
    let arm = Arm::preset("octopus").unwrap();
    let map = cosine_basis(&arm, 4);
    let basis = Basis::new(&arm, &map).unwrap();
    let strains = trajectory(&arm, 12, 3);
    let rec = recording(&arm, &strains, (0.002, 0.01), 4);
    let mut lm = BasisLm::new(&basis, LmOptions::default()).unwrap();
    let mut c = vec![0.0; map.parameters()];
    let mut iterations = Vec::new();
    for f in &rec.frames {
        let r = lm.solve(f, &mut c).unwrap();
        assert!(r.stop.converged());
        iterations.push(r.iterations);
    }
    eprintln!("iterations per frame, warm: {iterations:?}");
    let warm_max = *iterations[1..].iter().max().unwrap();
    assert!(warm_max <= 6, "warm frames took {iterations:?}");
}

#[test]
fn covariance_is_the_inverse_gauss_newton_matrix() {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_basis(&arm, 3);
    let basis = Basis::new(&arm, &map).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let s = smooth_strain(&arm, &mut rng, 1.0);
    let frame = noisy_frame(&arm, &s, (0.003, 0.01), &mut rng);
    let mut lm = BasisLm::new(
        &basis,
        LmOptions {
            covariance: true,
            ..tight()
        },
    )
    .unwrap();
    let p = map.parameters();
    let mut c = vec![0.0; p];
    lm.solve(&frame, &mut c).unwrap();
    let cov = lm.covariance().expect("a covariance").to_vec();
    let mut ne = NormalEquations::new(arm.marker_count(), p);
    let mut ws = Workspace::new(&arm);
    Objective::new(&arm).normal_equations(&arm, &map, basis.energy(), &c, &frame, &mut ws, &mut ne);
    for i in 0..p {
        assert!(cov[i * p + i] > 0.0);
        for j in 0..p {
            assert!((cov[i * p + j] - cov[j * p + i]).abs() <= 1e-12 * cov[i * p + i].abs());
            let e: f64 = (0..p).map(|k| ne.hessian[i * p + k] * cov[k * p + j]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((e - want).abs() < 1e-8, "(H·C)[{i}][{j}] = {e}");
        }
    }
    // without asking, none
    let mut plain = BasisLm::new(&basis, LmOptions::default()).unwrap();
    plain.solve(&frame, &mut c).unwrap();
    assert!(plain.covariance().is_none());
}

/// A sum in double-double (`hi + lo`) for the dense reference: products exact by FMA,
/// sums by Knuth's two-sum (Ogita, Rump & Oishi 2005, "Accurate sum and dot product").
#[derive(Clone, Copy, Default)]
struct Dd {
    hi: f64,
    lo: f64,
}

impl Dd {
    fn add(&mut self, x: f64) {
        let s = self.hi + x;
        let b = s - self.hi;
        self.lo += (self.hi - (s - b)) + (x - b);
        self.hi = s;
    }

    fn add_product(&mut self, a: f64, b: f64) {
        let p = a * b;
        self.add(p);
        self.lo += a.mul_add(b, -p);
    }

    fn value(self) -> f64 {
        self.hi + self.lo
    }
}

/// `diag(H⁻¹)` of `H = W + UᵀU` (the energy weights `W` of the variables in `order`,
/// the solver's rows `U`) by a dense Cholesky inverse, plain and with `H` formed and the
/// residuals `e_j − H·x` taken in double-double for three steps of iterative refinement
/// per column (accurate to round-off in the result whatever the conditioning of the
/// products `UᵀU`).
fn dense_variance(
    arm: &Arm,
    rows: &[f64],
    order: &[(fastrod_core::StrainComponent, usize)],
) -> (Vec<f64>, Vec<f64>) {
    let big_n = order.len();
    let w = energy_weights(arm);
    let mut hi = vec![0.0; big_n * big_n];
    let mut lo = vec![0.0; big_n * big_n];
    for a in 0..big_n {
        for b in 0..big_n {
            let mut acc = Dd::default();
            if a == b {
                let (c, i) = order[a];
                acc.add(w.get(c, i));
            }
            for u in rows.chunks_exact(big_n) {
                acc.add_product(u[a], u[b]);
            }
            hi[a * big_n + b] = acc.value();
            lo[a * big_n + b] = acc.lo - (hi[a * big_n + b] - acc.hi);
        }
    }
    let mut l = hi.clone();
    cholesky::factor_in_place(&mut l, big_n).expect("H positive definite");
    let mut plain = Vec::with_capacity(big_n);
    let mut refined = Vec::with_capacity(big_n);
    let mut x = vec![0.0; big_n];
    let mut d = vec![0.0; big_n];
    for j in 0..big_n {
        x.fill(0.0);
        x[j] = 1.0;
        cholesky::solve_in_place(&l, big_n, &mut x);
        plain.push(x[j]);
        for _ in 0..3 {
            for (i, di) in d.iter_mut().enumerate() {
                let mut acc = Dd::default();
                acc.add(if i == j { 1.0 } else { 0.0 });
                for k in 0..big_n {
                    acc.add_product(-hi[i * big_n + k], x[k]);
                    acc.add_product(-lo[i * big_n + k], x[k]);
                }
                *di = acc.value();
            }
            cholesky::solve_in_place(&l, big_n, &mut d);
            for (x, d) in x.iter_mut().zip(&d) {
                *x += d;
            }
        }
        refined.push(x[j]);
    }
    (plain, refined)
}

/// The full-strain variances (Woodbury, `O(N·m²)`) against the diagonal of a dense
/// inverse of `H` at the answer (refined in double-double), for BR2 (297 variables),
/// plain and with the Huber weight, and the octopus arm (597) and a 12-element one, each
/// with an occluded marker; without `covariance` none, and the iteration itself
/// unchanged (same answer, bit for bit).
#[test]
fn full_strain_variance_is_the_diagonal_of_the_inverse_gauss_newton_matrix() {
    // (name, arm, Huber threshold, tolerance): the 12-element octopus arm (thin, 0.8 cm,
    // so a weak prior) has posteriors 2·10⁶ times tighter than the prior, where both the
    // Woodbury and the plain dense inverse lose digits to the conditioning of the
    // products (`UUᵀ`, `UᵀU`; measured 2.6e-9 and 5.4e-9 off the refined inverse)
    for (name, arm, huber, tolerance) in [
        ("br2", Arm::preset("br2").unwrap(), None, 1e-9),
        ("br2 huber", Arm::preset("br2").unwrap(), Some(0.01), 1e-9),
        ("octopus", Arm::preset("octopus").unwrap(), None, 1e-9),
        ("octopus-12", small_arm("octopus", 12), None, 1e-8),
    ] {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let s = smooth_strain(&arm, &mut rng, 1.0);
        let mut frame = noisy_frame(&arm, &s, (0.003, 0.01), &mut rng);
        if name.starts_with("octopus") {
            frame.valid[1] = false;
        }
        let opts = LmOptions {
            huber,
            max_iterations: 500,
            ..tight()
        };
        let mut lm = FullLm::new(
            &arm,
            LmOptions {
                covariance: true,
                ..opts
            },
        )
        .unwrap();
        let mut z = arm.rest_strain().clone();
        let r = lm.solve(&frame, &mut z).unwrap();
        assert!(r.stop.converged(), "{name}: {:?}", r.stop);
        let var = lm.variance().expect("variances").to_vec();
        assert_eq!(var.len(), lm.variables());
        let (rows, order) = lm.jacobian_rows();
        assert_eq!(order, lm.variable_order());
        let (dense, exact) = dense_variance(&arm, rows, &order);
        let w = energy_weights(&arm);
        let relative = |a: f64, b: f64| (a - b).abs() / b;
        let (mut worst, mut worst_dense, mut tightest) = (0.0_f64, 0.0_f64, 1.0_f64);
        for (j, (c, i)) in order.iter().enumerate() {
            assert!(var[j] > 0.0 && var[j].is_finite(), "{name}: {j}");
            worst = worst.max(relative(var[j], exact[j]));
            worst_dense = worst_dense.max(relative(dense[j], exact[j]));
            // the markers only tighten the prior 1/W
            let prior = 1.0 / w.get(*c, *i);
            assert!(var[j] <= prior * (1.0 + 1e-12), "{name}: {j}");
            tightest = tightest.min(var[j] / prior);
        }
        eprintln!(
            "{name}: {} variances, worst relative difference to the refined dense inverse \
             {worst:.2e} (the plain dense inverse's own {worst_dense:.2e}; posterior/prior \
             variance down to {tightest:.1e})",
            var.len()
        );
        assert!(worst < tolerance, "{name}: relative difference {worst:e}");

        // without asking: none, and the same answer bit for bit
        let mut plain = FullLm::new(&arm, opts).unwrap();
        let mut z_plain = arm.rest_strain().clone();
        let rp = plain.solve(&frame, &mut z_plain).unwrap();
        assert!(plain.variance().is_none());
        assert_eq!(z_plain, z, "{name}");
        assert_eq!(rp.iterations, r.iterations);
        assert_eq!(rp.terms, r.terms);
    }
}

/// The cost of the variances: a warm sequence of BR2 and octopus frames solved with and
/// without `covariance` (the variances are computed once per solve, after the iteration).
#[test]
fn full_strain_variance_costs_one_woodbury_pass_per_frame() {
    use std::time::Instant;
    for name in ["br2", "octopus"] {
        let arm = Arm::preset(name).unwrap();
        let strains = trajectory(&arm, 40, 8);
        let rec = recording(&arm, &strains, (0.002, 0.01), 9);
        let mut times = [0.0; 2];
        let mut answers = Vec::new();
        for (k, covariance) in [false, true].into_iter().enumerate() {
            let mut lm = FullLm::new(
                &arm,
                LmOptions {
                    covariance,
                    ..LmOptions::default()
                },
            )
            .unwrap();
            let mut z = arm.rest_strain().clone();
            // one untimed pass to warm up, then the best of three
            let mut best = f64::INFINITY;
            for pass in 0..4 {
                z = arm.rest_strain().clone();
                let start = Instant::now();
                for f in &rec.frames {
                    lm.solve(f, &mut z).unwrap();
                    assert_eq!(lm.variance().is_some(), covariance);
                }
                if pass > 0 {
                    best = best.min(start.elapsed().as_secs_f64() / rec.frames.len() as f64);
                }
            }
            times[k] = best;
            answers.push(z);
        }
        assert_eq!(answers[0], answers[1], "{name}: the iteration changed");
        eprintln!(
            "{name}: {:.1} µs per warm frame without variances, {:.1} µs with (+{:.1} µs)",
            times[0] * 1e6,
            times[1] * 1e6,
            (times[1] - times[0]) * 1e6
        );
    }
}

#[test]
fn huber_weight_resists_an_outlier_marker() {
    let arm = Arm::preset("octopus").unwrap();
    let map = cosine_basis(&arm, 4);
    let basis = Basis::new(&arm, &map).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let truth = basis_coefficients(&map, &mut rng, 1.0);
    let strain = map.apply(&truth);
    let mut frame = noisy_frame(&arm, &strain, (0.001, 0.005), &mut rng);
    // marker 5 is a bad detection: 3 cm off and turned by 0.5 rad
    frame.position[5] += Vec3::new(0.03, -0.02, 0.01);
    frame.lab_from_material[5] = frame.lab_from_material[5] * so3::exp(Vec3::new(0.5, 0.0, 0.2));
    let posture = fastrod_core::integrate(&arm, &strain);
    let mut errors = Vec::new();
    for huber in [None, Some(0.02)] {
        let mut lm = BasisLm::new(&basis, LmOptions { huber, ..tight() }).unwrap();
        let mut c = vec![0.0; map.parameters()];
        let r = lm.solve(&frame, &mut c).unwrap();
        assert!(r.stop.converged());
        if huber.is_none() {
            assert_eq!(r.robust_value, r.terms.value);
        } else {
            assert!(r.robust_value < r.terms.value);
        }
        let err = lm.workspace().posture.max_position_diff(&posture);
        eprintln!(
            "huber {huber:?}: J {:.4e}, worst node error {:.2} mm",
            r.terms.value,
            err * 1e3
        );
        errors.push(err);
    }
    assert!(
        errors[1] < 0.5 * errors[0],
        "Huber {:.4} m vs plain {:.4} m",
        errors[1],
        errors[0]
    );
}

/// The rows of the full-strain Jacobian against central differences of the marker
/// residuals (the rotation rows through `vec(hat(δφ)·R)`), and its gradient against the
/// adjoint of `fastrod-core`.
#[test]
fn full_strain_jacobian_and_gradient_match_finite_differences() {
    for (name, n) in [("br2", 12), ("octopus", 12)] {
        let base = small_arm(name, n);
        let l = base.length();
        // markers before the first centre, between centres, at a node and at the tip
        let arm = base
            .with_markers(vec![
                0.3 * base.rest_lengths()[0],
                0.37 * l,
                0.5 * l,
                0.81 * l,
                l,
            ])
            .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let strain = smooth_strain(&arm, &mut rng, 1.0);
        let mut frame = noisy_frame(
            &arm,
            &smooth_strain(&arm, &mut rng, 1.0),
            (0.01, 0.05),
            &mut rng,
        );
        frame.valid[2] = false;
        let mut lm = FullLm::new(
            &arm,
            LmOptions {
                max_iterations: 1,
                ..LmOptions::default()
            },
        )
        .unwrap();
        let mut start = strain.clone();
        lm.solve(&frame, &mut start).unwrap();
        let (rows, order) = lm.jacobian_rows();
        let vars = order.len();
        let obj = Objective::new(&arm);
        let (wx, wr) = (obj.position_weight(), obj.rotation_weight());
        let energy_rows = 3 * (n - 1) + 3 * n;
        let valid: Vec<usize> = (0..arm.marker_count())
            .filter(|&m| frame.valid[m])
            .collect();
        assert_eq!(rows.len(), 6 * valid.len() * vars);
        let mut ws = Workspace::new(&arm);
        obj.value(&arm, &strain, &frame, &mut ws);
        let h = 1e-6;
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for (j, (c, i)) in order.iter().enumerate() {
            let mut sp = strain.clone();
            *sp.get_mut(*c, *i) += h;
            let rp = residuals(&obj, &arm, &sp, &frame);
            let mut sm = strain.clone();
            *sm.get_mut(*c, *i) -= h;
            let rm = residuals(&obj, &arm, &sm, &frame);
            for (v, m) in valid.iter().enumerate() {
                let fd = |k: usize| {
                    (rp[energy_rows + 12 * v + k] - rm[energy_rows + 12 * v + k]) / (2.0 * h)
                };
                for a in 0..3 {
                    let ours = rows[(6 * v + a) * vars + j] / wx.sqrt() * wx.sqrt();
                    worst = worst.max((ours - fd(a)).abs());
                    scale = scale.max(fd(a).abs());
                }
                // rotation rows: √(2w_R)·δφ → √w_R·vec(hat(δφ)·R)
                let dphi = Vec3::new(
                    rows[(6 * v + 3) * vars + j],
                    rows[(6 * v + 4) * vars + j],
                    rows[(6 * v + 5) * vars + j],
                ) * (1.0 / (2.0 * wr).sqrt());
                let d = so3::hat(dphi) * ws.marker_pose[*m].lab_from_material;
                for a in 0..3 {
                    for b in 0..3 {
                        let ours = wr.sqrt() * d.0[a][b];
                        let want = fd(3 + 3 * a + b);
                        worst = worst.max((ours - want).abs());
                        scale = scale.max(want.abs());
                    }
                }
            }
        }
        eprintln!(
            "{name}: full-strain Jacobian error {:.2e} of {scale:.2e}",
            worst
        );
        assert!(
            worst < 1e-6 * scale,
            "{name}: Jacobian error {worst:e} of {scale:e}"
        );

        // gradient: the first step of an undamped solve from `strain` is along it; compare
        // the solver's gradient with the adjoint
        let grad = lm.gradient().to_vec();
        let mut adj = Strain::zeros(n);
        obj.value_and_gradient(&arm, &strain, &frame, &mut ws, &mut adj);
        let adj_flat: Vec<f64> = order.iter().map(|(c, i)| adj.get(*c, *i)).collect();
        let gscale = adj_flat.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let gerr = grad
            .iter()
            .zip(&adj_flat)
            .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(
            gerr < 1e-10 * gscale,
            "{name}: gradient error {gerr:e} of {gscale:e}"
        );
    }
}

#[test]
fn full_strain_reaches_a_lower_objective_than_a_basis() {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_basis(&arm, 3);
    let basis = Basis::new(&arm, &map).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let s = smooth_strain(&arm, &mut rng, 1.0);
    let frame = noisy_frame(&arm, &s, (0.002, 0.01), &mut rng);
    let mut lm = BasisLm::new(&basis, tight()).unwrap();
    let mut c = vec![0.0; map.parameters()];
    let in_basis = lm.solve(&frame, &mut c).unwrap();
    let mut full = FullLm::new(&arm, LmOptions::default()).unwrap();
    let mut z = map.apply(&c);
    let r = full.solve(&frame, &mut z).unwrap();
    eprintln!(
        "J in the basis {:.4e}, on the full strain {:.4e} ({} iterations, {:?})",
        in_basis.terms.value, r.terms.value, r.iterations, r.stop
    );
    assert!(r.stop.converged());
    assert!(r.terms.value < in_basis.terms.value);
    // the fixed stretch stays at rest
    assert!(z.nu.iter().all(|v| *v == Vec3::Z));
}

#[test]
fn bad_settings_and_inputs_are_refused_with_the_option_named() {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_basis(&arm, 3);
    let basis = Basis::new(&arm, &map).unwrap();
    for (opts, needle) in [
        (
            LmOptions {
                max_iterations: 0,
                ..LmOptions::default()
            },
            "`LmOptions::max_iterations`",
        ),
        (
            LmOptions {
                tolerance: -1.0,
                ..LmOptions::default()
            },
            "`LmOptions::tolerance`",
        ),
        (
            LmOptions {
                damping: 0.0,
                ..LmOptions::default()
            },
            "`LmOptions::damping`",
        ),
        (
            LmOptions {
                huber: Some(f64::NAN),
                ..LmOptions::default()
            },
            "`LmOptions::huber`",
        ),
        (
            LmOptions {
                step_tolerance: f64::INFINITY,
                ..LmOptions::default()
            },
            "`LmOptions::step_tolerance`",
        ),
    ] {
        let e = BasisLm::new(&basis, opts).unwrap_err();
        assert!(matches!(e, SolveError::InvalidOption { .. }));
        assert!(e.to_string().contains(needle), "{e}");
        let e = FullLm::new(&arm, opts).unwrap_err();
        assert!(e.to_string().contains(needle), "{e}");
    }
    // a basis that changes what the arm holds fixed, or on another grid
    let octopus = Arm::preset("octopus").unwrap();
    let e = Basis::new(&arm, &cosine_basis(&octopus, 2)).unwrap_err();
    assert!(matches!(e, SolveError::BasisMismatch { .. }), "{e}");
    assert!(e.to_string().contains("holds fixed"), "{e}");
    let small = small_arm("br2", 20);
    let e = Basis::new(&small, &map).unwrap_err();
    assert!(e.to_string().contains("20"), "{e}");
    // NaN frames, no valid marker, wrong buffer sizes
    let mut lm = BasisLm::new(&basis, LmOptions::default()).unwrap();
    let mut frame = MarkerFrame::exact(&arm, arm.rest_strain());
    frame.position[1].0[0] = f64::NAN;
    let mut c = vec![0.0; map.parameters()];
    let e = lm.solve(&frame, &mut c).unwrap_err();
    assert!(
        matches!(e, SolveError::Frame { .. }) && e.to_string().contains("NaN"),
        "{e}"
    );
    frame.valid = vec![false; 3];
    assert!(matches!(
        lm.solve(&frame, &mut c),
        Err(SolveError::NoValidMarkers { .. })
    ));
    let frame = MarkerFrame::exact(&arm, arm.rest_strain());
    assert!(matches!(
        lm.solve(&frame, &mut [0.0; 2]),
        Err(SolveError::Size { .. })
    ));
    let mut full = FullLm::new(&arm, LmOptions::default()).unwrap();
    assert!(matches!(
        full.solve(&frame, &mut Strain::straight(7)),
        Err(SolveError::Size { .. })
    ));
    let e = lm.solve(&frame, &mut [f64::NAN; 9]).unwrap_err();
    assert!(e.to_string().contains("NaN"), "{e}");
    // a capped solve can be required to converge
    let mut capped = BasisLm::new(
        &basis,
        LmOptions {
            max_iterations: 1,
            require_convergence: true,
            ..tight()
        },
    )
    .unwrap();
    let bent = MarkerFrame::exact(&arm, &map.apply(&[2.0; 9]));
    match capped.solve(&bent, &mut c) {
        Err(SolveError::NotConverged {
            iterations,
            best,
            coefficients,
            ..
        }) => {
            assert_eq!(iterations, 1);
            assert_eq!(best.elements(), arm.elements());
            assert_eq!(coefficients.len(), 9);
        }
        other => panic!("{other:?}"),
    }
    let _ = StopReason::IterationCap;
}

/// Regression: warm-started from a distant frame, undamped full-strain steps used to coil
/// the rod into a spurious minimum (`max |κ| ≈ 1500 1/m`, `J` 20 000× the cold answer's);
/// the step bound keeps it in the basin the cold start finds.
#[test]
fn full_strain_warm_start_from_a_distant_frame_does_not_coil() {
    let arm = Arm::preset("br2").unwrap();
    let strains = trajectory(&arm, 6, 11);
    let rec = recording(&arm, &strains, (0.002, 0.01), 12);
    let mut full = FullLm::new(&arm, LmOptions::default()).unwrap();
    let mut z = arm.rest_strain().clone();
    full.solve(&rec.frames[4], &mut z).unwrap();
    let warm = full.solve(&rec.frames[5], &mut z).unwrap();
    let worst = z.kappa.iter().map(|v| v.max_abs()).fold(0.0, f64::max);
    let mut cold_z = arm.rest_strain().clone();
    let cold = full.solve(&rec.frames[5], &mut cold_z).unwrap();
    eprintln!(
        "warm J {:.4e} (max |κ| {worst:.1} 1/m), cold J {:.4e}",
        warm.terms.value, cold.terms.value
    );
    assert!(worst < 50.0, "coiled: max |κ| = {worst}");
    assert!(warm.terms.value < 1.5 * cold.terms.value);
}

/// Regression: in a PCA basis (unnormalised columns, coefficients of order 100), a warm
/// start from a distant frame (the end of one run to the start of the next) used to take
/// one undamped step into a coiled rod (`|c| ≈ 1200`, `J` 1700× the cold optimum's), and
/// the warm chain stayed there.
#[test]
fn basis_warm_start_from_a_distant_frame_does_not_coil() {
    use fastrod_core::MarkerNoise;
    use fastrod_learn::synthetic::br2_like;
    use fastrod_learn::{BasisOptions, StrainBasis};
    let arm = Arm::preset("br2").unwrap();
    let pca =
        StrainBasis::fit_dataset(&br2_like(&arm, 24, 46, 1), &BasisOptions::for_arm(&arm)).unwrap();
    let basis = Basis::new(&arm, pca.map()).unwrap();
    let rec = fastrod_io::MarkerRecording::from_dataset(
        &br2_like(&arm, 2, 30, 99),
        &MarkerNoise {
            position: 0.005,
            angle: 0.01,
        },
        7,
    );
    let mut lm = BasisLm::new(&basis, LmOptions::default()).unwrap();
    let mut warm = vec![0.0; basis.parameters()];
    lm.solve(&rec.frames[59], &mut warm).unwrap();
    let r = lm.solve(&rec.frames[0], &mut warm).unwrap();
    let mut cold = vec![0.0; basis.parameters()];
    let c = lm.solve(&rec.frames[0], &mut cold).unwrap();
    eprintln!(
        "warm J {:.4e} ({} iterations), cold J {:.4e}",
        r.terms.value, r.iterations, c.terms.value
    );
    assert!((r.terms.value / c.terms.value - 1.0).abs() < 1e-6);
}
