//! The one-frame reconstructor (documented at [`Reconstructor`]).

mod options;
mod result;

use std::sync::Arc;
use std::time::Instant;

use fastrod_core::{Arm, InitialGuess, MarkerFrame, ObjectiveTerms, Posture, Strain, Workspace};

use crate::error::SolveError;
use crate::estimation::Temporal;
use crate::fb::ForwardBackward;
use crate::lm::{Basis, BasisLm, FullLm, copy_posture, copy_strain};
use crate::map::MapEngine;
use crate::refine::Refiner;
use crate::temporal::FrameFilter;

pub use options::{Inputs, OutlierTest, ReconstructorOptions, SolverKind};
pub use result::{FrameResult, FrameStatus, MarkerStatus};

/// Everything a reconstructor is built from, resolved and checked once, shared by its
/// forks (and, unlike a reconstructor, between threads).
pub(crate) struct Setup {
    /// The arm (with the `η` of the options).
    arm: Arm,
    /// The basis of `nn`, `nn+lm` and `lm` (the network's when none was given).
    basis: Option<Basis>,
    guess: Option<Arc<dyn InitialGuess>>,
    solver: SolverKind,
    options: ReconstructorOptions,
    /// The answer of a flagged frame.
    rest_posture: Posture,
}

impl Setup {
    /// The inputs again (the arm with the options' `η`, the basis, the network).
    pub(crate) fn inputs(&self) -> Inputs {
        Inputs {
            arm: self.arm.clone(),
            basis: self.basis.clone(),
            guess: self.guess.clone(),
        }
    }

    fn resolve(
        inputs: Inputs,
        solver: SolverKind,
        options: ReconstructorOptions,
    ) -> Result<Setup, SolveError> {
        let Inputs {
            mut arm,
            mut basis,
            guess,
        } = inputs;
        if let Some(eta) = options.eta {
            arm = arm.with_eta(eta).map_err(|_| SolveError::InvalidOption {
                option: "ReconstructorOptions::eta",
                value: eta.to_string(),
                expected: "a positive weight of the marker mismatch, e.g. 1e4",
            })?;
            basis = basis
                .map(|b| Basis::new(&b.arm().with_eta(eta).expect("η checked"), b.map()))
                .transpose()?;
        }
        check_estimation(solver, &options)?;
        if solver.needs_model() && guess.is_none() {
            return Err(SolveError::MissingInput {
                solver: solver.name(),
                needs: "a trained network (`Inputs::guess`)",
            });
        }
        if let Some(g) = &guess
            && let Some(d) = arm.difference(g.arm())
        {
            return Err(SolveError::BasisMismatch {
                arm: arm.name().to_string(),
                difference: format!("the model was trained for `{}`: {d}", g.arm().name()),
            });
        }
        let basis = if !solver.needs_basis() {
            None
        } else if solver.needs_model() {
            // the network's own basis (a given basis must be the same size)
            match basis {
                Some(b) => Some(b),
                None => Some(Basis::new(&arm, guess.as_ref().expect("checked").map())?),
            }
        } else if let Some(b) = basis {
            if let Some(d) = arm.difference(b.arm()) {
                return Err(SolveError::BasisMismatch {
                    arm: arm.name().to_string(),
                    difference: d,
                });
            }
            Some(b)
        } else if let Some(g) = &guess {
            Some(Basis::new(&arm, g.map())?)
        } else {
            return Err(SolveError::MissingInput {
                solver: solver.name(),
                needs: "a basis (`Inputs::basis`, or a network's through `Inputs::guess`)",
            });
        };
        let rest_posture = fastrod_core::integrate(&arm, arm.rest_strain());
        Ok(Setup {
            arm,
            basis,
            guess,
            solver,
            options,
            rest_posture,
        })
    }

    /// Coefficients per frame (0 for solvers without a basis).
    fn parameters(&self) -> usize {
        self.basis.as_ref().map_or(0, Basis::parameters)
    }

