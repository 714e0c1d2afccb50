//! The elastic energy `U` and its gradient.

use crate::arm::Arm;
use crate::linalg::Vec3;
use crate::strain::{Strain, StrainMask};

/// The elastic energy of the free components (docs/conventions.md §4):
/// ```text
/// U = ½ Σ_i D0_i (κ_i − κ°_i)ᵀ B_i (κ_i − κ°_i) + ½ Σ_k l0_k (ν_k − ν°_k)ᵀ S_k (ν_k − ν°_k)
/// ```
/// Components the arm holds fixed carry no energy (an inextensible, unshearable arm has no
/// `S` term).
#[must_use]
pub fn energy(arm: &Arm, strain: &Strain) -> f64 {
    energy_masked(arm, arm.free_strains(), strain)
}

pub(crate) fn energy_masked(arm: &Arm, mask: StrainMask, strain: &Strain) -> f64 {
    let rest = arm.rest_strain();
    let mut u = 0.0;
    if mask.any_kappa() {
        let f = mask.factors(false);
        for i in 0..strain.kappa.len() {
            let d = strain.kappa[i] - rest.kappa[i];
            let b = arm.bend_stiffness()[i];
            let w = arm.rest_voronoi_lengths()[i];
            u += w
                * (f[0] * b[0] * d[0] * d[0]
                    + f[1] * b[1] * d[1] * d[1]
                    + f[2] * b[2] * d[2] * d[2]);
        }
    }
    if mask.any_nu() {
        let f = mask.factors(true);
        for k in 0..strain.nu.len() {
            let d = strain.nu[k] - rest.nu[k];
            let s = arm.shear_stiffness()[k];
            let w = arm.rest_lengths()[k];
            u += w
                * (f[0] * s[0] * d[0] * d[0]
                    + f[1] * s[1] * d[1] * d[1]
                    + f[2] * s[2] * d[2] * d[2]);
        }
    }
    0.5 * u
}

/// Per grid point, the diagonal weights `D0_i·B_i` (κ) and `l0_k·S_k` (ν) of the energy,
/// zero for fixed components: `U = ½ Σ w (ε − ε°)²`.
#[must_use]
pub fn energy_weights(arm: &Arm) -> Strain {
    let mask = arm.free_strains();
    let fk = mask.factors(false);
    let fn_ = mask.factors(true);
    let scale = |v: Vec3, w: f64, f: Vec3| Vec3(core::array::from_fn(|a| v[a] * w * f[a]));
    Strain {
        kappa: arm
            .bend_stiffness()
            .iter()
            .zip(arm.rest_voronoi_lengths())
            .map(|(b, w)| scale(*b, *w, fk))
            .collect(),
        nu: arm
            .shear_stiffness()
            .iter()
            .zip(arm.rest_lengths())
            .map(|(s, w)| scale(*s, *w, fn_))
            .collect(),
    }
}
