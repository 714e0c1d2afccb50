//! The mathematics of a soft arm as a discrete Cosserat rod: strains → posture → the
//! reconstruction objective and its exact gradient.
//!
//! # Brief overview
//!
//! An [`Arm`] (a preset or a TOML/JSON description) fixes the grid, stiffness, base pose and
//! marker arc lengths. A [`Strain`] field (curvature `κ` on the Voronoi points, shear/stretch
//! `ν` on the elements) is integrated by [`integrate`] into a [`Posture`] (node positions,
//! element frames). An [`Objective`] compares the posture's marker poses with a measured
//! [`MarkerFrame`]: `J = U + η/2·Φ`, with [`Objective::value_and_gradient`] (one reverse
//! sweep) and, through a [`LinearStrainMap`] `ε = ε̄ + A·c`, the gradient `∂J/∂c` and the
//! Gauss–Newton [`NormalEquations`] (one forward tangent sweep).
//!
//! Frames, grid, kinematics and files follow docs/conventions.md exactly.
//!
//! # Layer
//! The bottom layer: it depends on no other fastrod crate, and every other one builds on
//! it. It also holds the seam between the learned reconstruction and the solvers, the
//! [`InitialGuess`] trait, so that `fastrod-learn` (which implements it) and
//! `fastrod-solve` (which consumes it) need not know each other. The numerics the layers
//! above share live here once: the 3-vectors and 3×3 matrices of [`linalg`], the small
//! dense linear algebra of [`dense`] (dot, axpy, Cholesky), the CPU-feature dispatch of
//! [`cpu`], and both marker Jacobians side by side in [`objective`] (the tangent sweep
//! through a basis and the closed-form [`ChainJacobian`](objective::ChainJacobian) on
//! every free strain, under one finite-difference test).
//!
//! ```
//! use fastrod_core::{Arm, Strain, integrate};
//!
//! let arm = Arm::preset("br2").unwrap();
//! let posture = integrate(&arm, arm.rest_strain());
//! let tip = posture.tip();
//! assert!((tip[2] + arm.length()).abs() < 1e-12); // hangs L along −z
//! assert!(tip[0].abs() < 1e-15 && tip[1].abs() < 1e-15);
//! ```
#![deny(missing_docs)]

pub mod arm;
pub mod cpu;
pub mod dense;
pub mod guess;
pub mod kinematics;
pub mod linalg;
mod linear_map;
mod noise;
pub mod objective;
pub mod se3;
pub mod so3;
mod strain;

pub use arm::{Arm, ArmError, ArmSpec, MarkerLocation, OrientationSource};
pub use guess::{GuessSession, InitialGuess};
pub use kinematics::{Posture, integrate, integrate_batch, integrate_into, strain_of_posture};
pub use linalg::{Mat3, Vec3};
pub use linear_map::{EnergyQuadratic, LinearMapError, LinearStrainMap};
pub use noise::MarkerNoise;
pub use objective::{
    BatchedObjective, BatchedScratch, BatchedTerms, FrameError, MarkerFrame, MarkerJacobian,
    NormalEquations, Objective, ObjectiveTerms, Workspace,
};
pub use se3::Pose;
pub use strain::{Strain, StrainComponent, StrainMask};
