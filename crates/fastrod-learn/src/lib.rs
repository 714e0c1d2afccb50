//! The learned reconstruction: from a strain dataset to a network that turns marker poses
//! into basis coefficients of the strains, trained on the physics itself (no labels).
//!
//! # Brief overview
//!
//! [`StrainBasis::fit`] reduces a dataset's strains to a PCA basis per free strain
//! component (`ε = ε̄ + A·α`, [`StrainBasis::map`]). A [`TrainingSet`] ([`sample()`]) draws
//! coefficients from the Gaussian of the dataset's own coefficients, integrates them and
//! reads noisy marker poses. [`train()`] fits an [`Mlp`] from the `9·N_m` marker features to
//! the coefficients by minimising the reconstruction objective `J = U + η/2·Φ` itself,
//! back-propagating its exact gradient `∂J/∂α` (one reverse sweep of `fastrod-core`, eight
//! samples at a time in SIMD lanes) through the network; Adam, batches, a validation split,
//! several seeds. The result
//! is a [`Model`]: the network, its input and output scaling, the basis and the arm in one
//! safetensors file ([`Model::save`], [`Model::load`]); [`Model::coefficients_into`] runs it
//! allocation-free.
//!
//! # Layer
//! Above `fastrod-core` and `fastrod-io` only, beside `fastrod-sim` and `fastrod-solve`. It
//! knows no solver: a [`Model`] implements `fastrod-core`'s
//! [`InitialGuess`](fastrod_core::InitialGuess), through which `fastrod-solve` refines its
//! answers, and the `fastrod` crate composes the two. Long stages report progress as
//! [`ProgressEvent`]s to a callback ([`train_with_progress`], [`sample_with_progress`]);
//! figures of a training run are drawn by the `fastrod` crate.
//!
//! ```
//! use fastrod_core::{Arm, MarkerFrame, Vec3};
//! use fastrod_learn::{BasisOptions, Model, StrainBasis};
//!
//! let arm = Arm::preset("br2")?;
//! // a few bent and twisted frames
//! let strains: Vec<_> = (0..20)
//!     .map(|t| {
//!         let mut s = arm.rest_strain().clone();
//!         for (i, k) in s.kappa.iter_mut().enumerate() {
//!             let x = i as f64 / 98.0;
//!             *k = Vec3::new(0.1 * t as f64 * x, t as f64 * (1.0 - x), -0.5 * t as f64 * x * x);
//!         }
//!         s
//!     })
//!     .collect();
//! let basis = StrainBasis::fit(&arm, &strains, &BasisOptions::for_arm(&arm))?;
//! assert_eq!(basis.parameters(), 9);
//! let model = Model::new(basis, None, 0)?; // untrained; see `train`
//! let frame = MarkerFrame::exact(&arm, &strains[5]);
//! let mut scratch = model.scratch();
//! let mut alpha = vec![0.0; model.parameters()];
//! model.coefficients_into(&frame, &mut scratch, &mut alpha);
//! assert!(alpha.iter().all(|a| a.is_finite()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod basis;
mod error;
pub mod features;
mod lockstep;
pub mod model;
pub mod network;
pub mod progress;
pub mod sample;
pub mod synthetic;
pub mod train;

pub use basis::{
    BasisOptions, ComponentBasis, ComponentCount, CountSelection, MAX_SELECTED_FUNCTIONS,
    StrainBasis, TemporalStatistics, select_counts,
};
pub use error::LearnError;
pub use model::{Model, ModelPrior, Scratch, TrainingSummary};
pub use network::{Adam, Mlp};
pub use progress::{Progress, ProgressEvent, Stage};
pub use sample::{Covariance, SampleOptions, TrainingSet, sample, sample_with_progress};
pub use train::{
    LrSchedule, Setup, TrainHistory, TrainOptions, TrainOutcome, Trainer, train,
    train_with_progress,
};
