//! The actuator trait: internal stresses from the rod's state and a scalar input.

use super::{FreeChamber, InternalStress, MuscleGroup};
use crate::rod::Rod;

/// An actuator that acts through internal stresses: from the rod's mid-step state and its
/// scalar input (a pressure, an activation…), it adds a material-frame internal force `f_k`
/// (per element) and couple `C_i` (per Voronoi point) to the rod's stresses. The stepper
/// sums the stresses of all actuators and maps them to loads once
/// ([`add_internal_stress_loads`](super::add_internal_stress_loads)).
pub trait Actuator: Send + Sync + std::fmt::Debug {
    /// The actuator's name: the schedule column that drives it (e.g. `bend`).
    fn name(&self) -> &str;

    /// The valid input range `[low, high]` in the input's unit; inputs outside are clamped.
    fn input_range(&self) -> (f64, f64) {
        (f64::NEG_INFINITY, f64::INFINITY)
    }

    /// The input's unit, for messages (e.g. `psi`).
    fn input_unit(&self) -> &str {
        ""
    }

    /// Adds this actuator's internal stress at input `input` (already clamped to
    /// [`input_range`](Actuator::input_range)) to `stress`; `rod.fields` holds the
    /// mid-step strains.
    fn add_internal_stress(&self, rod: &Rod, input: f64, stress: &mut InternalStress);

    /// This actuator as a [`FreeChamber`], if it is one: the [`Fidelity::Fast`](crate::Fidelity)
    /// stepper then evaluates all chambers together in one pass instead of calling
    /// [`add_internal_stress`](Actuator::add_internal_stress). (default: `None`)
    fn as_free_chamber(&self) -> Option<&FreeChamber> {
        None
    }

    /// This actuator as a [`MuscleGroup`], if it is one (the fast stepper evaluates muscle
    /// groups with its own kernels). (default: `None`)
    fn as_muscle_group(&self) -> Option<&MuscleGroup> {
        None
    }

    /// [`as_muscle_group`](Actuator::as_muscle_group), mutable (to set its activation
    /// profile). (default: `None`)
    fn as_muscle_group_mut(&mut self) -> Option<&mut MuscleGroup> {
        None
    }
}
