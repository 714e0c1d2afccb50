//! The per-marker complementary filter on SE(3) of the reference's live node: each
//! marker's estimate follows its measurements with a first-order lag, on the rotation
//! group for the orientation.

use fastrod_core::{Mat3, Pose, so3};

/// Gains of [`PoseFilter`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterGains {
    /// Rotation gain `k_R` in (0, 1]. (default: `0.1`)
    pub rotation: f64,
    /// Position gain `k_p` in (0, 1]. (default: `0.1`)
    pub position: f64,
}

impl Default for FilterGains {
    fn default() -> FilterGains {
        FilterGains {
            rotation: 0.1,
            position: 0.1,
        }
    }
}

impl FilterGains {
    /// Checks that both gains lie in (0, 1].
    ///
    /// # Errors
    /// A message naming the gain.
    pub fn validate(&self) -> Result<(), String> {
        for (name, g) in [("rotation", self.rotation), ("position", self.position)] {
            if !(g > 0.0 && g <= 1.0) {
                return Err(format!(
                    "the filter's {name} gain = {g} must lie in (0, 1] (0.1 is the reference's; turn the filter off instead of 0)"
                ));
            }
        }
        Ok(())
    }
}

/// One marker's filtered pose `(R̂, p̂)`:
/// ```text
/// R̂ ← R̂ · Exp(k_R · vee(P_a(R̂ᵀ R)))      P_a(M) = (M − Mᵀ)/2
/// p̂ ← p̂ + k_p · (p − p̂)
/// ```
/// initialised from the first measurement; an occluded marker holds its estimate.
/// (The passive complementary filter of Mahony, Hamel and Pflimlin, "Nonlinear
/// complementary filters on the special orthogonal group", IEEE TAC 53(5), 2008, in
/// discrete time, as the reference's ROS node applies it to each ring marker.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseFilter {
    gains: FilterGains,
    estimate: Option<Pose>,
    updates: u32,
}

impl PoseFilter {
    /// A filter that has seen nothing yet.
    #[must_use]
    pub fn new(gains: FilterGains) -> PoseFilter {
        PoseFilter {
            gains,
            estimate: None,
            updates: 0,
        }
    }

    /// Forgets the estimate (the next measurement initialises it).
    pub fn reset(&mut self) {
        self.estimate = None;
        self.updates = 0;
    }

    /// The estimate, once initialised.
    #[must_use]
    pub fn estimate(&self) -> Option<&Pose> {
        self.estimate.as_ref()
    }

    /// Takes a measurement and returns the new estimate.
    pub fn update(&mut self, measured: &Pose) -> Pose {
        let Some(e) = &mut self.estimate else {
            self.estimate = Some(*measured);
            return *measured;
        };
        let error = e
            .lab_from_material
            .transpose_mul(&measured.lab_from_material);
        // vee(P_a(M)) = vee(M − Mᵀ)/2
        let omega = so3::vee_antisymmetric(&error) * (0.5 * self.gains.rotation);
        let mut r: Mat3 = e.lab_from_material * so3::exp(omega);
        self.updates = self.updates.wrapping_add(1);
        if self.updates.is_multiple_of(1024) {
            // keep the product of many rotations on SO(3) against round-off drift
            r = so3::orthonormalize(&r);
        }
        e.lab_from_material = r;
        e.position = e.position + (measured.position - e.position) * self.gains.position;
        *e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::Vec3;

    #[test]
    fn starts_at_the_first_measurement_and_converges_geometrically() {
        let mut f = PoseFilter::new(FilterGains::default());
        let a = Pose {
            lab_from_material: so3::exp(Vec3::new(0.2, 0.1, -0.3)),
            position: Vec3::new(0.1, 0.2, 0.3),
        };
        assert_eq!(f.update(&a), a);
        // a step in position decays as (1 − k_p)^k
        let b = Pose {
            lab_from_material: a.lab_from_material * so3::exp(Vec3::new(0.0, 0.0, 0.05)),
            position: a.position + Vec3::new(0.01, 0.0, 0.0),
        };
        let mut last = f.update(&b);
        let lag = (last.position - b.position).norm();
        assert!((lag - 0.9 * 0.01).abs() < 1e-15, "{lag}");
        for _ in 0..200 {
            last = f.update(&b);
        }
        assert!((last.position - b.position).norm() < 1e-10);
        // and in rotation: for a small error the angle decays about as (1 − k_R)^k
        assert!(so3::distance(&last.lab_from_material, &b.lab_from_material) < 1e-9);
        assert!(last.lab_from_material.orthonormality_error() < 1e-14);
    }

    #[test]
    fn the_rotation_step_is_the_reference_formula() {
        // one step from R̂ = I toward R = Exp(φ): R̂ = Exp(k·sin|φ|·φ/|φ|)
        let mut f = PoseFilter::new(FilterGains {
            rotation: 0.3,
            position: 0.5,
        });
        f.update(&Pose::IDENTITY);
        let phi = Vec3::new(0.0, 0.4, 0.0);
        let got = f.update(&Pose {
            lab_from_material: so3::exp(phi),
            position: Vec3::ZERO,
        });
        let expected = so3::exp(Vec3::new(0.0, 0.3 * 0.4f64.sin(), 0.0));
        assert!((got.lab_from_material - expected).max_abs() < 1e-15);
        assert!(
            FilterGains {
                rotation: 0.0,
                position: 0.1
            }
            .validate()
            .is_err()
        );
        assert!(FilterGains::default().validate().is_ok());
    }
}
