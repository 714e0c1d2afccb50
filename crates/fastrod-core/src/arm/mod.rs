//! The arm description: grid, cross-section, material, base pose, markers.

mod error;
mod grid;
mod markers;
pub mod presets;
mod spec;

pub use error::ArmError;
pub use grid::Arm;
pub use markers::{MarkerLocation, OrientationSource};
pub use presets::PRESETS;
pub use spec::{
    ArmSpec, BaseSpec, CrossSectionSpec, MarkersSpec, MaterialSpec, ReconstructionSpec,
    RestStrainSpec, StiffnessSpec,
};