    /// Whether the solver reports an uncertainty: a covariance (`lm`, `nn+lm`) or
    /// variances (`lm-full`).
    fn wants_uncertainty(&self) -> bool {
        match self.solver {
            SolverKind::NnLm | SolverKind::NnMap => self.options.refine.covariance,
            SolverKind::Lm | SolverKind::LmFull => self.options.lm.covariance,
            SolverKind::Nn | SolverKind::Fb => false,
        }
    }

    /// The number of strain variances per frame (`lm-full` with covariance; else 0).
    fn variances(&self) -> usize {
        if self.solver == SolverKind::LmFull && self.options.lm.covariance {
            FullLm::variable_layout(&self.arm).len()
        } else {
            0
        }
    }

    fn engine(&self) -> Result<Engine, SolveError> {
        let o = &self.options;
        let arm = &self.arm;
        Ok(match self.solver {
            SolverKind::Nn | SolverKind::NnLm => {
                let guess = self.guess.as_ref().expect("resolved");
                let basis = self.basis.as_ref().expect("resolved");
                let refine = (self.solver == SolverKind::NnLm).then_some(o.refine);
                Engine::Network(Box::new(Refiner::new(guess, basis, refine)?))
            }
            SolverKind::NnMap => {
                let guess = self.guess.as_ref().expect("resolved");
                let basis = self.basis.as_ref().expect("resolved");
                let prior = o.map.prior.as_ref().expect("checked");
                let noise = o.map.noise.expect("checked");
                let filter = match o.temporal {
                    Temporal::None => None,
                    Temporal::Filter | Temporal::Smoother => Some(FrameFilter::new(
                        &o.filter,
                        o.filter.motion_for(o.temporal),
                        prior,
                    )?),
                };
                Engine::Map(Box::new(MapEngine::new(
                    guess,
                    basis,
                    noise,
                    prior,
                    o.refine,
                    filter,
                    o.map.trust_prior,
                )?))
            }
            SolverKind::Lm => {
                let basis = self.basis.as_ref().expect("resolved");
                Engine::Basis {
                    lm: Box::new(BasisLm::new(basis, o.lm)?),
                    previous: vec![0.0; basis.parameters()],
                }
            }
            SolverKind::LmFull => Engine::Full {
                lm: Box::new(FullLm::new(arm, o.lm)?),
                previous: arm.rest_strain().clone(),
            },
            SolverKind::Fb => Engine::Fb {
                fb: Box::new(ForwardBackward::new(arm, o.fb)?),
                previous: arm.rest_strain().clone(),
            },
        })
    }
}

/// A solver with its warm state.
enum Engine {
    Network(Box<Refiner>),
    Map(Box<MapEngine>),
    Basis {
        lm: Box<BasisLm>,
        previous: Vec<f64>,
    },
    Full {
        lm: Box<FullLm>,
        previous: Strain,
    },
    Fb {
        fb: Box<ForwardBackward>,
        previous: Strain,
    },
}

/// The warm state of an engine, saved before a frame that the outlier test may solve
/// twice (buffers allocated once).
struct WarmState {
    coefficients: Vec<f64>,
    strain: Strain,
    has_previous: bool,
}

impl Engine {
    /// Saves the warm state into `into` (allocation-free).
    fn save(&mut self, into: &mut WarmState) {
        match self {
            Engine::Network(r) => r.save_memory(),
            Engine::Map(m) => m.save_memory(),
            Engine::Basis { previous, .. } => into.coefficients.copy_from_slice(previous),
            Engine::Full { previous, .. } | Engine::Fb { previous, .. } => {
                copy_strain(&mut into.strain, previous);
            }
        }
    }

    /// Restores the warm state of [`save`](Self::save).
    fn restore(&mut self, from: &WarmState) {
        match self {
            Engine::Network(r) => r.restore_memory(),
            Engine::Map(m) => m.restore_memory(),
            Engine::Basis { previous, .. } => previous.copy_from_slice(&from.coefficients),
            Engine::Full { previous, .. } | Engine::Fb { previous, .. } => {
                copy_strain(previous, &from.strain);
            }
        }
    }

