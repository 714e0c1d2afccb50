//! The internal loads of the discrete Cosserat rod: geometry, strains, stresses, and the
//! elastic and transport forces and torques, exactly as PyElastica 1.0 computes them
//! (`elastica/rod/cosserat_rod.py`, docs/models.md §3.2–3.4).

use std::f64::consts::PI;

use fastrod_core::Vec3;

use crate::rod::{Rod, RodConstants, RodFields};
use crate::rotations::{Fidelity, inv_rotate};

/// One force evaluation on the rod's current state, in PyElastica's order of operations
/// (`compute_internal_forces_and_torques`; docs/models.md §3.2–3.4):
///
/// ```text
/// l_k   = |x_{k+1} − x_k| + 1e-14,  t_k = (x_{k+1} − x_k)/l_k,  r_k = √(V_k/l_k/π)
/// e_k   = l_k/l0_k,                 e_v,i = ½(l_{i+1} + l_i)/D0_i
/// σ_k   = e_k Q_k t_k − e3,         n_L,k = S_k (σ_k − σ°_k)
/// F_int = Δʰ(Q_kᵀ n_L,k / e_k)
/// κ_i   = inv_rotate(Q_i, Q_{i+1}) / D0_i,   m_L,i = B_i (κ_i − κ°_i)
/// ė_k   = (x_k·v_k + x_{k+1}·v_{k+1} − x_k·v_{k+1} − x_{k+1}·v_k)/l_k/l0_k
/// τ_int = Δʰ(m_L/e_v³) + Aʰ((κ × m_L) D0/e_v³) + (Q_k t_k × n_L,k) l0_k
///         + (J ω/e)_k × ω_k + (J ω/e)_k ė_k/e_k
/// ```
/// with the difference `Δʰ` and the trapezoid `Aʰ` of [`operators`](crate::operators)
/// (m values → m + 1 points). Writes every field of [`RodFields`].
///
/// With [`Fidelity::Exact`] this is PyElastica's code operation for operation (the functions
/// below: libm `arccos` and `sin`, true divisions, PyElastica's order), bit for bit, and
/// allocation-free. With [`Fidelity::Fast`] the same equations are evaluated by the
/// vectorised kernels of the fast stepper (four or eight elements per instruction,
/// reciprocals for divisions, a series for `θ/sin θ`), which agree to round-off; that path
/// allocates its scratch (a [`Stepper`](crate::Stepper) keeps its own).
pub fn compute_internal_forces_and_torques(rod: &mut Rod, trig: Fidelity) {
    if trig == Fidelity::Fast {
        crate::fast::internal_forces(rod);
        return;
    }
    let Rod {
        constants: c,
        position: x,
        velocity: v,
        material_from_lab: q,
        omega: w,
        fields: f,
    } = rod;
    shear_stretch(c, x, q, f);
    bend_twist(c, q, f);
    torques(c, x, v, w, f);
}

/// Geometry, dilatations, `σ`, `n_L` and the internal forces `Δʰ(Qᵀ n_L / e)`
/// (`_compute_internal_forces`, `_compute_all_dilatations`, `_compute_shear_stretch_strains`).
#[inline]
fn shear_stretch(c: &RodConstants, x: &[Vec3], q: &[fastrod_core::Mat3], f: &mut RodFields) {
    let n = c.rest_lengths.len();
    for k in 0..n {
        let d = x[k + 1] - x[k];
        let [d0, d1, d2] = d.0;
        let l = (d0 * d0 + d1 * d1 + d2 * d2).sqrt() + 1e-14;
        let t = Vec3::new(d0 / l, d1 / l, d2 / l);
        f.lengths[k] = l;
        f.tangents[k] = t;
        f.radius[k] = (c.volume[k] / l / PI).sqrt();
        let e = l / c.rest_lengths[k];
        f.dilatation[k] = e;
        let qt = q[k] * t;
        f.q_tangent[k] = qt;
        let sigma = Vec3::new(e * qt[0], e * qt[1], e * qt[2] - 1.0);
        f.sigma[k] = sigma;
        let ds = sigma - c.rest_sigma[k];
        let s = c.shear_matrix[k];
        let nl = Vec3::new(s[0] * ds[0], s[1] * ds[1], s[2] * ds[2]);
        f.internal_stress[k] = nl;
        let lab = q[k].transpose_mul_vec(nl);
        f.lab_stress[k] = Vec3::new(lab[0] / e, lab[1] / e, lab[2] / e);
    }
    for i in 0..n - 1 {
        f.voronoi_dilatation[i] =
            0.5 * (f.lengths[i + 1] + f.lengths[i]) / c.rest_voronoi_lengths[i];
    }
    crate::operators::difference(&f.lab_stress, &mut f.internal_forces);
}

