//! The one place where a trained network meets the solvers: a
//! [`Reconstructor`] from a [`Model`] (or its file), and the recording loops over a model
//! or a basis file.
//!
//! `fastrod-learn` (the network) and `fastrod-solve` (the solvers) do not know each other;
//! the model enters the solvers as `fastrod-core`'s [`InitialGuess`](fastrod_core::InitialGuess),
//! which `Model` implements. This module composes them.

use std::path::Path;
use std::sync::Arc;

use fastrod_io::MarkerRecording;
use fastrod_learn::{Model, StrainBasis};
use fastrod_solve::{
    Basis, CoefficientPrior, Inputs, ProcessNoise, ReconstructOptions, ReconstructionOutput,
    Reconstructor, ReconstructorOptions, SolveError, reconstruct,
};

use crate::Error;

/// Constructors of a [`Reconstructor`] from `fastrod-learn`'s files (a trait, because the
/// reconstructor is `fastrod-solve`'s and the model `fastrod-learn`'s; bring it into scope
/// with `use fastrod::prelude::*`).
pub trait ReconstructorExt: Sized {
    /// A reconstructor on a trained model: its network, basis and arm (`nn+lm` unless
    /// `options.solver` says otherwise).
    ///
    /// # Errors
    /// As [`Reconstructor::new`].
    fn from_model(model: Model, options: ReconstructorOptions) -> Result<Self, SolveError>;

    /// A reconstructor on the model file `path` (from `fastrod train`).
    ///
    /// # Errors
    /// [`Error::Learn`] when the file cannot be read or is not a fastrod model, and as
    /// [`Reconstructor::new`].
    fn from_model_file(
        path: impl AsRef<Path>,
        options: ReconstructorOptions,
    ) -> Result<Self, Error>;

    /// A reconstructor in the basis of the basis file `path` (from `fastrod reduce`):
    /// `lm` unless `options.solver` says otherwise.
    ///
    /// # Errors
    /// [`Error::Learn`] when the file cannot be read, and as [`Reconstructor::new`].
    fn from_basis_file(
        path: impl AsRef<Path>,
        options: ReconstructorOptions,
    ) -> Result<Self, Error>;
}

impl ReconstructorExt for Reconstructor {
    fn from_model(model: Model, options: ReconstructorOptions) -> Result<Self, SolveError> {
        let options = with_model_statistics(&model, options)?;
        Reconstructor::with_guess(Arc::new(model), options)
    }

    fn from_model_file(
        path: impl AsRef<Path>,
        options: ReconstructorOptions,
    ) -> Result<Self, Error> {
        let model = Model::load(path.as_ref())?;
        Ok(Reconstructor::from_model(model, options)?)
    }

    fn from_basis_file(
        path: impl AsRef<Path>,
        options: ReconstructorOptions,
    ) -> Result<Self, Error> {
        let basis = StrainBasis::read_npz(path.as_ref())?;
        Ok(Reconstructor::with_basis(basis_of(&basis)?, options)?)
    }
}

/// `options` with what `model` stores filled in where they leave it open (`None`): the MAP
/// refinement's stated noise (the training set's) and coefficient prior (the Gaussian the
/// training set was drawn from), and the temporal filter's process noise (the dataset's
/// frame-to-frame statistics, from its basis). A model file written before fastrod stored
/// the prior or the process noise leaves them open; `nn+map` and the filter then say so.
///
/// # Errors
/// [`SolveError::InvalidPrior`] when a stored prior or process noise is unusable.
pub fn with_model_statistics(
    model: &Model,
    mut options: ReconstructorOptions,
) -> Result<ReconstructorOptions, SolveError> {
    // a solver that uses none of them (nn, nn+lm, lm, … without a temporal model) does not
    // depend on them: a model whose stored prior is degenerate still serves it
    let unused = options
        .solver
        .is_some_and(|s| s != fastrod_solve::SolverKind::NnMap)
        && options.temporal == fastrod_solve::Temporal::None;
    if unused {
        return Ok(options);
    }
    if options.map.noise.is_none() {
        options.map.noise = Some(model.noise());
    }
    if options.map.prior.is_none()
        && let Some(prior) = model.prior()
    {
        options.map.prior = Some(Arc::new(CoefficientPrior::new(
            prior.mean.clone(),
            prior.covariance.clone(),
        )?));
    }
    if options.filter.process.is_none()
        && let Some(t) = model.basis().temporal()
    {
        options.filter.process = Some(Arc::new(ProcessNoise::new(
            t.random_walk.clone(),
            t.acceleration.clone(),
            t.frame_interval,
        )?));
    }
    Ok(options)
}

