//! Why a reconstruction could not be made.

use fastrod_core::{FrameError, Strain};
use thiserror::Error;

/// Why a solver refused its input or could not finish.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SolveError {
    /// A solver setting is out of range.
    #[error("`{option}` = {value} is out of range: {expected}")]
    InvalidOption {
        /// The setting, in library terms (`ReconstructorOptions::lm.max_iterations`; a
        /// command line maps it to its flag).
        option: &'static str,
        /// The value given.
        value: String,
        /// The valid range and what to do.
        expected: &'static str,
    },
    /// A basis (or model) was made for another arm than the one it is used with.
    #[error(
        "the basis does not fit the arm `{arm}`: {difference}; use the basis (or model) made for this arm, or reduce one for it"
    )]
    BasisMismatch {
        /// The arm.
        arm: String,
        /// What differs.
        difference: String,
    },
    /// A recording's marker layout or ground truth does not fit the arm.
    #[error(
        "the recording does not fit the arm `{arm}`: {difference}; reconstruct it with the arm (or model) it was recorded for"
    )]
    RecordingMismatch {
        /// The arm.
        arm: String,
        /// What differs.
        difference: String,
    },
    /// A frame of marker measurements is unusable (NaN, not orthonormal, wrong size).
    #[error("frame {frame}: {source}")]
    Frame {
        /// Frame index in the recording (0 for a single frame).
        frame: usize,
        /// What is wrong with it.
        source: FrameError,
    },
    /// A frame has no valid marker: there is nothing to reconstruct from.
    #[error(
        "frame {frame} has no valid marker; such frames are flagged by the pipeline, not reconstructed"
    )]
    NoValidMarkers {
        /// Frame index.
        frame: usize,
    },
    /// A coefficient or strain buffer has another size than the problem.
    #[error("{what} has {got} entries but the problem has {expected}")]
    Size {
        /// Which buffer.
        what: &'static str,
        /// Entries the problem needs.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// The solver is not available with the inputs given (e.g. `nn` without a network).
    #[error("the solver `{solver}` needs {needs}")]
    MissingInput {
        /// The solver.
        solver: &'static str,
        /// What it needs, and where it goes (a field of [`Inputs`](crate::Inputs)).
        needs: &'static str,
    },
    /// The iteration cap stopped the solver before its convergence test passed (only
    /// returned when convergence is required); `best` is the last estimate.
    #[error(
        "{solver} did not converge in {iterations} iterations (J = {objective:.6e}); raise the iteration cap or loosen the tolerance"
    )]
    NotConverged {
        /// The solver.
        solver: &'static str,
        /// Iterations done.
        iterations: u32,
        /// `J` at the last estimate.
        objective: f64,
        /// The last estimate (strains).
        best: Box<Strain>,
        /// The last estimate's coefficients (empty for solvers without a basis).
        coefficients: Vec<f64>,
    },
    /// The objective grew without bound or became NaN: the step is too large.
    #[error(
        "{solver} diverged at iteration {iteration} (J = {objective:e} from {start:e}); {advice}"
    )]
    Diverged {
        /// The solver.
        solver: &'static str,
        /// Where it was noticed.
        iteration: u32,
        /// `J` then.
        objective: f64,
        /// `J` at the start.
        start: f64,
        /// What to change.
        advice: &'static str,
    },
    /// A coefficient prior or process noise is unusable.
    #[error("the coefficient prior is unusable: {problem}")]
    InvalidPrior {
        /// What is wrong, and what to do.
        problem: String,
    },
}

/// `Err(InvalidOption)` unless `ok`.
pub(crate) fn check_option(
    ok: bool,
    option: &'static str,
    value: impl std::fmt::Display,
    expected: &'static str,
) -> Result<(), SolveError> {
    if ok {
        Ok(())
    } else {
        Err(SolveError::InvalidOption {
            option,
            value: value.to_string(),
            expected,
        })
    }
}
