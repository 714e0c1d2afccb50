//! `fastrod-learn`'s trained model and PCA basis as inputs of the solvers.

use fastrod_core::{Arm, LinearStrainMap, MarkerFrame, Posture, Strain};
use fastrod_io::MarkerRecording;
use fastrod_learn::{Model, Scratch, StrainBasis};

use crate::error::SolveError;
use crate::lm::Basis;
use crate::pipeline::{Inputs, ReconstructOptions, ReconstructionOutput, reconstruct};
use crate::refine::{GuessSession, InitialGuess};

/// The network of a trained model: marker poses → coefficients of its basis.
impl InitialGuess for Model {
    fn arm(&self) -> &Arm {
        Model::arm(self)
    }

    fn map(&self) -> &LinearStrainMap {
        self.basis().map()
    }

    fn session(&self) -> Box<dyn GuessSession + '_> {
        Box::new(ModelSession {
            model: self,
            scratch: self.scratch(),
        })
    }
}

struct ModelSession<'m> {
    model: &'m Model,
    scratch: Scratch,
}

impl GuessSession for ModelSession<'_> {
    fn coefficients_into(&mut self, frame: &MarkerFrame, out: &mut [f64]) {
        self.model.coefficients_into(frame, &mut self.scratch, out);
    }

    fn reconstruct_into(
        &mut self,
        frame: &MarkerFrame,
        _arm: &Arm,
        _map: &LinearStrainMap,
        coefficients: &mut [f64],
        strain: &mut Strain,
        posture: &mut Posture,
    ) {
        self.model
            .reconstruct_parts_into(frame, &mut self.scratch, coefficients, strain, posture);
    }
}

impl<'a> Inputs<'a> {
    /// A trained model's arm and network (its basis is taken from the network):
    /// `bench_reconstruct(&Inputs::with_model(&model), &recording, &BenchOptions::default())`.
    #[must_use]
    pub fn with_model(model: &'a Model) -> Inputs<'a> {
        Inputs {
            arm: model.arm(),
            basis: None,
            guess: Some(model),
        }
    }
}

/// Reconstructs `recording` with a trained model: `nn`, `nn+lm`, and `lm` in the model's
/// basis; `lm-full` and `fb` use only its arm.
///
/// # Errors
/// As [`reconstruct`].
pub fn reconstruct_with_model(
    model: &Model,
    recording: &MarkerRecording,
    options: &ReconstructOptions,
) -> Result<ReconstructionOutput, SolveError> {
    reconstruct(&Inputs::with_model(model), recording, options)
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
    let checked = Basis::new(basis.arm(), basis.map())?;
    let inputs = Inputs {
        arm: basis.arm(),
        basis: Some(&checked),
        guess: None,
    };
    reconstruct(&inputs, recording, options)
}