    /// The evaluation at the last answer.
    fn workspace(&self) -> &Workspace {
        match self {
            Engine::Network(r) => r.workspace(),
            Engine::Map(m) => m.workspace(),
            Engine::Basis { lm, .. } => lm.workspace(),
            Engine::Full { lm, .. } => lm.workspace(),
            Engine::Fb { fb, .. } => fb.workspace(),
        }
    }
}

/// The one-frame reconstructor: marker poses in, posture and strains out, frame after
/// frame, warm-started, allocation-free.
///
/// A [`Reconstructor`] is built once from its [`Inputs`] (a network, a basis, or an arm
/// alone) and [`ReconstructorOptions`], and then called per frame:
/// [`reconstruct`](Reconstructor::reconstruct) takes a [`MarkerFrame`] (positions,
/// directors, valid flags) and returns a [`FrameResult`] that it keeps and overwrites
/// with the next frame. One reconstructor serves one stream on one thread; it is `Send`
/// (move it to the thread that serves the stream), and [`fork`](Reconstructor::fork)
/// makes another with the same setup for another stream.
///
/// | solver | needs | per frame |
/// |---|---|---|
/// | `nn` | a network | network → coefficients → strains → posture; a frame with an occluded marker is flagged |
/// | `nn+lm` | a network | the network's coefficients (occluded markers filled from the previous answer), then 1–3 Levenberg–Marquardt steps over the valid markers |
/// | `lm` | a basis or a network | Levenberg–Marquardt in the basis from the previous answer (or `c = 0`, whichever fits better) |
/// | `lm-full` | an arm | Levenberg–Marquardt on every free strain from the previous answer (or the rest strain) |
/// | `fb` | an arm | the forward–backward baseline from the previous answer (cold: the rest strain) |
///
/// A frame without any valid marker is flagged ([`FrameStatus::NoValidMarkers`]), not an
/// error, and leaves the warm state as it was.
///
/// # Where it lives
/// The reconstructor and its result are `fastrod-solve`'s, which depends only on
/// `fastrod-core` (and `fastrod-io` for recordings): a live loop needs no training code. The
/// network enters through `fastrod-core`'s [`InitialGuess`](fastrod_core::InitialGuess),
/// which `fastrod-learn`'s `Model` implements; the `fastrod` facade composes the two (a
/// reconstructor from a model file).
///
///
/// ```
/// use fastrod_core::{Arm, MarkerFrame};
/// use fastrod_solve::{Reconstructor, ReconstructorOptions, SolverKind};
///
/// let arm = Arm::preset("br2")?;
/// // the exact markers of a bent arm
/// let mut bent = arm.rest_strain().clone();
/// for k in &mut bent.kappa {
///     k.0[0] = 4.0;
/// }
/// let frame = MarkerFrame::exact(&arm, &bent);
/// let mut reconstructor =
///     Reconstructor::with_arm(arm, ReconstructorOptions::new(SolverKind::LmFull))?;
/// let result = reconstructor.reconstruct(&frame)?;
/// assert!(!result.flagged() && result.converged);
/// assert!(result.normalized_loss() < 1e-3);
/// // the next frame starts from this answer; `reset` forgets it
/// reconstructor.reset();
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Reconstructor {
    setup: Arc<Setup>,
    engine: Engine,
    has_previous: bool,
    /// Frames asked for so far (the index in error messages).
    frames: usize,
    result: FrameResult,
    /// The frame of [`reconstruct_arrays`](Self::reconstruct_arrays).
    frame: MarkerFrame,
    /// The frame with the outlier test's rejections.
    work: MarkerFrame,
    /// The warm state before the frame, for the outlier test's second solve.
    warm: WarmState,
}