/// Whether `nn+map` is the default solver for `model`: its arm's description sets
/// `reconstruction.map_refinement` and the model stores a usable coefficient prior.
/// `Err` with the reason when the arm asks for it but the stored prior cannot serve
/// (degenerate: a dataset of fewer frames than coefficients), so that the caller can say
/// why it refines with `nn+lm` instead.
///
/// # Errors
/// The prior's problem, as text.
pub fn map_by_default(model: &Model) -> Result<bool, String> {
    if !model.arm().spec().reconstruction.map_refinement {
        return Ok(false);
    }
    let Some(prior) = model.prior() else {
        return Ok(false);
    };
    CoefficientPrior::new(prior.mean.clone(), prior.covariance.clone())
        .map(|_| true)
        .map_err(|e| e.to_string())
}

/// `options` with what `model` stores for `nn+map` and `nn+map+filter` filled in where
/// they leave it open, as [`with_model_statistics`] fills a reconstructor's.
///
/// # Errors
/// [`SolveError::InvalidPrior`] when a stored prior or process noise is unusable.
pub fn bench_with_model_statistics(
    model: &Model,
    mut options: fastrod_solve::BenchOptions,
) -> Result<fastrod_solve::BenchOptions, SolveError> {
    let mut frame = ReconstructorOptions::new(fastrod_solve::SolverKind::NnMap)
        .with_temporal(fastrod_solve::Temporal::Filter)
        .with_filter(options.filter.clone());
    frame.map = options.map.clone();
    let frame = with_model_statistics(model, frame)?;
    options.map = frame.map;
    options.filter = frame.filter;
    Ok(options)
}

/// The solvers' inputs of a trained model: its arm and network (its basis serves `lm`).
#[must_use]
pub fn model_inputs(model: Model) -> Inputs {
    Inputs::with_guess(Arc::new(model))
}

/// A PCA basis checked against its arm, for the solvers.
///
/// # Errors
/// [`SolveError::BasisMismatch`] when the basis does not fit its arm.
pub fn basis_of(basis: &StrainBasis) -> Result<Basis, SolveError> {
    Basis::new(basis.arm(), basis.map())
}

/// Reconstructs `recording` with a trained model: `nn`, `nn+lm`, and `lm` in the model's
/// basis; `lm-full` and `fb` use only its arm. (The model is copied into the
/// reconstructor; hold it in [`model_inputs`] to share it instead.)
///
/// # Errors
/// As [`reconstruct`].
pub fn reconstruct_with_model(
    model: &Model,
    recording: &MarkerRecording,
    options: &ReconstructOptions,
) -> Result<ReconstructionOutput, SolveError> {
    let options = ReconstructOptions {
        frame: with_model_statistics(model, options.frame.clone())?,
        ..options.clone()
    };
    reconstruct(&model_inputs(model.clone()), recording, &options)
}

/// Reconstructs `recording` with `lm` in a PCA basis (or `lm-full`, `fb` on its arm).
///
/// # Errors
/// As [`reconstruct`]; [`SolveError::BasisMismatch`] when the basis does not fit its arm.
pub fn reconstruct_with_basis(
    basis: &StrainBasis,
    recording: &MarkerRecording,
    options: &ReconstructOptions,
) -> Result<ReconstructionOutput, SolveError> {
    reconstruct(&Inputs::with_basis(basis_of(basis)?), recording, options)
}