/// `κ`, `m_L` and the Voronoi terms of the torque (`_compute_bending_twist_strains`,
/// `_compute_internal_bending_twist_stresses_from_model`).
#[inline]
fn bend_twist(c: &RodConstants, q: &[fastrod_core::Mat3], f: &mut RodFields) {
    let nv = c.rest_voronoi_lengths.len();
    for i in 0..nv {
        let d0 = c.rest_voronoi_lengths[i];
        let r = inv_rotate(&q[i], &q[i + 1], Fidelity::Exact);
        let kappa = Vec3::new(r[0] / d0, r[1] / d0, r[2] / d0);
        f.kappa[i] = kappa;
        let dk = kappa - c.rest_kappa[i];
        let b = c.bend_matrix[i];
        let m = Vec3::new(b[0] * dk[0], b[1] * dk[1], b[2] * dk[2]);
        f.internal_couple[i] = m;
        let ev = f.voronoi_dilatation[i];
        let inv_cube = 1.0 / (ev * ev * ev);
        f.scaled_couple[i] = m * inv_cube;
        f.bend_twist_3d[i] = kappa.cross(m) * d0 * inv_cube;
    }
}

/// Dilatation rate and the element torques (`_compute_dilatation_rate`,
/// `_compute_internal_torques`).
#[inline]
fn torques(c: &RodConstants, x: &[Vec3], v: &[Vec3], w: &[Vec3], f: &mut RodFields) {
    let n = c.rest_lengths.len();
    let nv = n - 1;
    for k in 0..n {
        let r_dot_v = x[k].dot(v[k]);
        let r1_dot_v1 = x[k + 1].dot(v[k + 1]);
        let r_dot_v1 = x[k].dot(v[k + 1]);
        let r1_dot_v = x[k + 1].dot(v[k]);
        let l = f.lengths[k];
        let sum = r_dot_v + r1_dot_v1 - r_dot_v1 - r1_dot_v;
        let edot = sum / l / c.rest_lengths[k];
        f.dilatation_rate[k] = edot;

        // Δʰ(m_L/e_v³) and Aʰ((κ × m_L) D0/e_v³) at element k
        let (couple_2d, couple_3d) = if k == 0 {
            (f.scaled_couple[0], f.bend_twist_3d[0] * 0.5)
        } else if k == nv {
            (-f.scaled_couple[nv - 1], f.bend_twist_3d[nv - 1] * 0.5)
        } else {
            (
                f.scaled_couple[k] - f.scaled_couple[k - 1],
                (f.bend_twist_3d[k] + f.bend_twist_3d[k - 1]) * 0.5,
            )
        };
        let shear_couple = f.q_tangent[k].cross(f.internal_stress[k]) * c.rest_lengths[k];
        let e = f.dilatation[k];
        let j = c.mass_second_moment[k];
        let wk = w[k];
        let j_omega_upon_e = Vec3::new(j[0] * wk[0] / e, j[1] * wk[1] / e, j[2] * wk[2] / e);
        let lagrangian_transport = j_omega_upon_e.cross(wk);
        let unsteady_dilatation = Vec3::new(
            j_omega_upon_e[0] * edot / e,
            j_omega_upon_e[1] * edot / e,
            j_omega_upon_e[2] * edot / e,
        );
        f.internal_torques[k] =
            couple_2d + couple_3d + shear_couple + lagrangian_transport + unsteady_dilatation;
    }
}
