//! The exact gradient (reverse sweep), the tangent Jacobian and the Gauss–Newton system
//! against central finite differences, for both presets, markers inside elements and a
//! masked marker.

use fastrod_core::objective::{marker_residual_jacobian, residuals};
use fastrod_core::{
    Arm, LinearStrainMap, MarkerFrame, MarkerJacobian, NormalEquations, Objective, Strain,
    StrainComponent, Vec3, Workspace,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

use common::{arms, random_frame, random_strain};

fn flatten(s: &Strain) -> Vec<f64> {
    s.kappa.iter().chain(&s.nu).flat_map(|v| v.0).collect()
}

fn unflatten(z: &[f64], n: usize) -> Strain {
    let v: Vec<Vec3> = z
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    Strain {
        kappa: v[..n - 1].to_vec(),
        nu: v[n - 1..].to_vec(),
    }
}

fn rel_max_error(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// Central differences of `J` in every free strain entry (zero for fixed ones).
fn fd_gradient(obj: &Objective, arm: &Arm, strain: &Strain, frame: &MarkerFrame) -> Vec<f64> {
    let n = arm.elements();
    let z0 = flatten(strain);
    let mask = arm.free_strains();
    let mut ws = Workspace::new(arm);
    let mut g = vec![0.0; z0.len()];
    for (idx, gi) in g.iter_mut().enumerate() {
        let kappa_part = idx < 3 * (n - 1);
        let comp = StrainComponent::ALL[(idx % 3) + if kappa_part { 0 } else { 3 }];
        if !mask.contains(comp) {
            continue;
        }
        let h = 1e-6 * z0[idx].abs().max(1.0);
        let mut z = z0.clone();
        z[idx] = z0[idx] + h;
        let jp = obj.value(arm, &unflatten(&z, n), frame, &mut ws).value;
        z[idx] = z0[idx] - h;
        let jm = obj.value(arm, &unflatten(&z, n), frame, &mut ws).value;
        *gi = (jp - jm) / (2.0 * h);
    }
    g
}

#[test]
fn gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (name, arm) in arms() {
        let obj = Objective::new(&arm);
        let mut ws = Workspace::new(&arm);
        for masked in [None, Some(1)] {
            let strain = random_strain(&arm, &mut rng, 1.0);
            let mut frame = random_frame(&arm, &strain, &mut rng);
            if let Some(m) = masked {
                frame.valid[m] = false;
            }
            let mut grad = Strain::zeros(arm.elements());
            let terms = obj.value_and_gradient(&arm, &strain, &frame, &mut ws, &mut grad);
            assert!(
                terms.value > 1.0 && terms.mismatch > 1e-4,
                "{name}: a trivial problem (J = {})",
                terms.value
            );
            assert_eq!(terms.valid_markers, frame.valid_count());
            let fd = fd_gradient(&obj, &arm, &strain, &frame);
            let err = rel_max_error(&flatten(&grad), &fd);
            eprintln!(
                "{name}, masked {masked:?}: J = {:.4e}, gradient relative error {err:.2e}",
                terms.value
            );
            assert!(
                err < 1e-6,
                "{name}, masked {masked:?}: gradient relative error {err:e}"
            );
            // the value agrees with the plain value() path
            let again = obj.value(&arm, &strain, &frame, &mut ws);
            assert_eq!(again.value, terms.value);
        }
    }
}

#[test]
fn masked_marker_drops_out_entirely() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let arm = Arm::preset("octopus").unwrap();
    let obj = Objective::new(&arm);
    let mut ws = Workspace::new(&arm);
    let strain = random_strain(&arm, &mut rng, 1.0);
    let mut frame = random_frame(&arm, &strain, &mut rng);
    frame.valid[4] = false;
    let a = obj.value(&arm, &strain, &frame, &mut ws);
    // garbage in a masked marker changes nothing
    frame.position[4] = Vec3::new(f64::NAN, 1e9, 0.0);
    frame
        .check_for(&arm)
        .expect("a masked marker is not checked");
    let b = obj.value(&arm, &strain, &frame, &mut ws);
    assert_eq!(a.value, b.value);
    assert_eq!(b.valid_markers, 7);
}

/// A random smooth basis with columns in every free component (Legendre-like profiles).
fn random_map(arm: &Arm, per_component: usize, rng: &mut ChaCha8Rng) -> LinearStrainMap {
    let n = arm.elements();
    let mut cols = Vec::new();
    for c in arm.free_strains().components() {
        let len = c.grid_len(n);
        for j in 0..per_component {
            let amp = if c.is_curvature() { 5.0 } else { 0.02 };
            let profile: Vec<f64> = (0..len)
                .map(|i| {
                    let x = 2.0 * i as f64 / (len - 1) as f64 - 1.0;
                    amp * (x * (j as f64 + 1.0) * 1.3 + rng.random_range(0.0..0.1)).cos()
                })
                .collect();
            cols.push((c, profile));
        }
    }
    let offset = random_strain(arm, rng, 0.3);
    LinearStrainMap::from_component_profiles(offset, &cols).unwrap()
}

