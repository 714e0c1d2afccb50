//! The reconstruction objective `J = U + η/2·Φ`, its exact gradient (reverse sweep) and the
//! forward-mode Jacobian of the marker residuals (docs/conventions.md §4).

mod adjoint;
pub mod batched;
mod energy;
mod frame;
mod jacobian;
mod mismatch;

pub use batched::{BatchedObjective, BatchedScratch, BatchedTerms, F32x8, F64x4, Lanes};
pub use energy::{energy, energy_weights};
pub use frame::{FrameError, MarkerFrame, ORTHONORMAL_TOLERANCE};
pub use jacobian::{
    ChainJacobian, MarkerJacobian, NormalEquations, StrainVariable, StrainVariables,
    apply_map_into, marker_residual_jacobian, residuals,
};
pub use mismatch::{Objective, ObjectiveTerms, Workspace};
