//! The per-frame reconstruction of a marker recording with a chosen solver.
//!
//! # Order and parallelism
//! Cold solvers (`nn`, and `lm`, `lm-full`, `fb` without warm start) treat every frame
//! on its own, so frames run in parallel (rayon), each thread with its own solver and
//! scratch space. Warm solvers start each frame from the previous frame's answer, and
//! `nn+lm` fills occluded markers from it, so the sequence order matters: by default
//! they run in order on one thread (as a live stream would), or, with
//! [`ReconstructOptions::chunk`] `= k > 0`, in parallel chunks of `k` frames, each chunk
//! starting afresh (cold, occlusions filled from the rest posture) and warm inside. The
//! answer then depends on `k` only at chunk starts, never on the number of threads.

use std::str::FromStr;
use std::time::Instant;

use fastrod_core::{Arm, MarkerFrame, Posture, Strain, integrate};
use fastrod_io::{MarkerRecording, ReconstructedFrame, Reconstruction};
use rayon::prelude::*;

use crate::error::SolveError;
use crate::fb::{FbOptions, ForwardBackward};
use crate::lm::{Basis, BasisLm, FullLm, LmOptions, copy_posture, copy_strain};
use crate::refine::{InitialGuess, Refiner};
use crate::stats::Summary;

/// Which solver reconstructs the frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SolverKind {
    /// The network alone (needs a model); frames with an occluded marker are flagged.
    Nn,
    /// The network, refined by 1–3 Levenberg–Marquardt steps in its basis (needs a
    /// model); serves frames with occluded markers.
    NnLm,
    /// Levenberg–Marquardt in a basis (a model's or a basis file's), warm-started from
    /// the previous frame (cold: from the basis offset, `c = 0`; see the module docs for
    /// the choice between the two).
    Lm,
    /// Levenberg–Marquardt on the full strain field (needs only the arm).
    LmFull,
    /// The forward–backward baseline of the prior work (needs only the arm).
    Fb,
}

impl SolverKind {
    /// All solvers, in the order of `--solver`'s help.
    pub const ALL: [SolverKind; 5] = [
        SolverKind::Nn,
        SolverKind::NnLm,
        SolverKind::Lm,
        SolverKind::LmFull,
        SolverKind::Fb,
    ];

    /// The command-line name: `nn`, `nn+lm`, `lm`, `lm-full`, `fb`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Nn => "nn",
            SolverKind::NnLm => "nn+lm",
            SolverKind::Lm => "lm",
            SolverKind::LmFull => "lm-full",
            SolverKind::Fb => "fb",
        }
    }

    /// Whether it needs a trained network.
    #[must_use]
    pub fn needs_model(self) -> bool {
        matches!(self, SolverKind::Nn | SolverKind::NnLm)
    }

    /// Whether it needs a basis (a model's or a basis file's).
    #[must_use]
    pub fn needs_basis(self) -> bool {
        self != SolverKind::LmFull && self != SolverKind::Fb
    }

    /// Whether its frames depend on the previous frame (`warm_start` for `lm`,
    /// `lm-full`, `fb`; always for `nn+lm`, whose occluded markers are filled from it).
    #[must_use]
    pub fn sequential(self, warm_start: bool) -> bool {
        match self {
            SolverKind::Nn => false,
            SolverKind::NnLm => true,
            _ => warm_start,
        }
    }
}

impl std::fmt::Display for SolverKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SolverKind {
    type Err = String;

    fn from_str(s: &str) -> Result<SolverKind, String> {
        SolverKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown solver `{s}`: use nn, nn+lm, lm, lm-full or fb"))
    }
}

/// Settings of a reconstruction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReconstructOptions {
    /// The solver (`--solver`; default `nn+lm`).
    pub solver: SolverKind,
    /// Levenberg–Marquardt settings of `lm` and `lm-full` (default
    /// [`LmOptions::default`]).
    pub lm: LmOptions,
    /// The refinement of `nn+lm` (default [`LmOptions::refinement`]: 3 steps).
    pub refine: LmOptions,
    /// The FB baseline's settings.
    pub fb: FbOptions,
    /// Start `lm`, `lm-full` and `fb` from the previous frame's answer (`--cold` turns
    /// it off; default `true`).
    pub warm_start: bool,
    /// Sequential solvers: `0` runs the frames in order on one thread; `k > 0` in
    /// parallel chunks of `k` frames, each starting afresh (`--chunk`; default `0`).
    pub chunk: usize,
    /// Run independent frames (and chunks) in parallel (default `true`; `false` for
    /// timing on one core).
    pub parallel: bool,
}