#[test]
fn coefficient_gradient_jacobian_and_normal_equations_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (name, arm) in arms() {
        let per = if arm.free_strains().count() == 3 {
            3
        } else {
            4
        };
        let map = random_map(&arm, per, &mut rng);
        let p = map.parameters();
        let obj = Objective::new(&arm);
        let mut ws = Workspace::new(&arm);
        let c: Vec<f64> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
        let strain = map.apply(&c);
        let mut frame = random_frame(&arm, &strain, &mut rng);
        frame.valid[2] = false;

        // dJ/dc
        let mut g = vec![0.0; p];
        let terms = obj.value_and_gradient_coefficients(&arm, &map, &c, &frame, &mut ws, &mut g);
        let fd: Vec<f64> = (0..p)
            .map(|j| {
                let h = 1e-6;
                let mut cp = c.clone();
                cp[j] += h;
                let jp = obj
                    .value_coefficients(&arm, &map, &cp, &frame, &mut ws)
                    .value;
                cp[j] -= 2.0 * h;
                let jm = obj
                    .value_coefficients(&arm, &map, &cp, &frame, &mut ws)
                    .value;
                (jp - jm) / (2.0 * h)
            })
            .collect();
        let err = rel_max_error(&g, &fd);
        eprintln!("{name}: dJ/dc relative error {err:.2e} (p = {p})");
        assert!(err < 1e-6, "{name}: dJ/dc relative error {err:e}");

        // residual form: ½|r|² = J
        let r = residuals(&obj, &arm, &strain, &frame);
        let half = 0.5 * r.iter().map(|v| v * v).sum::<f64>();
        assert!(
            (half - terms.value).abs() <= 1e-12 * terms.value,
            "{name}: ½|r|² = {half}, J = {}",
            terms.value
        );

        // tangent Jacobian of the marker rows vs central differences of the residuals
        let mut jac = MarkerJacobian::new(arm.marker_count(), p);
        obj.marker_jacobian(&arm, &map, &c, &mut ws, &mut jac);
        let rows = marker_residual_jacobian(&obj, &jac, &ws.marker_pose, &frame);
        let energy_rows = 3 * (arm.elements() - 1) + 3 * arm.elements();
        let m_rows = r.len() - energy_rows;
        assert_eq!(rows.len(), m_rows * p);
        let mut fd_rows = vec![0.0; m_rows * p];
        for j in 0..p {
            let h = 1e-6;
            let mut cp = c.clone();
            cp[j] += h;
            let rp = residuals(&obj, &arm, &map.apply(&cp), &frame);
            cp[j] -= 2.0 * h;
            let rm = residuals(&obj, &arm, &map.apply(&cp), &frame);
            for i in 0..m_rows {
                fd_rows[i * p + j] = (rp[energy_rows + i] - rm[energy_rows + i]) / (2.0 * h);
            }
        }
        let err = rel_max_error(&rows, &fd_rows);
        eprintln!("{name}: Jacobian relative error {err:.2e}");
        assert!(err < 1e-6, "{name}: Jacobian relative error {err:e}");

        // normal equations: exact gradient, and H = JᵀJ of the full residual
        let quad = map.energy_quadratic(&arm);
        assert!((quad.value(&c) - terms.energy).abs() <= 1e-10 * terms.energy.max(1e-300));
        let mut ne = NormalEquations::new(arm.marker_count(), p);
        let t2 = obj.normal_equations(&arm, &map, &quad, &c, &frame, &mut ws, &mut ne);
        assert_eq!(t2.value, terms.value);
        let err = rel_max_error(&ne.gradient, &g);
        assert!(
            err < 1e-12,
            "{name}: normal-equation gradient vs adjoint {err:e}"
        );
        // JᵀJ from the expanded rows plus the energy Hessian
        let mut h = quad.hessian.clone();
        for i in 0..m_rows {
            for a in 0..p {
                for b in 0..p {
                    h[a * p + b] += rows[i * p + a] * rows[i * p + b];
                }
            }
        }
        let err = rel_max_error(&ne.hessian, &h);
        assert!(err < 1e-12, "{name}: Gauss–Newton matrix vs JᵀJ {err:e}");
    }
}
