//! Network + refinement: a network's coefficients as the start of 1–3 Levenberg–Marquardt
//! steps in the network's basis, and frames with occluded markers.
//!
//! The network needs every marker. For a frame with occluded markers its input is filled
//! from the previous frame (the previous answer's model poses of those markers; the rest
//! posture's when there is no previous frame), and the refinement then fits only the
//! markers that are valid, so the answer rests on measurements alone. A frame without any
//! valid marker has nothing to fit: the pipeline flags it.

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::objective::apply_map_into;
use fastrod_core::{
    Arm, LinearStrainMap, MarkerFrame, ObjectiveTerms, Pose, Posture, Strain, Workspace,
};

use crate::error::SolveError;
use crate::input::{check_coefficients, check_fit_frame};
use crate::lm::{Basis, BasisLm, LmOptions, LmReport};

/// A source of starting coefficients in a basis: a trained network (`fastrod-learn`'s
/// model), or anything else that maps marker poses to coefficients.
pub trait InitialGuess: Sync {
    /// The arm it was made for (markers included).
    fn arm(&self) -> &Arm;
    /// Its basis `ε = ε̄ + A·c`.
    fn map(&self) -> &LinearStrainMap;
    /// Per-thread state (the network's scratch buffers), made once per thread.
    fn session(&self) -> Box<dyn GuessSession + '_>;
}

/// One thread's use of an [`InitialGuess`].
pub trait GuessSession {
    /// The coefficients for `frame`, whose markers are all valid, into `out`
    /// (`p` values). Allocation-free.
    fn coefficients_into(&mut self, frame: &MarkerFrame, out: &mut [f64]);

    /// The coefficients, their strains `ε̄ + A·c` and the posture for `frame` (all markers
    /// valid). Allocation-free. The default applies `map` and integrates; a network with a
    /// fused kernel overrides it.
    fn reconstruct_into(
        &mut self,
        frame: &MarkerFrame,
        arm: &Arm,
        map: &LinearStrainMap,
        coefficients: &mut [f64],
        strain: &mut Strain,
        posture: &mut Posture,
    ) {
        self.coefficients_into(frame, coefficients);
        apply_map_into(map, coefficients, strain);
        fastrod_core::integrate_into(arm, strain, posture);
    }
}

/// What one refined frame took.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineReport {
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
/// (allocation-free), in order when frames have occluded markers.
pub struct Refiner<'b> {
    session: Box<dyn GuessSession + 'b>,
    basis: &'b Basis,
    lm: Option<BasisLm<'b>>,
    ws: Workspace,
    filled: MarkerFrame,
    previous: Vec<Pose>,
    has_previous: bool,
    rest: Vec<Pose>,
}

impl<'b> Refiner<'b> {
    /// The network `guess` refined in `basis` (its own basis, checked against its arm)
    /// with `refine` (`None`: the network alone).
    ///
    /// # Errors
    /// [`SolveError::BasisMismatch`] when `basis` is not the guess's, and
    /// [`SolveError::InvalidOption`] for refinement settings out of range.
    pub fn new(
        guess: &'b dyn InitialGuess,
        basis: &'b Basis,
        refine: Option<LmOptions>,
    ) -> Result<Refiner<'b>, SolveError> {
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
            session: guess.session(),
            basis,
            lm,
            ws: Workspace::new(arm),
            filled: MarkerFrame::empty(arm.marker_count()),
            previous: rest.clone(),
            has_previous: false,
            rest,
        })
    }

    /// Forgets the previous frame (the next occluded marker is filled from the rest
    /// posture): call between independent sequences.
    pub fn forget(&mut self) {
        self.has_previous = false;
    }

    /// The evaluation at the last answer (posture, marker poses, strains).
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

    /// The network's coefficients for `frame` (occluded markers filled), refined over the
    /// valid markers; the answer goes to `coefficients`.
    ///
    /// # Errors
    /// [`SolveError::Frame`], [`SolveError::NoValidMarkers`], [`SolveError::Size`], and
    /// the refinement's errors.
    pub fn reconstruct(
        &mut self,
        frame: &MarkerFrame,
        coefficients: &mut [f64],
    ) -> Result<RefineReport, SolveError> {
        let arm = self.basis.arm();
        check_coefficients(coefficients, self.basis.parameters())?;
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
                (report.terms, report.start_objective, Some(report))
            }
            None => {
                // the network alone: its posture straight from the (fused) kernel, J read
                // off that posture without integrating again
                let mut strain = std::mem::take(&mut self.ws.strain);
                let mut posture = std::mem::take(&mut self.ws.posture);
                self.session.reconstruct_into(
                    input,
                    arm,
                    map,
                    coefficients,
                    &mut strain,
                    &mut posture,
                );
                let t = obj.value_at_posture(arm, &strain, &posture, frame, &mut self.ws);
                self.ws.strain = strain;
                self.ws.posture = posture;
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
