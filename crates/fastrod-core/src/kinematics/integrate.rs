//! Strains → posture (docs/conventions.md §2).

use rayon::prelude::*;

use crate::arm::Arm;
use crate::linalg::{Mat3, Vec3, fused};
use crate::so3;
use crate::strain::Strain;

/// A posture of the rod: node positions and element frames, in the arm's reference frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Posture {
    /// Node positions `x_j` (n + 1) \[m\].
    pub position: Vec<Vec3>,
    /// Element frames `R_k = [d1 d2 d3]` (n), material → lab.
    pub lab_from_material: Vec<Mat3>,
}

impl Posture {
    /// A posture buffer for an `n`-element rod (all zeros / identities).
    #[must_use]
    pub fn new(elements: usize) -> Posture {
        Posture {
            position: vec![Vec3::ZERO; elements + 1],
            lab_from_material: vec![Mat3::IDENTITY; elements],
        }
    }

    /// Number of elements.
    #[must_use]
    pub fn elements(&self) -> usize {
        self.lab_from_material.len()
    }

    /// The tip node `x_n`.
    #[must_use]
    pub fn tip(&self) -> Vec3 {
        *self.position.last().expect("a posture has nodes")
    }

    /// Largest node distance to `other` \[m\].
    #[must_use]
    pub fn max_position_diff(&self, other: &Posture) -> f64 {
        self.position
            .iter()
            .zip(&other.position)
            .map(|(a, b)| (*a - *b).norm())
            .fold(0.0, f64::max)
    }

    /// Largest director entry difference to `other`.
    #[must_use]
    pub fn max_director_diff(&self, other: &Posture) -> f64 {
        self.lab_from_material
            .iter()
            .zip(&other.lab_from_material)
            .map(|(a, b)| (*a - *b).max_abs())
            .fold(0.0, f64::max)
    }
}

/// Integrates the strains from the base pose into `posture`:
/// ```text
/// R_0 = base,  R_{i+1} = R_i · Exp(D0_i · κ_i)       (i = 0..n−1)
/// x_0 = base,  x_{k+1} = x_k + l0_k · R_k · ν_k       (k = 0..n)
/// ```
/// (docs/conventions.md §2; the exact inverse of PyElastica's `κ_i = −log(Q_{i+1}Q_iᵀ)^∨/D0_i`,
/// `σ_k = e_k Q_k t_k − e3`). Allocation-free.
///
/// # Panics
/// If the strain or posture does not have the arm's number of elements.
pub fn integrate_into(arm: &Arm, strain: &Strain, posture: &mut Posture) {
    integrate_dispatch(arm, strain, posture);
}

crate::dispatch_fma!(integrate_dispatch, integrate_body, (arm: &Arm, strain: &Strain, posture: &mut Posture) -> ());

#[inline(always)]
fn integrate_body<const F: bool>(arm: &Arm, strain: &Strain, posture: &mut Posture) {
    let n = arm.elements();
    assert_eq!(
        strain.nu.len(),
        n,
        "strain has {} elements, arm {n}",
        strain.nu.len()
    );
    assert_eq!(
        posture.elements(),
        n,
        "posture has {} elements, arm {n}",
        posture.elements()
    );
    assert_eq!(
        strain.kappa.len() + 1,
        n,
        "strain kappa has {} points, arm {}",
        strain.kappa.len(),
        n - 1
    );
    let (l0, d0) = (arm.rest_lengths(), arm.rest_voronoi_lengths());
    let base = arm.base();
    let mut r = base.lab_from_material;
    let mut x = base.position;
    posture.position[0] = x;
    posture.lab_from_material[0] = r;
    // Slices of known length: the compiler proves every index in range (no bounds checks).
    let (nu, kappa) = (&strain.nu[..n], &strain.kappa[..n - 1]);
    let (l0, d0) = (&l0[..n], &d0[..n - 1]);
    let position = &mut posture.position[..n + 1];
    let frames = &mut posture.lab_from_material[..n];
    for k in 0..n - 1 {
        x += fused::mat_vec::<F>(&r, nu[k] * l0[k]);
        position[k + 1] = x;
        r = fused::mat_mul::<F>(&r, &so3::exp_fused::<F>(kappa[k] * d0[k]));
        frames[k + 1] = r;
    }
    x += fused::mat_vec::<F>(&r, nu[n - 1] * l0[n - 1]);
    posture.position[n] = x;
}

/// [`integrate_into`] with a new posture.
#[must_use]
pub fn integrate(arm: &Arm, strain: &Strain) -> Posture {
    let mut p = Posture::new(arm.elements());
    integrate_into(arm, strain, &mut p);
    p
}

/// Integrates many frames in parallel.
#[must_use]
pub fn integrate_batch(arm: &Arm, strains: &[Strain]) -> Vec<Posture> {
    strains.par_iter().map(|s| integrate(arm, s)).collect()
}