impl std::fmt::Debug for Reconstructor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reconstructor")
            .field("arm", &self.setup.arm.name())
            .field("solver", &self.setup.solver)
            .field("parameters", &self.setup.parameters())
            .field("options", &self.setup.options)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

// A reconstructor moves to the thread that serves its stream.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<Reconstructor>();
};

impl Reconstructor {
    /// A reconstructor on `inputs` with `options` (the solver: `options.solver`, else the
    /// best the inputs allow, [`Inputs::best_solver`], with `nn+map` instead of `nn+lm` when
    /// the options carry a coefficient prior or a temporal model).
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] for settings out of range,
    /// [`SolveError::MissingInput`] when the solver needs a network or a basis the inputs
    /// lack, [`SolveError::BasisMismatch`] when the network or the basis was made for
    /// another arm.
    pub fn new(inputs: Inputs, options: ReconstructorOptions) -> Result<Reconstructor, SolveError> {
        options.validate()?;
        if options.temporal == Temporal::Smoother {
            return Err(SolveError::InvalidOption {
                option: "ReconstructorOptions::temporal",
                value: "smoother".into(),
                expected: "none or filter for a reconstructor, which serves frames as they come: the smoother needs the whole recording (reconstruct a recording with Temporal::Smoother instead)",
            });
        }
        let solver = options.solver.unwrap_or_else(|| {
            // with a network and a coefficient prior (a model that stores one) the MAP
            // refinement, which weighs the markers by their noise; the temporal models
            // run on it
            match inputs.best_solver() {
                SolverKind::NnLm
                    if options.map.prior.is_some() || options.temporal != Temporal::None =>
                {
                    SolverKind::NnMap
                }
                best => best,
            }
        });
        let setup = Arc::new(Setup::resolve(inputs, solver, options)?);
        let engine = setup.engine()?;
        Ok(Reconstructor::with_engine(setup, engine))
    }

    /// A reconstructor from a network (or another [`InitialGuess`]) on its own arm:
    /// `nn+lm` by default; `nn`, `lm` in the network's basis, `lm-full` and `fb` on its arm
    /// as `options.solver` says.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_guess(
        guess: Arc<dyn InitialGuess>,
        options: ReconstructorOptions,
    ) -> Result<Reconstructor, SolveError> {
        Reconstructor::new(Inputs::with_guess(guess), options)
    }

    /// A reconstructor in a basis on its arm: `lm` by default; `lm-full` and `fb` on its
    /// arm as `options.solver` says.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_basis(
        basis: Basis,
        options: ReconstructorOptions,
    ) -> Result<Reconstructor, SolveError> {
        Reconstructor::new(Inputs::with_basis(basis), options)
    }

    /// A reconstructor on an arm alone: `lm-full` by default, or `fb`.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_arm(arm: Arm, options: ReconstructorOptions) -> Result<Reconstructor, SolveError> {
        Reconstructor::new(Inputs::with_arm(arm), options)
    }

    fn with_engine(setup: Arc<Setup>, engine: Engine) -> Reconstructor {
        let result = FrameResult::new(&setup.arm, setup.parameters(), setup.variances());
        let frame = MarkerFrame::empty(setup.arm.marker_count());
        let warm = WarmState {
            coefficients: vec![0.0; setup.basis.as_ref().map_or(0, Basis::parameters)],
            strain: setup.arm.rest_strain().clone(),
            has_previous: false,
        };
        Reconstructor {
            work: frame.clone(),
            setup,
            engine,
            has_previous: false,
            frames: 0,
            result,
            frame,
            warm,
        }
    }

    /// Another reconstructor with the same setup (arm, basis, network, options) and no
    /// history: for another stream or another thread. The basis and the network are
    /// shared, the scratch space is its own.
    #[must_use]
    pub fn fork(&self) -> Reconstructor {
        Reconstructor::fork_of(&self.setup)
    }

    /// A reconstructor on `setup` with no history.
    pub(crate) fn fork_of(setup: &Arc<Setup>) -> Reconstructor {
        let engine = setup
            .engine()
            .expect("the setup was checked when the first reconstructor was made");
        Reconstructor::with_engine(Arc::clone(setup), engine)
    }

    /// The setup, to fork from on other threads.
    pub(crate) fn setup(&self) -> &Arc<Setup> {
        &self.setup
    }

    /// The arm (with the `η` of the options).
    #[must_use]
    pub fn arm(&self) -> &Arm {
        &self.setup.arm
    }

    /// The solver.
    #[must_use]
    pub fn solver(&self) -> SolverKind {
        self.setup.solver
    }

    /// The settings.
    #[must_use]
    pub fn options(&self) -> &ReconstructorOptions {
        &self.setup.options
    }

    /// The basis of `nn`, `nn+lm` and `lm` (`None` for `lm-full` and `fb`).
    #[must_use]
    pub fn basis(&self) -> Option<&Basis> {
        self.setup.basis.as_ref()
    }

    /// The network, when the reconstructor has one.
    #[must_use]
    pub fn guess(&self) -> Option<&Arc<dyn InitialGuess>> {
        self.setup.guess.as_ref()
    }

    /// Coefficients per frame (`p`; 0 for `lm-full` and `fb`).
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.setup.parameters()
    }

    /// Whether a frame's answer depends on the frames before it (warm start, or the
    /// occlusion fill of `nn+lm`): then frames must come in order.
    #[must_use]
    pub fn sequential(&self) -> bool {
        self.setup.solver.sequential(self.setup.options.warm_start)
    }

    pub(crate) fn wants_uncertainty(&self) -> bool {
        self.setup.wants_uncertainty()
    }

    /// The last frame's result (a flagged placeholder before the first frame).
    #[must_use]
    pub fn result(&self) -> &FrameResult {
        &self.result
    }

    /// A frame buffer for this arm's markers (all at the identity pose, valid), to fill
    /// and pass to [`reconstruct`](Self::reconstruct).
    #[must_use]
    pub fn empty_frame(&self) -> MarkerFrame {
        MarkerFrame::empty(self.setup.arm.marker_count())
    }

    /// Forgets the previous frame: the next one starts cold (the basis offset, the rest
    /// strain) and `nn+lm` fills occluded markers from the rest posture. Call it between
    /// independent sequences, or after a gap in a stream.
    pub fn reset(&mut self) {
        self.has_previous = false;
        match &mut self.engine {
            Engine::Network(r) => r.forget(),
            Engine::Map(m) => m.forget(),
            _ => {}
        }
    }

    /// Reconstructs one frame (allocation-free): checks it for the arm (marker count,
    /// finite and orthonormal valid markers), solves it from the previous answer when warm
    /// start is on, and returns the result, which stays readable through
    /// [`result`](Self::result) until the next call. A frame with nothing to fit is
    /// flagged ([`FrameStatus`]), not refused.
    ///
    /// # Errors
    /// [`SolveError::Frame`] for an unusable frame (its index: the frames asked for
    /// before it), and the solver's errors ([`SolveError::Diverged`] from a start where `J`
    /// is not finite or an FB step that is too large; [`SolveError::NotConverged`] when
    /// convergence is required). After an error the previous answer stays the warm start.
    pub fn reconstruct(&mut self, frame: &MarkerFrame) -> Result<&FrameResult, SolveError> {
        let start = Instant::now();
        let index = self.frames;
        self.frames += 1;
        self.solve(frame, None, start)
            .map_err(|e| at_frame(e, index))?;
        Ok(&self.result)
    }

    /// [`reconstruct`](Self::reconstruct) of a frame taken at `time` \[s\]: the temporal
    /// filter predicts over the time since the previous frame (a gap — dropped frames —
    /// widens its prediction); without the filter the time is not used.
    ///
    /// # Errors
    /// As [`reconstruct`](Self::reconstruct).
    pub fn reconstruct_at(
        &mut self,
        frame: &MarkerFrame,
        time: f64,
    ) -> Result<&FrameResult, SolveError> {
        let start = Instant::now();
        let index = self.frames;
        self.frames += 1;
        self.solve(frame, Some(time), start)
            .map_err(|e| at_frame(e, index))?;
        Ok(&self.result)
    }

    /// The temporal filter, when the reconstructor tracks frames with one.
    #[must_use]
    pub fn filter(&self) -> Option<&crate::temporal::KalmanFilter> {
        match &self.engine {
            Engine::Map(m) => m.filter().map(FrameFilter::kalman),
            _ => None,
        }
    }

    /// [`reconstruct`](Self::reconstruct) from flat arrays in the layout of a recording
    /// file: `position` (`3·M`: `x y z` per marker), `director` (`9·M`: per marker the
    /// directors `d1, d2, d3` as rows) and `valid` (`M`; `None`: a marker holding NaN is
    /// occluded), through a frame buffer of the reconstructor
    /// ([`MarkerFrame::fill_from_arrays`]). Allocation-free.
    ///
    /// # Errors
    /// [`SolveError::Frame`] for arrays of the wrong length or an unusable marker, and as
    /// [`reconstruct`](Self::reconstruct).
    pub fn reconstruct_arrays(
        &mut self,
        position: &[f64],
        director: &[f64],
        valid: Option<&[bool]>,
    ) -> Result<&FrameResult, SolveError> {
        self.reconstruct_arrays_at(position, director, valid, None)
    }

    /// [`reconstruct_arrays`](Self::reconstruct_arrays) of a frame taken at `time` \[s\]
    /// (`None`: one frame interval after the previous), as
    /// [`reconstruct_at`](Self::reconstruct_at). Allocation-free.
    ///
    /// # Errors
    /// As [`reconstruct_arrays`](Self::reconstruct_arrays).
    pub fn reconstruct_arrays_at(
        &mut self,
        position: &[f64],
        director: &[f64],
        valid: Option<&[bool]>,
        time: Option<f64>,
    ) -> Result<&FrameResult, SolveError> {
        let start = Instant::now();
        let index = self.frames;
        self.frames += 1;
        let mut frame = std::mem::replace(&mut self.frame, MarkerFrame::empty(0));
        let outcome = match frame.fill_from_arrays(position, director, valid) {
            Ok(()) => self.solve(&frame, time, start),
            Err(source) => Err(SolveError::Frame { frame: 0, source }),
        };
        self.frame = frame;
        outcome.map_err(|e| at_frame(e, index))?;
        Ok(&self.result)
    }

    /// One frame into `self.result`, with the outlier test when it is on
    /// ([`OutlierTest`]): the worst marker beyond the threshold is rejected and the frame
    /// solved again from the same warm state, until none is left or a minority has gone.
    fn solve(
        &mut self,
        frame: &MarkerFrame,
        time: Option<f64>,
        start: Instant,
    ) -> Result<(), SolveError> {
        let valid = frame.valid_count();
        let test = match self.setup.options.outliers {
            // the network alone fits nothing: its misfit is the network's error
            Some(t)
                if valid >= 3
                    && frame.len() == self.work.len()
                    && self.setup.solver != SolverKind::Nn =>
            {
                t
            }
            _ => return self.solve_once(frame, time, start),
        };
        self.engine.save(&mut self.warm);
        self.warm.has_previous = self.has_previous;
        self.solve_once(frame, time, start)?;
        let limit = test.limit();
        let most = (valid - 1) / 2;
        let mut rejected = 0;
        let mut work = std::mem::replace(&mut self.work, MarkerFrame::empty(0));
        let outcome = loop {
            if self.result.flagged() || rejected == most {
                break Ok(());
            }
            let worst = (0..frame.len())
                .filter(|&m| (rejected == 0 && frame.valid[m]) || (rejected > 0 && work.valid[m]))
                .map(|m| (m, self.result.marker_misfit[m]))
                .filter(|(_, phi)| *phi > limit)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let Some((m, _)) = worst else {
                break Ok(());
            };
            if rejected == 0 {
                work.position.copy_from_slice(&frame.position);
                work.lab_from_material
                    .copy_from_slice(&frame.lab_from_material);
                work.valid.copy_from_slice(&frame.valid);
            }
            work.valid[m] = false;
            rejected += 1;
            self.engine.restore(&self.warm);
            self.has_previous = self.warm.has_previous;
            if let Err(e) = self.solve_once(&work, time, start) {
                break Err(e);
            }
        };
        if outcome.is_ok() && rejected > 0 {
            // misfits of every seen marker (the rejected too: how far off they are), and
            // the rejected marked as such
            let out = &mut self.result;
            if !out.flagged() {
                out.set_misfits(&self.setup.arm, &self.engine.workspace().marker_pose, frame);
            }
            for m in 0..frame.len() {
                if frame.valid[m] && !work.valid[m] {
                    out.markers[m] = MarkerStatus::Rejected;
                }
            }
        }
        self.work = work;
        outcome
    }

    /// One frame into `self.result`, as it is.
    fn solve_once(
        &mut self,
        frame: &MarkerFrame,
        time: Option<f64>,
        start: Instant,
    ) -> Result<(), SolveError> {
        let setup = &*self.setup;
        let arm = &setup.arm;
        let out = &mut self.result;
        let valid = frame.valid_count();
        let predicted =
            valid == 0 && matches!(&self.engine, Engine::Map(m) if m.filter().is_some());
        let status = if predicted {
            FrameStatus::Predicted
        } else if valid == 0 {
            FrameStatus::NoValidMarkers
        } else if setup.solver == SolverKind::Nn && valid < frame.len() {
            FrameStatus::Occluded
        } else {
            FrameStatus::Reconstructed
        };
        // (every engine checks the frames it solves)
        if status.flagged() {
            frame
                .check_for(arm)
                .map_err(|source| SolveError::Frame { frame: 0, source })?;
            out.set_flagged(status, arm, &setup.rest_posture, frame);
            out.latency = start.elapsed();
            return Ok(());
        }
        let warm = setup.options.warm_start && self.has_previous;
        out.clear_uncertainty();
        out.prior_distance = f64::NAN;
        out.beyond_prior = false;
        let (terms, iterations, converged, network): (ObjectiveTerms, u32, bool, f64) =
            match &mut self.engine {
                Engine::Network(r) => {
                    let report = r.reconstruct(
                        frame,
                        &mut out.coefficients,
                        &mut out.strain,
                        &mut out.posture,
                    )?;
                    out.covariance.set(r.covariance());
                    out.information.set(r.information());
                    let converged = report.lm.is_none_or(|l| l.stop.converged());
                    (
                        report.terms,
                        report.iterations(),
                        converged,
                        report.network_objective,
                    )
                }
                Engine::Map(m) => {
                    let report = m.reconstruct(
                        frame,
                        time,
                        &mut out.coefficients,
                        &mut out.strain,
                        &mut out.posture,
                    )?;
                    out.covariance.set(m.covariance());
                    out.information.set(m.information());
                    out.prior_distance = report.prior_distance;
                    out.beyond_prior = report.beyond_prior;
                    let converged = report.lm.is_none_or(|l| l.stop.converged());
                    (
                        report.terms,
                        report.lm.map_or(0, |l| l.iterations),
                        converged,
                        report.network_objective,
                    )
                }
                Engine::Basis { lm, previous } => {
                    // warm: the previous answer, unless the cold start fits this frame
                    // better (a jump in the sequence, where descent from the previous
                    // answer can slide into a spurious basin)
                    out.coefficients.fill(0.0);
                    if warm
                        && lm.value_at(frame, previous)? < lm.value_at(frame, &out.coefficients)?
                    {
                        out.coefficients.copy_from_slice(previous);
                    }
                    let report = lm.solve(frame, &mut out.coefficients)?;
                    previous.copy_from_slice(&out.coefficients);
                    let ws = lm.workspace();
                    copy_strain(&mut out.strain, &ws.strain);
                    copy_posture(&mut out.posture, &ws.posture);
                    out.covariance.set(lm.covariance());
                    out.information.set(lm.information());
                    (
                        report.terms,
                        report.iterations,
                        report.stop.converged(),
                        f64::NAN,
                    )
                }
                Engine::Full { lm, previous } => {
                    copy_strain(&mut out.strain, arm.rest_strain());
                    if warm && lm.value_at(frame, previous)? < lm.value_at(frame, &out.strain)? {
                        copy_strain(&mut out.strain, previous);
                    }
                    let report = lm.solve(frame, &mut out.strain)?;
                    copy_strain(previous, &out.strain);
                    copy_posture(&mut out.posture, &lm.workspace().posture);
                    out.strain_variance.set(lm.variance());
                    (
                        report.terms,
                        report.iterations,
                        report.stop.converged(),
                        f64::NAN,
                    )
                }
                Engine::Fb { fb, previous } => {
                    if warm {
                        copy_strain(&mut out.strain, previous);
                    } else {
                        copy_strain(&mut out.strain, arm.rest_strain());
                    }
                    let report = fb.solve(frame, &mut out.strain)?;
                    copy_strain(previous, &out.strain);
                    copy_posture(&mut out.posture, &fb.workspace().posture);
                    (report.terms, report.iterations, report.converged, f64::NAN)
                }
            };
        self.has_previous = true;
        out.terms = terms;
        out.iterations = iterations;
        out.converged = converged;
        out.network_objective = network;
        out.status = status;
        out.set_markers(frame);
        out.set_misfits(arm, &self.engine.workspace().marker_pose, frame);
        out.latency = start.elapsed();
        Ok(())
    }
}