impl Default for ReconstructOptions {
    fn default() -> ReconstructOptions {
        ReconstructOptions {
            solver: SolverKind::NnLm,
            lm: LmOptions::default(),
            refine: LmOptions::refinement(),
            fb: FbOptions::default(),
            warm_start: true,
            chunk: 0,
            parallel: true,
        }
    }
}

impl ReconstructOptions {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] naming the setting.
    pub fn validate(&self) -> Result<(), SolveError> {
        self.lm.validate()?;
        self.refine.validate()?;
        self.fb.validate()
    }
}

/// What a reconstruction uses besides the recording: the arm, and (as the solver
/// needs) a basis and a network.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// The arm.
    pub arm: &'a Arm,
    /// A basis for `lm` (built from the network's when absent).
    pub basis: Option<&'a Basis>,
    /// A network for `nn` and `nn+lm`.
    pub guess: Option<&'a dyn InitialGuess>,
}

/// A reconstructed recording with its summary.
#[derive(Clone, Debug)]
pub struct ReconstructionOutput {
    /// The frames (conventions §6 schema with [`Reconstruction::write_npz`]).
    pub reconstruction: Reconstruction,
    /// Statistics (and errors against ground truth when the recording has it).
    pub summary: Summary,
    /// Per frame, the posterior covariance of the coefficients (`p × p`, row-major;
    /// NaN for flagged frames), when asked for with [`LmOptions::covariance`] of a
    /// solver in a basis (`lm`, `nn+lm`).
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Per frame, the posterior variance of each free strain of `lm-full`
    /// ([`FullLm::variance`], `N` each in the order of [`FullLm::variable_order`]; NaN for
    /// flagged frames), when asked for with [`LmOptions::covariance`].
    pub variance: Option<Vec<Vec<f64>>>,
}

/// Checks a recording against the arm: marker layout, embedded arm, ground truth, and
/// every frame (finite, orthonormal valid markers).
///
/// # Errors
/// [`SolveError::RecordingMismatch`] or [`SolveError::Frame`].
pub fn check_recording(arm: &Arm, recording: &MarkerRecording) -> Result<(), SolveError> {
    let mismatch = |difference: String| SolveError::RecordingMismatch {
        arm: arm.name().to_string(),
        difference,
    };
    // the one tolerance of fastrod-io (arc lengths to the precision the file was in)
    fastrod_io::tolerance::check_marker_layout(arm, &recording.marker_s, recording.input.precision)
        .map_err(mismatch)?;
    if let Some(a) = &recording.arm
        && let Some(d) = arm.difference(a)
    {
        return Err(mismatch(format!("{d} (recording made for `{}`)", a.name())));
    }
    if recording.time.len() != recording.frames.len() {
        return Err(mismatch(format!(
            "it has {} times for {} frames",
            recording.time.len(),
            recording.frames.len()
        )));
    }
    if let Some(truth) = &recording.truth {
        if truth.len() != recording.frames.len() {
            return Err(mismatch(format!(
                "it has ground truth for {} of {} frames",
                truth.len(),
                recording.frames.len()
            )));
        }
        if let Some(t) = truth
            .iter()
            .position(|g| g.strain.elements() != arm.elements())
        {
            return Err(mismatch(format!(
                "ground truth of frame {t} has {} elements, the arm {}",
                truth[t].strain.elements(),
                arm.elements()
            )));
        }
    }
    for (t, f) in recording.frames.iter().enumerate() {
        f.check_for(arm)
            .map_err(|source| SolveError::Frame { frame: t, source })?;
    }
    Ok(())
}

/// Reconstructs every frame of `recording` (checked first) with the solver of
/// `options`.
///
/// # Errors
/// [`SolveError::InvalidOption`], [`SolveError::MissingInput`] (a solver without its
/// model or basis), [`SolveError::BasisMismatch`], [`SolveError::RecordingMismatch`],
/// [`SolveError::Frame`], and solver errors (e.g. FB divergence) naming the frame.
pub fn reconstruct(
    inputs: &Inputs<'_>,
    recording: &MarkerRecording,
    options: &ReconstructOptions,
) -> Result<ReconstructionOutput, SolveError> {
    reconstruct_with_progress(inputs, recording, options, &|_| {})
}

