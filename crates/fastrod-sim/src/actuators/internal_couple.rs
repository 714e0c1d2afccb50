//! A uniform internal couple (cases b1, b2 of the reference; `common.UniformInternalCouple`).

use fastrod_core::Vec3;

use super::{Actuator, InternalStress};
use crate::rod::Rod;

/// A couple `C_i = u·c` at every Voronoi point (material frame), scaled by the input `u`
/// (e.g. a ramp `min(1, t/t_ramp)`). With `e_v = 1` it acts as a rest curvature
/// `κ° = −B⁻¹ c` (docs/models.md §3.6).
#[derive(Clone, Debug, PartialEq)]
pub struct UniformInternalCouple {
    /// Name of the input that scales the couple.
    pub name: String,
    /// The couple at input 1, material frame [N m].
    pub couple: Vec3,
}

impl Actuator for UniformInternalCouple {
    fn name(&self) -> &str {
        &self.name
    }

    fn add_internal_stress(&self, _rod: &Rod, input: f64, stress: &mut InternalStress) {
        let c = self.couple * input;
        for s in &mut stress.couple {
            *s += c;
        }
    }
}
