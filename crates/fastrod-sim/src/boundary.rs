//! Boundary conditions (`elastica/boundary_conditions.py`; docs/models.md §3.9).

use fastrod_core::{Mat3, Vec3};

use crate::rod::Rod;

/// PyElastica's `OneEndFixedBC(constrained_position_idx=(0,), constrained_director_idx=(0,))`:
/// node 0 and the directors of element 0 are held at the values they had when the condition
/// was made (PyElastica stores them at `finalize()`).
/// ```text
/// constrain_values:  x_0 ← x_0*,  Q_0 ← Q_0*
/// constrain_rates:   v_0 ← 0,     ω_0 ← 0
/// ```
/// Forces still act on node 0 but have no effect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneEndFixed {
    /// The held position of node 0 \[m\].
    pub position: Vec3,
    /// The held directors of element 0 (row form `Q_0`).
    pub material_from_lab: Mat3,
}

impl OneEndFixed {
    /// Holds the rod's current node 0 and element 0.
    #[must_use]
    pub fn at_base_of(rod: &Rod) -> OneEndFixed {
        OneEndFixed {
            position: rod.position[0],
            material_from_lab: rod.material_from_lab[0],
        }
    }

    /// Resets node 0 and the directors of element 0.
    #[inline]
    pub fn constrain_values(&self, rod: &mut Rod) {
        rod.position[0] = self.position;
        rod.material_from_lab[0] = self.material_from_lab;
    }

    /// Zeroes `v_0` and `ω_0`.
    #[inline]
    pub fn constrain_rates(&self, rod: &mut Rod) {
        rod.velocity[0] = Vec3::ZERO;
        rod.omega[0] = Vec3::ZERO;
    }
}
