//! fastrod as a library: the facade over the layer crates, the one place where a trained
//! network and the solvers are composed, the end-to-end pipeline and the figures of its
//! report. The `fastrod` binary is a thin command line over this crate.
//!
//! # Reconstructing frames
//! A [`Reconstructor`] turns marker frames into postures and strains, one call per frame
//! (allocation-free, warm-started, occluded markers served); build it from a model file
//! with [`ReconstructorExt::from_model_file`], from a basis, or from an arm alone:
//!
//! ```
//! use fastrod::prelude::*;
//!
//! let arm = Arm::preset("br2")?;
//! let mut bent = arm.rest_strain().clone();
//! for k in &mut bent.kappa {
//!     k.0[1] = -3.0; // a uniform bend
//! }
//! let frame = MarkerFrame::exact(&arm, &bent);
//! let mut reconstructor = Reconstructor::with_arm(arm, ReconstructorOptions::default())?;
//! assert_eq!(reconstructor.solver(), SolverKind::LmFull); // the best an arm alone allows
//! let result = reconstructor.reconstruct(&frame)?;
//! assert!(result.normalized_loss() < 1e-3);
//! # Ok::<(), fastrod::Error>(())
//! ```
//!
//! # Layers
//! Each crate depends only on the crates below it (the test `tests/layers.rs` checks it on
//! `cargo metadata`):
//!
//! ```text
//! layer  crate          depends on      holds
//!   3    fastrod        every crate     the facade, the CLI, Model + Reconstructor, figures, CSV
//!   2    fastrod-sim    core            the Cosserat rod simulator
//!   2    fastrod-learn  core, io        basis, training set, network, model file
//!   2    fastrod-solve  core, io        the Reconstructor, the solvers, the recording loop
//!   1    fastrod-io     core            the .npz schemas, plotting
//!   0    fastrod-core   –               kinematics, objective, gradients, InitialGuess
//! ```
//!
//! - `fastrod-core`: the mathematics, and the seam [`InitialGuess`] between a network and
//!   the solvers.
//! - `fastrod-io`: the files between stages, and the plotting the figures are drawn with.
//! - `fastrod-sim`: the Cosserat rod simulator (`core` only).
//! - `fastrod-learn`: basis, training set, network, model file; `Model` implements
//!   [`InitialGuess`].
//! - `fastrod-solve`: the [`Reconstructor`] and the solvers under it; it knows networks
//!   only as [`InitialGuess`].
//! - `fastrod` (this crate): [`ReconstructorExt`] and the recording loops over a model
//!   ([`reconstruct_with_model`]), the demo, the [`figures`] and [`tables`] (CSV) of the
//!   reports, the [`progress`] bars over the libraries' progress callbacks, and the CLI,
//!   which maps the settings the libraries' errors name to its flags.
#![deny(missing_docs)]

pub mod accuracy;
mod compose;
pub mod demo;
pub mod demo_octopus;
pub mod figures;
pub mod live_demo;
pub mod progress;
pub mod reach;
pub mod tables;

use fastrod_io::{StrainDataset, StrainFrame};
use thiserror::Error;

pub use compose::{
    ReconstructorExt, basis_of, bench_with_model_statistics, map_by_default, model_inputs,
    reconstruct_with_basis, reconstruct_with_model, with_model_statistics,
};
pub use fastrod_core::{Arm, InitialGuess, MarkerFrame, Posture, Strain};
pub use fastrod_io::{MarkerRecording, Reconstruction};
pub use fastrod_learn::{Model, StrainBasis};
pub use fastrod_solve::{
    FrameResult, FrameStatus, Inputs, MarkerStatus, Reconstructor, ReconstructorOptions,
    SolveError, SolverKind,
};

/// What a program that reconstructs frames needs in scope.
pub mod prelude {
    pub use crate::ReconstructorExt;
    pub use fastrod_core::{Arm, MarkerFrame};
    pub use fastrod_io::MarkerRecording;
    pub use fastrod_learn::Model;
    pub use fastrod_solve::{
        FrameResult, FrameStatus, MarkerStatus, Reconstructor, ReconstructorOptions, SolverKind,
    };
}

/// Why a facade call failed: a file of `fastrod-learn`, a file of `fastrod-io`, or the
/// solvers.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum Error {
    /// A model or basis file could not be read, or training-side input is wrong.
    #[error(transparent)]
    Learn(#[from] fastrod_learn::LearnError),
    /// A recording or another file of `fastrod-io` could not be read or written.
    #[error(transparent)]
    Io(#[from] fastrod_io::IoError),
    /// The solvers refused their input or could not finish.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// An arm description is invalid.
    #[error(transparent)]
    Arm(#[from] fastrod_core::ArmError),
}

/// The README's examples, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;

/// The strain dataset (docs/conventions.md §6) of a simulated protocol: the frames of every finished
/// run in protocol order, each tagged with its run's index, on the simulated `arm`.
#[must_use]
pub fn dataset_of_protocol(
    arm: &fastrod_core::Arm,
    outcome: &fastrod_sim::ProtocolOutcome,
) -> StrainDataset {
    let frames = outcome
        .runs
        .iter()
        .flat_map(|r| {
            r.frames.iter().map(move |f| StrainFrame {
                time: f.time,
                run: r.index as i64,
                strain: f.strain.clone(),
                posture: f.posture.clone(),
            })
        })
        .collect();
    StrainDataset {
        arm: arm.clone(),
        frames,
    }
}
