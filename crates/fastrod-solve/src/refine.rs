//! Network + refinement: a network's coefficients as the start of 1–3 Levenberg–Marquardt
//! steps in the network's basis, and frames with occluded markers.
//!
//! The network needs every marker. For a frame with occluded markers its input is filled
//! from the previous frame (the previous answer's model poses of those markers; the rest
//! posture's when there is no previous frame), and the refinement then fits only the
//! markers that are valid, so the answer rests on measurements alone. A frame without any
//! valid marker has nothing to fit: the pipeline flags it.

use std::sync::Arc;

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::{
    GuessSession, InitialGuess, MarkerFrame, ObjectiveTerms, Pose, Posture, Strain, Workspace,
};

use crate::error::SolveError;
use crate::input::{check_coefficients, check_fit_frame, check_strain};
use crate::lm::{Basis, BasisLm, LmOptions, LmReport, copy_posture, copy_strain};

/// What one refined frame took.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RefineReport {
    /// `J` at the answer (over the valid markers).
    pub terms: ObjectiveTerms,
    /// `J` at the network's answer, before refinement.
    pub network_objective: f64,
    /// Markers filled from the previous frame for the network's input.
    pub filled: usize,
    /// The refinement's report (`None` for the network alone).
    pub lm: Option<LmReport>,
}

impl RefineReport {
    /// Levenberg–Marquardt steps taken (0 for the network alone).
    #[must_use]
    pub fn iterations(&self) -> u32 {
        self.lm.map_or(0, |r| r.iterations)
    }
}

/// Network + refinement for one thread: [`reconstruct`](Self::reconstruct) per frame
/// (allocation-free), in order when frames have occluded markers. The engine of the
/// [`Reconstructor`](crate::Reconstructor)'s `nn` and `nn+lm`.
pub(crate) struct Refiner {
    session: Box<dyn GuessSession>,
    basis: Basis,
    lm: Option<BasisLm>,
    ws: Workspace,
    filled: MarkerFrame,
    previous: Vec<Pose>,
    has_previous: bool,
    /// The memory saved by [`save_memory`](Self::save_memory).
    saved: Vec<Pose>,
    saved_has_previous: bool,
    rest: Vec<Pose>,
}

impl Refiner {
    /// The network `guess` refined in `basis` (its own basis, checked against its arm)
    /// with `refine` (`None`: the network alone).
    ///
    /// # Errors
    /// [`SolveError::BasisMismatch`] when `basis` is not the guess's, and
    /// [`SolveError::InvalidOption`] for refinement settings out of range.
    pub fn new(
        guess: &Arc<dyn InitialGuess>,
        basis: &Basis,
        refine: Option<LmOptions>,
    ) -> Result<Refiner, SolveError> {
        if guess.map().parameters() != basis.parameters()
            || guess.map().elements() != basis.map().elements()
        {
            return Err(SolveError::BasisMismatch {
                arm: basis.arm().name().to_string(),
                difference: format!(
                    "the network gives {} coefficients on {} elements, the basis has {} on {}",
                    guess.map().parameters(),
                    guess.map().elements(),
                    basis.parameters(),
                    basis.map().elements()
                ),
            });
        }
        let arm = basis.arm();
        let lm = refine.map(|o| BasisLm::new(basis, o)).transpose()?;
        let rest_strain = arm.rest_strain();
        let rest_posture = fastrod_core::integrate(arm, rest_strain);
        let mut rest = vec![Pose::IDENTITY; arm.marker_count()];
        marker_poses_into(arm, rest_strain, &rest_posture, &mut rest);
        Ok(Refiner {
            session: Arc::clone(guess).session(),
            basis: basis.clone(),
            lm,
            ws: Workspace::new(arm),
            filled: MarkerFrame::empty(arm.marker_count()),
            previous: rest.clone(),
            has_previous: false,
            saved: rest.clone(),
            saved_has_previous: false,
            rest,
        })
    }

