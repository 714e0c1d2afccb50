//! What acts on the rod besides its own elasticity: boundary condition, external forcings,
//! dampers and actuators.

use crate::actuators::{Actuator, MuscleGroup};
use crate::boundary::OneEndFixed;
use crate::damping::Damping;
use crate::forcing::Forcing;

/// Everything that acts on a rod during a step (PyElastica's simulator with its constraints,
/// forcings and dampers), in the order PyElastica applies them: the boundary condition,
/// then the forcings in the order given, then the rod-internal dampers, then the actuators'
/// stresses; after the kick the analytical dampers.
#[derive(Debug, Default)]
pub struct Model {
    /// The clamp of node 0 and element 0. (default: none, a free rod)
    pub boundary: Option<OneEndFixed>,
    /// External loads, applied in this order.
    pub forcings: Vec<Box<dyn Forcing>>,
    /// Dampers, applied in this order.
    pub dampers: Vec<Damping>,
    /// Internal-stress actuators; input `i` of a step drives actuator `i`.
    pub actuators: Vec<Box<dyn Actuator>>,
}

impl Model {
    /// The actuators' names, in input order.
    #[must_use]
    pub fn actuator_names(&self) -> Vec<String> {
        self.actuators
            .iter()
            .map(|a| a.name().to_string())
            .collect()
    }

    /// The muscle group named `name`, if the model has one.
    #[must_use]
    pub fn muscle_group_mut(&mut self, name: &str) -> Option<&mut MuscleGroup> {
        self.actuators
            .iter_mut()
            .filter_map(|a| a.as_muscle_group_mut())
            .find(|g| g.name == name)
    }

    /// The model's muscle groups, in input order.
    #[must_use]
    pub fn muscle_groups(&self) -> Vec<&MuscleGroup> {
        self.actuators
            .iter()
            .filter_map(|a| a.as_muscle_group())
            .collect()
    }
}