/// [`reconstruct`], calling `progress(k)` as each `k` more frames are done (from the
/// worker threads when frames run in parallel), e.g. for a progress bar of the slow FB
/// baseline.
///
/// # Errors
/// As [`reconstruct`].
pub fn reconstruct_with_progress(
    inputs: &Inputs<'_>,
    recording: &MarkerRecording,
    options: &ReconstructOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ReconstructionOutput, SolveError> {
    options.validate()?;
    let arm = inputs.arm;
    check_recording(arm, recording)?;
    let mut owned = None;
    let basis = resolve_basis(inputs, options.solver, &mut owned)?;
    let setup = Setup {
        arm,
        basis,
        guess: inputs.guess,
        options,
    };
    // validate the setup once (and use it for the sequential path)
    let mut first = FrameSolver::new(&setup)?;
    let t = recording.len();
    let n = arm.elements();
    let p = setup.parameters();
    let want_covariance = setup.covariance();
    let uncertainty_len = setup.uncertainty_len();
    let mut frames: Vec<ReconstructedFrame> = (0..t).map(|_| blank_frame(n, p)).collect();
    // per frame, the covariance (basis solvers) or the variances (lm-full)
    let mut covariance: Vec<Vec<f64>> = (0..t).map(|_| vec![f64::NAN; uncertainty_len]).collect();
    let sequential = options.solver.sequential(options.warm_start);
    let inputs_frames = &recording.frames;
    if !options.parallel || (sequential && options.chunk == 0) {
        for (i, ((out, cov), frame)) in frames
            .iter_mut()
            .zip(covariance.iter_mut())
            .zip(inputs_frames)
            .enumerate()
        {
            first.solve(frame, out, cov).map_err(|e| at_frame(e, i))?;
            progress(1);
        }
    } else if sequential {
        let k = options.chunk;
        frames
            .par_chunks_mut(k)
            .zip(covariance.par_chunks_mut(k))
            .zip(inputs_frames.par_chunks(k))
            .enumerate()
            .try_for_each(|(c, ((outs, covs), ins))| {
                let mut solver = FrameSolver::new(&setup)?;
                for (i, ((out, cov), frame)) in
                    outs.iter_mut().zip(covs.iter_mut()).zip(ins).enumerate()
                {
                    solver
                        .solve(frame, out, cov)
                        .map_err(|e| at_frame(e, c * k + i))?;
                    progress(1);
                }
                Ok::<(), SolveError>(())
            })?;
    } else {
        drop(first);
        frames
            .par_iter_mut()
            .zip(covariance.par_iter_mut())
            .zip(inputs_frames.par_iter())
            .enumerate()
            .try_for_each_init(
                || FrameSolver::new(&setup).expect("the setup was checked above"),
                |solver, (i, ((out, cov), frame))| {
                    solver.solve(frame, out, cov).map_err(|e| at_frame(e, i))?;
                    progress(1);
                    Ok::<(), SolveError>(())
                },
            )?;
    }
    let reconstruction = Reconstruction {
        arm: arm.clone(),
        time: recording.time.clone(),
        frames,
        solver: options.solver.name().to_string(),
    };
    let valid: Vec<usize> = recording
        .frames
        .iter()
        .map(MarkerFrame::valid_count)
        .collect();
    let summary = Summary::of(&reconstruction, &valid, recording.truth.as_deref());
    let (covariance, variance) = match (want_covariance, options.solver) {
        (false, _) => (None, None),
        (true, SolverKind::LmFull) => (None, Some(covariance)),
        (true, _) => (Some(covariance), None),
    };
    Ok(ReconstructionOutput {
        reconstruction,
        summary,
        covariance,
        variance,
    })
}

/// The basis a solver uses: the one given, else the network's (built into `owned`).
pub(crate) fn resolve_basis<'a>(
    inputs: &Inputs<'a>,
    solver: SolverKind,
    owned: &'a mut Option<Basis>,
) -> Result<Option<&'a Basis>, SolveError> {
    if solver.needs_model() && inputs.guess.is_none() {
        return Err(SolveError::MissingInput {
            solver: solver.name(),
            needs: "a trained model (--model model.fastrod)",
        });
    }
    if let Some(g) = inputs.guess
        && let Some(d) = inputs.arm.difference(g.arm())
    {
        return Err(SolveError::BasisMismatch {
            arm: inputs.arm.name().to_string(),
            difference: format!("the model was trained for `{}`: {d}", g.arm().name()),
        });
    }
    if !solver.needs_basis() {
        return Ok(None);
    }
    if solver.needs_model() {
        // the network's own basis (a given basis must be the same size)
        if let Some(b) = inputs.basis {
            return Ok(Some(b));
        }
        let g = inputs.guess.expect("checked above");
        *owned = Some(Basis::new(inputs.arm, g.map())?);
        return Ok(owned.as_ref());
    }
    if let Some(b) = inputs.basis {
        if let Some(d) = inputs.arm.difference(b.arm()) {
            return Err(SolveError::BasisMismatch {
                arm: inputs.arm.name().to_string(),
                difference: d,
            });
        }
        return Ok(Some(b));
    }
    if let Some(g) = inputs.guess {
        *owned = Some(Basis::new(inputs.arm, g.map())?);
        return Ok(owned.as_ref());
    }
    Err(SolveError::MissingInput {
        solver: solver.name(),
        needs: "a basis (--basis basis.npz, or a model with --model)",
    })
}

