//! The internal stress of actuators and its equivalent loads (docs/models.md §3.6).

use fastrod_core::Vec3;

use crate::forcing::ExternalLoads;
use crate::rod::Rod;

/// An actuator stress on the rod: a force per element and a couple per Voronoi point, in the
/// material frame, added to the elastic `n = S σ/e` and `m = B κ/e_v³`.
#[derive(Clone, Debug)]
pub struct InternalStress {
    /// Internal force `f_k` (n), material frame \[N\].
    pub force: Vec<Vec3>,
    /// Internal couple `C_i` (n − 1), material frame [N m].
    pub couple: Vec<Vec3>,
}

impl InternalStress {
    /// Zero stress for an `n`-element rod.
    #[must_use]
    pub fn zeros(elements: usize) -> InternalStress {
        InternalStress {
            force: vec![Vec3::ZERO; elements],
            couple: vec![Vec3::ZERO; elements - 1],
        }
    }

    /// Sets both fields to zero.
    pub fn clear(&mut self) {
        self.force.fill(Vec3::ZERO);
        self.couple.fill(Vec3::ZERO);
    }
}

/// The loads of an internal stress, through the operators of the elastic stresses
/// (COBRA/COOMM's "equivalent external load"; docs/models.md §3.6, fastrod's
/// `common.internal_load_to_external`):
/// ```text
/// F_ext += Δʰ(Q_kᵀ f_k)
/// τ_ext += Δʰ(C) + Aʰ((κ × C) D0) + (ν_k × f_k) l0_k,     ν = σ + e3
/// ```
/// No `1/e` or `1/e_v³` on `f` and `C`. Uses the mid-step `σ`, `κ` of `rod.fields`.
pub fn add_internal_stress_loads(rod: &Rod, stress: &InternalStress, loads: &mut ExternalLoads) {
    let n = rod.elements();
    let q = &rod.material_from_lab;
    let f = &stress.force;
    let c = &stress.couple;
    for k in 0..n {
        let fl = q[k].transpose_mul_vec(f[k]);
        loads.forces[k] += fl;
        loads.forces[k + 1] -= fl;
    }
    let kappa = &rod.fields.kappa;
    let d0 = rod.rest_voronoi_lengths();
    for i in 0..n - 1 {
        loads.torques[i] += c[i];
        loads.torques[i + 1] -= c[i];
        let h = kappa[i].cross(c[i]) * d0[i] * 0.5;
        loads.torques[i] += h;
        loads.torques[i + 1] += h;
    }
    let sigma = &rod.fields.sigma;
    let l0 = rod.rest_lengths();
    for k in 0..n {
        let nu = Vec3::new(sigma[k][0], sigma[k][1], sigma[k][2] + 1.0);
        loads.torques[k] += nu.cross(f[k]) * l0[k];
    }
}
