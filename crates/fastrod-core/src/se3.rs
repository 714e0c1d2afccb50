//! Rigid poses SE(3): composition, inverse, Exp and Log.
//!
//! A pose `q = (R, x)` maps material to lab coordinates, `p_lab = R·p + x`; the rod's posture
//! obeys `dq/ds = q·ε̂(s)` with the twist `ε = (κ, ν)` (docs/conventions.md §2). References: Solà et
//! al. (2018), "A micro Lie theory", eqs. (172)–(174); Barfoot (2017), §7.1.9.

use serde::{Deserialize, Serialize};

use crate::linalg::{Mat3, Vec3};
use crate::so3;

/// A rigid pose: rotation `R` (material → lab) and position `x` (lab).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// `R = [d1 d2 d3]`, columns are the directors in lab coordinates.
    pub lab_from_material: Mat3,
    /// Origin of the material frame in lab coordinates.
    pub position: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        lab_from_material: Mat3::IDENTITY,
        position: Vec3::ZERO,
    };

    /// `q₁·q₂ = (R₁R₂, R₁x₂ + x₁)`.
    #[must_use]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            lab_from_material: self.lab_from_material * other.lab_from_material,
            position: self.lab_from_material * other.position + self.position,
        }
    }

    /// `q⁻¹ = (Rᵀ, −Rᵀx)`.
    #[must_use]
    pub fn inverse(&self) -> Pose {
        Pose {
            lab_from_material: self.lab_from_material.transpose(),
            position: -self.lab_from_material.transpose_mul_vec(self.position),
        }
    }

    /// `q·p = R·p + x`.
    #[must_use]
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.lab_from_material * p + self.position
    }
}

/// `V(φ) = I + b·hat(φ) + c·hat(φ)²` (the left Jacobian of SO(3)), with
/// `b = (1 − cos θ)/θ²`, `c = (θ − sin θ)/θ³`.
#[must_use]
pub fn left_jacobian(phi: Vec3) -> Mat3 {
    // Jl(φ) = Jr(−φ)
    so3::right_jacobian(-phi)
}

/// `Exp(ω, v) = (Exp(ω), V(ω)·v)`: the pose reached by following the constant twist
/// `(ω, v)` (angular, linear; body frame) for unit arc length.
#[must_use]
pub fn exp(omega: Vec3, v: Vec3) -> Pose {
    Pose {
        lab_from_material: so3::exp(omega),
        position: left_jacobian(omega) * v,
    }
}

/// `Log(q) = (ω, v)` with `ω = Log(R)`, `v = V(ω)⁻¹ x`; the inverse of [`exp`] for `|ω| < π`.
#[must_use]
pub fn log(q: &Pose) -> (Vec3, Vec3) {
    let omega = so3::log(&q.lab_from_material);
    // V⁻¹ = Jl⁻¹(ω) = Jr⁻¹(−ω)
    let v = so3::right_jacobian_inv(-omega) * q.position;
    (omega, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_log_round_trip() {
        for omega in so3::examples() {
            if omega.norm() > 3.0 {
                continue;
            }
            let v = Vec3::new(0.3, -0.1, 1.0);
            let (w, u) = log(&exp(omega, v));
            assert!((w - omega).max_abs() < 1e-13);
            assert!((u - v).max_abs() < 1e-12);
        }
    }

    #[test]
    fn exp_follows_a_constant_twist() {
        // Integrate dq/ds = q·(ω, v)^ with many tiny steps and compare.
        let omega = Vec3::new(2.0, -1.0, 0.5);
        let v = Vec3::new(0.1, 0.0, 1.0);
        let n = 20000;
        let h = 1.0 / n as f64;
        let mut q = Pose::IDENTITY;
        let step = exp(omega * h, v * h);
        for _ in 0..n {
            q = q.compose(&step);
        }
        let direct = exp(omega, v);
        assert!((q.position - direct.position).max_abs() < 1e-11);
        assert!((q.lab_from_material - direct.lab_from_material).max_abs() < 1e-11);
    }

    #[test]
    fn inverse_composes_to_identity() {
        let q = exp(Vec3::new(0.3, 0.2, -1.0), Vec3::new(1.0, 2.0, 3.0));
        let e = q.compose(&q.inverse());
        assert!((e.lab_from_material - Mat3::IDENTITY).max_abs() < 1e-15);
        assert!(e.position.max_abs() < 1e-15);
        let p = Vec3::new(0.5, -0.5, 2.0);
        assert!((q.inverse().transform_point(q.transform_point(p)) - p).max_abs() < 1e-14);
    }
}