/// A frame not solved yet, on the grid of `n` elements with `p` coefficients: the straight
/// rod, zero coefficients, NaN objective and errors.
pub(crate) fn blank_frame(n: usize, p: usize) -> ReconstructedFrame {
    ReconstructedFrame {
        posture: Posture::new(n),
        strain: Strain::straight(n),
        coefficients: vec![0.0; p],
        objective: f64::NAN,
        error: f64::NAN,
        normalized_loss: f64::NAN,
        latency_s: 0.0,
        iterations: 0,
        converged: false,
        flagged: false,
    }
}

/// Maps a single-frame error onto frame `t` of a recording.
pub(crate) fn at_frame(e: SolveError, t: usize) -> SolveError {
    match e {
        SolveError::Frame { source, .. } => SolveError::Frame { frame: t, source },
        SolveError::NoValidMarkers { .. } => SolveError::NoValidMarkers { frame: t },
        other => other,
    }
}

/// Everything a per-thread solver is built from.
pub(crate) struct Setup<'a> {
    pub arm: &'a Arm,
    pub basis: Option<&'a Basis>,
    pub guess: Option<&'a dyn InitialGuess>,
    pub options: &'a ReconstructOptions,
}

impl Setup<'_> {
    /// Coefficients per frame (0 for solvers without a basis).
    pub fn parameters(&self) -> usize {
        if self.options.solver.needs_basis() {
            self.basis.map_or(0, Basis::parameters)
        } else {
            0
        }
    }

    /// Whether the solver reports a covariance (`lm`, `nn+lm`) or variances (`lm-full`).
    pub fn covariance(&self) -> bool {
        match self.options.solver {
            SolverKind::NnLm => self.options.refine.covariance,
            SolverKind::Lm | SolverKind::LmFull => self.options.lm.covariance,
            _ => false,
        }
    }

    /// The length of a frame's covariance buffer of [`FrameSolver::solve`]: `p²` for the
    /// solvers in a basis, `N` (the free strains) for `lm-full`, 0 without covariance.
    pub fn uncertainty_len(&self) -> usize {
        if !self.covariance() {
            return 0;
        }
        if self.options.solver == SolverKind::LmFull {
            FullLm::variable_layout(self.arm).len()
        } else {
            let p = self.parameters();
            p * p
        }
    }
}

enum Engine<'a> {
    Network(Box<Refiner<'a>>),
    Basis {
        lm: Box<BasisLm<'a>>,
        previous: Vec<f64>,
    },
    Full {
        lm: Box<FullLm<'a>>,
        previous: Strain,
    },
    Fb {
        fb: Box<ForwardBackward<'a>>,
        previous: Strain,
    },
}

/// One thread's solver with its warm state.
pub(crate) struct FrameSolver<'a> {
    kind: SolverKind,
    engine: Engine<'a>,
    warm: bool,
    has_previous: bool,
    arm: &'a Arm,
    rest_posture: Posture,
}