/// Maps a single-frame error onto frame `t` of a sequence.
pub(crate) fn at_frame(e: SolveError, t: usize) -> SolveError {
    match e {
        SolveError::Frame { source, .. } => SolveError::Frame { frame: t, source },
        SolveError::NoValidMarkers { .. } => SolveError::NoValidMarkers { frame: t },
        other => other,
    }
}

/// The settings the MAP refinement and the temporal models need: a noise and a prior for
/// `nn+map`, `nn+map` for the filter, and no smoother on a stream.
fn check_estimation(solver: SolverKind, options: &ReconstructorOptions) -> Result<(), SolveError> {
    if solver == SolverKind::NnMap {
        if options.map.prior.is_none() {
            return Err(SolveError::MissingInput {
                solver: "nn+map",
                needs: "the coefficient prior of the model's training set (MapOptions::prior); a model file written before fastrod stored it has none: retrain it (`fastrod sample`, then `fastrod train`) or refine with nn+lm",
            });
        }
        if options.map.noise.is_none() {
            return Err(SolveError::MissingInput {
                solver: "nn+map",
                needs: "the stated marker noise (MapOptions::noise: σ_p as a fraction of L, σ_a in rad)",
            });
        }
        if options.refine.huber.is_some() {
            return Err(SolveError::InvalidOption {
                option: "LmOptions::huber with nn+map",
                value: format!("{:?}", options.refine.huber),
                expected: "none: the MAP refinement weighs the markers by their stated Gaussian noise; Huber weights apply to nn+lm",
            });
        }
    }
    if options.temporal != Temporal::None && solver != SolverKind::NnMap {
        return Err(SolveError::InvalidOption {
            option: "ReconstructorOptions::temporal",
            value: options.temporal.to_string(),
            expected: "none with this solver: the temporal filter and smoother run on the MAP refinement (solver nn+map)",
        });
    }
    Ok(())
}
