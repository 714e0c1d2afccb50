//! Actuators as internal stresses (docs/models.md §3.6): the [`Actuator`] trait, the
//! [`InternalStress`] it produces, and the map that turns it into loads.

mod actuator;
mod br2;
mod internal_couple;
mod stress;

pub use actuator::Actuator;
pub use br2::{BR2_MAX_PRESSURE_PSI, FreeChamber, br2_chambers};
pub use internal_couple::UniformInternalCouple;
pub use stress::{InternalStress, add_internal_stress_loads};
