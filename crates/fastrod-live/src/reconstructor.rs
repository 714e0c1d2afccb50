//! What the live loop needs of a one-frame reconstructor, and the adapter over
//! `fastrod-solve`'s network + refinement ([`Refiner`]).
//!
//! The trait is deliberately narrow — a frame in; posture, strains, coefficients, `J` and
//! latency out; `reset` between sequences — so that the library's warm-started one-frame
//! reconstructor can stand behind it as it is.

use std::time::Instant;

use fastrod_core::{Arm, MarkerFrame, Posture, Strain, integrate};
use fastrod_io::ReconstructedFrame;
use fastrod_solve::{Basis, InitialGuess, LmOptions, Refiner, SolveError, SolverKind};

/// A warm-started one-frame reconstructor, as the live loop uses it.
pub trait FrameReconstructor {
    /// The arm (grid, markers) it reconstructs.
    fn arm(&self) -> &Arm;
    /// The solver's name (`nn`, `nn+lm`, …), written into the log.
    fn solver(&self) -> &str;
    /// Coefficients per frame (0 for solvers without a basis).
    fn parameters(&self) -> usize;
    /// Reconstructs `frame` into `out` (buffers of the arm's sizes), timing it into
    /// `out.latency_s`. A frame that cannot be reconstructed as asked (no valid marker;
    /// an occluded marker for the network alone) is returned flagged, not as an error.
    ///
    /// # Errors
    /// [`SolveError`] for a frame the solver refuses (it names the marker and field).
    fn reconstruct(
        &mut self,
        frame: &MarkerFrame,
        out: &mut ReconstructedFrame,
    ) -> Result<(), SolveError>;
    /// Forgets the previous frame (warm start, occlusion fill): a new sequence begins.
    fn reset(&mut self);
}

/// A frame buffer for `arm` with `parameters` coefficients: the rest posture, NaN
/// objective, flagged.
#[must_use]
pub fn blank_frame(arm: &Arm, parameters: usize) -> ReconstructedFrame {
    ReconstructedFrame {
        posture: integrate(arm, arm.rest_strain()),
        strain: arm.rest_strain().clone(),
        coefficients: vec![f64::NAN; parameters],
        objective: f64::NAN,
        error: f64::NAN,
        normalized_loss: f64::NAN,
        latency_s: 0.0,
        iterations: 0,
        flagged: true,
    }
}

/// `nn` and `nn+lm` over [`Refiner`]: exactly what `fastrod reconstruct --solver nn+lm`
/// computes per frame, frame after frame.
pub struct RefinerReconstructor<'a> {
    refiner: Refiner<'a>,
    arm: &'a Arm,
    kind: SolverKind,
    parameters: usize,
    rest_posture: Posture,
}

impl<'a> RefinerReconstructor<'a> {
    /// The network `guess` (refined in `basis` with `refine` for `nn+lm`).
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] for a solver other than `nn`/`nn+lm`, and the
    /// errors of [`Refiner::new`].
    pub fn new(
        guess: &'a dyn InitialGuess,
        basis: &'a Basis,
        kind: SolverKind,
        refine: LmOptions,
    ) -> Result<RefinerReconstructor<'a>, SolveError> {
        let refine = match kind {
            SolverKind::Nn => None,
            SolverKind::NnLm => Some(refine),
            other => {
                return Err(SolveError::InvalidOption {
                    option: "solver",
                    value: other.name().to_string(),
                    expected: "nn or nn+lm for live reconstruction",
                });
            }
        };
        let arm = basis.arm();
        Ok(RefinerReconstructor {
            refiner: Refiner::new(guess, basis, refine)?,
            arm,
            kind,
            parameters: basis.parameters(),
            rest_posture: integrate(arm, arm.rest_strain()),
        })
    }
}

impl FrameReconstructor for RefinerReconstructor<'_> {
    fn arm(&self) -> &Arm {
        self.arm
    }

    fn solver(&self) -> &str {
        self.kind.name()
    }

    fn parameters(&self) -> usize {
        self.parameters
    }

    fn reconstruct(
        &mut self,
        frame: &MarkerFrame,
        out: &mut ReconstructedFrame,
    ) -> Result<(), SolveError> {
        let start = Instant::now();
        let valid = frame.valid_count();
        if valid == 0 || (self.kind == SolverKind::Nn && valid < frame.len()) {
            copy_posture(&mut out.posture, &self.rest_posture);
            copy_strain(&mut out.strain, self.arm.rest_strain());
            out.coefficients.fill(f64::NAN);
            out.objective = f64::NAN;
            out.error = f64::NAN;
            out.normalized_loss = f64::NAN;
            out.iterations = 0;
            out.flagged = true;
            out.latency_s = start.elapsed().as_secs_f64();
            return Ok(());
        }
        let report = self.refiner.reconstruct(frame, &mut out.coefficients)?;
        let ws = self.refiner.workspace();
        copy_strain(&mut out.strain, &ws.strain);
        copy_posture(&mut out.posture, &ws.posture);
        out.objective = report.terms.value;
        out.error = report.terms.error();
        out.normalized_loss = report.terms.normalized_loss();
        out.iterations = report.iterations();
        out.flagged = false;
        out.latency_s = start.elapsed().as_secs_f64();
        Ok(())
    }

    fn reset(&mut self) {
        self.refiner.forget();
    }
}

/// `dst = src` without allocating.
pub(crate) fn copy_strain(dst: &mut Strain, src: &Strain) {
    dst.kappa.copy_from_slice(&src.kappa);
    dst.nu.copy_from_slice(&src.nu);
}

/// `dst = src` without allocating.
pub(crate) fn copy_posture(dst: &mut Posture, src: &Posture) {
    dst.position.copy_from_slice(&src.position);
    dst.lab_from_material
        .copy_from_slice(&src.lab_from_material);
}
