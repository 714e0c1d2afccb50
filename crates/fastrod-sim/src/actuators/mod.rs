//! Actuators as internal stresses (docs/models.md §3.6): the [`Actuator`] trait, the
//! [`InternalStress`] it produces, and the map that turns it into loads.

mod actuator;
mod br2;
mod internal_couple;
mod muscles;
mod stress;

pub use actuator::Actuator;
pub use br2::{BR2_MAX_PRESSURE_PSI, FreeChamber, br2_chambers};
pub use internal_couple::UniformInternalCouple;
pub use muscles::{
    FORCE_LENGTH_COEFFICIENTS, Muscle, MuscleGeometry, MuscleGroup, MuscleKind, OBLIQUE_TURNS,
    OCTOPUS_MUSCLE_GROUPS, force_length_weight, octopus_muscle_groups,
};
pub use stress::{InternalStress, add_internal_stress_loads};