impl<'a> FrameSolver<'a> {
    pub fn new(setup: &Setup<'a>) -> Result<FrameSolver<'a>, SolveError> {
        let o = setup.options;
        let arm = setup.arm;
        let engine = match o.solver {
            SolverKind::Nn | SolverKind::NnLm => {
                let guess = setup.guess.ok_or(SolveError::MissingInput {
                    solver: o.solver.name(),
                    needs: "a trained model (--model model.fastrod)",
                })?;
                let basis = setup.basis.ok_or(SolveError::MissingInput {
                    solver: o.solver.name(),
                    needs: "the model's basis",
                })?;
                let refine = (o.solver == SolverKind::NnLm).then_some(o.refine);
                Engine::Network(Box::new(Refiner::new(guess, basis, refine)?))
            }
            SolverKind::Lm => {
                let basis = setup.basis.ok_or(SolveError::MissingInput {
                    solver: "lm",
                    needs: "a basis (--basis basis.npz, or a model with --model)",
                })?;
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
        };
        Ok(FrameSolver {
            kind: o.solver,
            engine,
            warm: o.warm_start,
            has_previous: false,
            arm,
            rest_posture: integrate(arm, arm.rest_strain()),
        })
    }

    /// Forgets the previous frame.
    pub fn reset(&mut self) {
        self.has_previous = false;
        if let Engine::Network(r) = &mut self.engine {
            r.forget();
        }
    }

    /// Reconstructs `frame` into `out` (buffers of the right sizes; `covariance` of
    /// [`Setup::uncertainty_len`]: the coefficients' covariance, or for `lm-full` the
    /// strains' variances), timing it; flags the frame when there is nothing to
    /// reconstruct from (no valid marker, or an occluded marker for the network alone).
    pub fn solve(
        &mut self,
        frame: &MarkerFrame,
        out: &mut ReconstructedFrame,
        covariance: &mut [f64],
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
            out.converged = false;
            out.flagged = true;
            covariance.fill(f64::NAN);
            out.latency_s = start.elapsed().as_secs_f64();
            return Ok(());
        }
        let warm = self.warm && self.has_previous;
        let (terms, iterations, converged) = match &mut self.engine {
            Engine::Network(r) => {
                let report = r.reconstruct(frame, &mut out.coefficients)?;
                let ws = r.workspace();
                copy_strain(&mut out.strain, &ws.strain);
                copy_posture(&mut out.posture, &ws.posture);
                if let Some(c) = r.covariance() {
                    covariance.copy_from_slice(c);
                }
                // the refinement takes its few steps by design: not a cap to report
                (report.terms, report.iterations(), true)
            }
            Engine::Basis { lm, previous } => {
                // warm: the previous answer, unless the cold start fits this frame better
                // (a jump in the sequence, where descent from the previous answer can
                // slide into a spurious basin)
                out.coefficients.fill(0.0);
                if warm && lm.value_at(frame, previous)? < lm.value_at(frame, &out.coefficients)? {
                    out.coefficients.copy_from_slice(previous);
                }
                let report = lm.solve(frame, &mut out.coefficients)?;
                previous.copy_from_slice(&out.coefficients);
                let ws = lm.workspace();
                copy_strain(&mut out.strain, &ws.strain);
                copy_posture(&mut out.posture, &ws.posture);
                if let Some(c) = lm.covariance() {
                    covariance.copy_from_slice(c);
                }
                (report.terms, report.iterations, report.stop.converged())
            }
            Engine::Full { lm, previous } => {
                copy_strain(&mut out.strain, self.arm.rest_strain());
                if warm && lm.value_at(frame, previous)? < lm.value_at(frame, &out.strain)? {
                    copy_strain(&mut out.strain, previous);
                }
                let report = lm.solve(frame, &mut out.strain)?;
                copy_strain(previous, &out.strain);
                copy_posture(&mut out.posture, &lm.workspace().posture);
                if let Some(v) = lm.variance() {
                    covariance.copy_from_slice(v);
                }
                (report.terms, report.iterations, report.stop.converged())
            }
            Engine::Fb { fb, previous } => {
                if warm {
                    copy_strain(&mut out.strain, previous);
                } else {
                    copy_strain(&mut out.strain, self.arm.rest_strain());
                }
                let report = fb.solve(frame, &mut out.strain)?;
                copy_strain(previous, &out.strain);
                copy_posture(&mut out.posture, &fb.workspace().posture);
                (report.terms, report.iterations, report.converged)
            }
        };
        self.has_previous = true;
        out.objective = terms.value;
        out.error = terms.error();
        out.normalized_loss = terms.normalized_loss();
        out.iterations = iterations;
        out.converged = converged;
        out.flagged = false;
        out.latency_s = start.elapsed().as_secs_f64();
        Ok(())
    }
}
