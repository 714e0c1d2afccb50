//! The two marker Jacobians under one finite-difference test: the tangent sweep through a
//! basis ([`Objective::marker_jacobian`]) and the closed-form chain Jacobian on every free
//! strain ([`ChainJacobian`], `lm-full`'s) give each marker's `∂x(s_m)` and spatial
//! `∂φ(s_m)` along a direction of the strains; both are checked against central
//! differences of the marker poses along that direction, and against each other
//! (`J_basis = J_chain·A`), on both presets, with markers inside elements and every strain
//! free.

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::objective::{ChainJacobian, StrainVariables};
use fastrod_core::{
    Arm, LinearStrainMap, MarkerJacobian, Objective, Pose, Strain, Vec3, Workspace, integrate, so3,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

use common::{arms, random_strain};

/// The model marker poses of `strain`.
fn poses(arm: &Arm, strain: &Strain) -> Vec<Pose> {
    let posture = integrate(arm, strain);
    let mut out = vec![Pose::IDENTITY; arm.marker_count()];
    marker_poses_into(arm, strain, &posture, &mut out);
    out
}

/// Central differences of every marker's position and spatial rotation along the strain
/// direction `direction` (`δR = hat(δφ)·R`):
/// `δx ≈ (x(ε + hδ) − x(ε − hδ))/2h`, `δφ ≈ log(R(ε + hδ)·R(ε − hδ)ᵀ)/2h`.
fn fd_tangents(arm: &Arm, strain: &Strain, direction: &Strain, h: f64) -> Vec<(Vec3, Vec3)> {
    let along = |t: f64| {
        let mut s = strain.clone();
        for (v, d) in s.kappa.iter_mut().zip(&direction.kappa) {
            *v += *d * t;
        }
        for (v, d) in s.nu.iter_mut().zip(&direction.nu) {
            *v += *d * t;
        }
        poses(arm, &s)
    };
    let (plus, minus) = (along(h), along(-h));
    plus.iter()
        .zip(&minus)
        .map(|(p, m)| {
            let dx = (p.position - m.position) * (0.5 / h);
            let rel = p.lab_from_material * m.lab_from_material.transpose();
            (dx, so3::log(&rel) * (0.5 / h))
        })
        .collect()
}

/// `max |a − b|` over the tangents, relative to the largest of `b`.
fn worst(a: &[(Vec3, Vec3)], b: &[(Vec3, Vec3)]) -> f64 {
    let scale = b
        .iter()
        .map(|(x, r)| x.max_abs().max(r.max_abs()))
        .fold(1e-300, f64::max);
    a.iter()
        .zip(b)
        .map(|((x, r), (y, s))| (*x - *y).max_abs().max((*r - *s).max_abs()))
        .fold(0.0, f64::max)
        / scale
}

/// A random smooth basis with columns in every free component.
fn random_map(arm: &Arm, rng: &mut ChaCha8Rng) -> LinearStrainMap {
    let n = arm.elements();
    let mut cols = Vec::new();
    for c in arm.free_strains().components() {
        let len = c.grid_len(n);
        for j in 0..3 {
            let amp = if c.is_curvature() { 5.0 } else { 0.02 };
            let phase = rng.random_range(0.0..1.0);
            let profile: Vec<f64> = (0..len)
                .map(|i| amp * (phase + (j + 1) as f64 * i as f64 / len as f64).cos())
                .collect();
            cols.push((c, profile));
        }
    }
    LinearStrainMap::from_component_profiles(random_strain(arm, rng, 0.3), &cols).unwrap()
}

/// The chain Jacobian's columns (unscaled) per marker: `[marker][axis][variable]` for
/// position and rotation.
fn chain_columns(arm: &Arm, strain: &Strain) -> (StrainVariables, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let vars = StrainVariables::new(arm);
    let big_n = vars.len();
    let posture = integrate(arm, strain);
    let model = poses(arm, strain);
    let mut chain = ChainJacobian::new(arm);
    chain.prepare(arm, strain, &posture);
    let (mut pos, mut rot) = (Vec::new(), Vec::new());
    for (m, pose) in model.iter().enumerate() {
        let (mut p, mut r) = (vec![0.0; 3 * big_n], vec![0.0; 3 * big_n]);
        let extent = chain.marker_rows(
            arm,
            &vars,
            strain,
            &posture,
            pose,
            m,
            (1.0, 1.0),
            &mut p,
            &mut r,
            big_n,
        );
        assert!(extent <= big_n);
        pos.push(p);
        rot.push(r);
    }
    (vars, pos, rot)
}

#[test]
fn both_marker_jacobians_match_finite_differences_and_each_other() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for (name, arm) in arms() {
        let map = random_map(&arm, &mut rng);
        let p = map.parameters();
        let c: Vec<f64> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
        let strain = map.apply(&c);
        let m = arm.marker_count();

        // the tangent sweep, column j along the basis column A_j
        let obj = Objective::new(&arm);
        let mut ws = Workspace::new(&arm);
        let mut tangent = MarkerJacobian::new(m, p);
        obj.marker_jacobian(&arm, &map, &c, &mut ws, &mut tangent);
        let tangent_column = |j: usize| -> Vec<(Vec3, Vec3)> {
            (0..m)
                .map(|k| {
                    let v = |row: &dyn Fn(usize) -> f64| Vec3::new(row(0), row(1), row(2));
                    (
                        v(&|a| tangent.position_row(k, a)[j]),
                        v(&|a| tangent.rotation_row(k, a)[j]),
                    )
                })
                .collect()
        };
        let mut err_tangent = 0.0_f64;
        for j in 0..p {
            let fd = fd_tangents(&arm, &strain, &map.column(j), 1e-6);
            err_tangent = err_tangent.max(worst(&tangent_column(j), &fd));
        }

        // the chain Jacobian, column j along the unit direction of variable j (a sample of
        // the variables: every 7th, and the last)
        let (vars, pos, rot) = chain_columns(&arm, &strain);
        let big_n = vars.len();
        let chain_column = |j: usize| -> Vec<(Vec3, Vec3)> {
            (0..m)
                .map(|k| {
                    let v = |rows: &[f64]| Vec3::new(rows[j], rows[big_n + j], rows[2 * big_n + j]);
                    (v(&pos[k]), v(&rot[k]))
                })
                .collect()
        };
        let mut err_chain = 0.0_f64;
        for j in (0..big_n).step_by(7).chain([big_n - 1]) {
            let mut direction = Strain::zeros(arm.elements());
            *vars.as_slice()[j].get_mut(&mut direction) = 1.0;
            let h = 1e-6 * vars.as_slice()[j].get(&strain).abs().max(1.0);
            let fd = fd_tangents(&arm, &strain, &direction, h);
            err_chain = err_chain.max(worst(&chain_column(j), &fd));
        }

        // J_basis = J_chain·A
        let mut err_product = 0.0_f64;
        for j in 0..p {
            let column = map.column(j);
            let a: Vec<f64> = vars.as_slice().iter().map(|v| v.get(&column)).collect();
            let product: Vec<(Vec3, Vec3)> = (0..m)
                .map(|k| {
                    let row = |rows: &[f64], axis: usize| -> f64 {
                        (0..big_n).map(|i| rows[axis * big_n + i] * a[i]).sum()
                    };
                    (
                        Vec3::new(row(&pos[k], 0), row(&pos[k], 1), row(&pos[k], 2)),
                        Vec3::new(row(&rot[k], 0), row(&rot[k], 1), row(&rot[k], 2)),
                    )
                })
                .collect();
            err_product = err_product.max(worst(&product, &tangent_column(j)));
        }
        eprintln!(
            "{name}: tangent sweep vs differences {err_tangent:.1e}, chain {err_chain:.1e}, chain·A vs sweep {err_product:.1e}"
        );
        assert!(err_tangent < 1e-6, "{name}: tangent sweep {err_tangent:e}");
        assert!(err_chain < 1e-6, "{name}: chain Jacobian {err_chain:e}");
        assert!(
            err_product < 1e-10,
            "{name}: chain·A vs sweep {err_product:e}"
        );
    }
}

#[test]
fn variables_are_the_free_strains_grid_point_by_grid_point() {
    for (name, arm) in arms() {
        let vars = StrainVariables::new(&arm);
        let layout = StrainVariables::layout(&arm);
        assert_eq!(vars.len(), layout.len(), "{name}");
        let expected: usize = arm
            .free_strains()
            .components()
            .map(|c| c.grid_len(arm.elements()))
            .sum();
        assert_eq!(vars.len(), expected, "{name}");
        for (v, (c, g)) in vars.as_slice().iter().zip(&layout) {
            assert_eq!((v.component(), v.grid), (*c, *g), "{name}");
        }
        // the prefix up to grid point g holds exactly the variables at points ≤ g
        for g in [0, 1, arm.elements() / 2, arm.elements() - 1] {
            let count = layout.iter().filter(|(_, p)| *p <= g).count();
            assert_eq!(vars.prefix(g), count, "{name} g = {g}");
        }
    }
}