    /// Forgets the previous frame (the next occluded marker is filled from the rest
    /// posture): call between independent sequences.
    pub fn forget(&mut self) {
        self.has_previous = false;
    }

    /// Saves the previous frame's memory (allocation-free), so that a frame solved twice
    /// (the outlier test's second solve) fills its markers from the frame before it.
    pub fn save_memory(&mut self) {
        self.saved.copy_from_slice(&self.previous);
        self.saved_has_previous = self.has_previous;
    }

    /// Restores the memory of [`save_memory`](Self::save_memory).
    pub fn restore_memory(&mut self) {
        self.previous.copy_from_slice(&self.saved);
        self.has_previous = self.saved_has_previous;
    }

    /// The evaluation at the last answer: its marker poses (`marker_pose`); with the
    /// refinement also its posture and strains (the network alone writes those to the
    /// caller's buffers only).
    #[must_use]
    pub fn workspace(&self) -> &Workspace {
        self.lm.as_ref().map_or(&self.ws, BasisLm::workspace)
    }

    /// The refinement's posterior covariance at the last answer (see
    /// [`BasisLm::covariance`]).
    #[must_use]
    pub fn covariance(&self) -> Option<&[f64]> {
        self.lm.as_ref().and_then(BasisLm::covariance)
    }

    /// The refinement's Gauss–Newton information matrix at the last answer (see
    /// [`BasisLm::information`]).
    #[must_use]
    pub fn information(&self) -> Option<&[f64]> {
        self.lm.as_ref().and_then(BasisLm::information)
    }

    /// The network's coefficients for `frame` (occluded markers filled), refined over the
    /// valid markers; the answer goes to `coefficients`, `strain` and `posture`.
    ///
    /// # Errors
    /// [`SolveError::Frame`], [`SolveError::NoValidMarkers`], [`SolveError::Size`], and
    /// the refinement's errors.
    pub fn reconstruct(
        &mut self,
        frame: &MarkerFrame,
        coefficients: &mut [f64],
        strain: &mut Strain,
        posture: &mut Posture,
    ) -> Result<RefineReport, SolveError> {
        let arm = self.basis.arm();
        check_coefficients(coefficients, self.basis.parameters())?;
        check_strain(strain, arm.elements())?;
        check_fit_frame(frame, arm)?;
        let mut filled = 0;
        let input = if frame.valid_count() == frame.len() {
            frame
        } else {
            let source = if self.has_previous {
                &self.previous
            } else {
                &self.rest
            };
            for (m, fill) in source.iter().enumerate() {
                if frame.valid[m] {
                    self.filled.position[m] = frame.position[m];
                    self.filled.lab_from_material[m] = frame.lab_from_material[m];
                } else {
                    self.filled.position[m] = fill.position;
                    self.filled.lab_from_material[m] = fill.lab_from_material;
                    filled += 1;
                }
                self.filled.valid[m] = true;
            }
            &self.filled
        };
        let (map, obj) = (self.basis.map(), self.basis.objective());
        let (terms, network, lm) = match &mut self.lm {
            Some(lm) => {
                self.session.coefficients_into(input, coefficients);
                let report = lm.solve(frame, coefficients)?;
                let ws = lm.workspace();
                copy_strain(strain, &ws.strain);
                copy_posture(posture, &ws.posture);
                (report.terms, report.start_objective, Some(report))
            }
            None => {
                // the network alone: its posture straight from the (fused) kernel into the
                // caller's buffers, J read off that posture without integrating again
                self.session
                    .reconstruct_into(input, arm, map, coefficients, strain, posture);
                let t = obj.value_at_posture(arm, strain, posture, frame, &mut self.ws);
                (t, t.value, None)
            }
        };
        let poses = &self
            .lm
            .as_ref()
            .map_or(&self.ws, BasisLm::workspace)
            .marker_pose;
        self.previous.copy_from_slice(poses);
        self.has_previous = true;
        Ok(RefineReport {
            terms,
            network_objective: network,
            filled,
            lm,
        })
    }
}
