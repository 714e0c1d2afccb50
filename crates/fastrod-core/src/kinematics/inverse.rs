//! Posture → strains: the exact inverse of [`integrate_into`](super::integrate_into).

use crate::arm::Arm;
use crate::kinematics::Posture;
use crate::so3;
use crate::strain::Strain;

/// The strains of a posture (for frames that come from a simulator):
/// ```text
/// κ_i = Log(R_iᵀ R_{i+1}) / D0_i,     ν_k = R_kᵀ (x_{k+1} − x_k) / l0_k
/// ```
/// PyElastica's `κ_i = −log(Q_{i+1}Q_iᵀ)^∨/D0_i` and `σ_k + e3 = e_k Q_k t_k` in the column
/// convention, with a Log that is accurate near 0 and π. Integrating the result from the
/// posture's base reproduces the posture to round-off. Allocation-free.
///
/// # Panics
/// If the posture or strain does not have the arm's number of elements.
pub fn strain_of_posture_into(arm: &Arm, posture: &Posture, strain: &mut Strain) {
    let n = arm.elements();
    assert_eq!(
        posture.elements(),
        n,
        "posture has {} elements, arm {n}",
        posture.elements()
    );
    assert_eq!(
        strain.nu.len(),
        n,
        "strain has {} elements, arm {n}",
        strain.nu.len()
    );
    let l0 = arm.rest_lengths();
    let d0 = arm.rest_voronoi_lengths();
    let r = &posture.lab_from_material;
    let x = &posture.position;
    for k in 0..n {
        strain.nu[k] = r[k].transpose_mul_vec(x[k + 1] - x[k]) * (1.0 / l0[k]);
        if k + 1 < n {
            strain.kappa[k] = so3::log(&r[k].transpose_mul(&r[k + 1])) * (1.0 / d0[k]);
        }
    }
}

/// [`strain_of_posture_into`] with a new strain field.
#[must_use]
pub fn strain_of_posture(arm: &Arm, posture: &Posture) -> Strain {
    let mut s = Strain::zeros(arm.elements());
    strain_of_posture_into(arm, posture, &mut s);
    s
}
