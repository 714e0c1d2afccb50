//! The checks every solver makes on its input before it starts, with the errors they
//! return, and the normalisation of a starting strain field.

use fastrod_core::{Arm, MarkerFrame, Strain, StrainComponent};

use crate::error::SolveError;

/// `Err(Size)` unless the coefficient buffer has the basis's `p` entries.
pub(crate) fn check_coefficients(coefficients: &[f64], p: usize) -> Result<(), SolveError> {
    if coefficients.len() != p {
        return Err(SolveError::Size {
            what: "the coefficient buffer",
            expected: p,
            got: coefficients.len(),
        });
    }
    Ok(())
}

/// `Err(Size)` unless `strain` lives on the grid of an arm of `n` elements (`n` points of
/// `ν`, `n − 1` of `κ`).
pub(crate) fn check_strain(strain: &Strain, n: usize) -> Result<(), SolveError> {
    if strain.elements() != n || strain.kappa.len() + 1 != n {
        return Err(SolveError::Size {
            what: "the strain field",
            expected: n,
            got: strain.elements(),
        });
    }
    Ok(())
}

/// `Err(Frame)` unless `frame` is a usable frame of `arm`'s markers.
pub(crate) fn check_frame(frame: &MarkerFrame, arm: &Arm) -> Result<(), SolveError> {
    frame
        .check_for(arm)
        .map_err(|source| SolveError::Frame { frame: 0, source })
}

/// [`check_frame`], and `Err(NoValidMarkers)` when no marker of `frame` is valid (there is
/// nothing to fit).
pub(crate) fn check_fit_frame(frame: &MarkerFrame, arm: &Arm) -> Result<(), SolveError> {
    check_frame(frame, arm)?;
    if frame.valid_count() == 0 {
        return Err(SolveError::NoValidMarkers { frame: 0 });
    }
    Ok(())
}

/// `Err(Diverged)` at iteration 0: the start itself (`J = value` there, NaN when the
/// start holds NaN) cannot be iterated from.
pub(crate) fn diverged_at_start(
    solver: &'static str,
    value: f64,
    advice: &'static str,
) -> SolveError {
    SolveError::Diverged {
        solver,
        iteration: 0,
        objective: value,
        start: value,
        advice,
    }
}

/// Sets the components of `strain` that `arm` holds fixed to its rest values (the solvers
/// on the full strain field vary only the free ones).
pub(crate) fn hold_fixed_at_rest(arm: &Arm, strain: &mut Strain) {
    let n = arm.elements();
    let free = arm.free_strains();
    for c in StrainComponent::ALL {
        if !free.contains(c) {
            for i in 0..c.grid_len(n) {
                *strain.get_mut(c, i) = arm.rest_strain().get(c, i);
            }
        }
    }
}
