//! The reconstruction of a marker recording: a loop of the one-frame
//! [`Reconstructor`] over its frames.

use fastrod_core::{Arm, MarkerFrame, Posture, Strain};
use fastrod_io::{MarkerRecording, ReconstructedFrame, Reconstruction};
use rayon::prelude::*;

use crate::error::SolveError;
use crate::estimation::Temporal;
use crate::lm::{copy_posture, copy_strain};
use crate::reconstructor::{
    FrameResult, Inputs, Reconstructor, ReconstructorOptions, SolverKind, at_frame,
};
use crate::stats::Summary;

/// How the frames of a recording are scheduled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordingOptions {
    /// Sequential solvers: `0` runs the frames in order on one thread; `k > 0` in
    /// parallel chunks of `k` frames, each starting afresh (default `0`).
    pub chunk: usize,
    /// Run independent frames (and chunks) in parallel (default `true`; `false` for
    /// timing on one core).
    pub parallel: bool,
    /// `nn+map` frame by frame: a take (the frames between two time stamps that go back,
    /// see [`takes`]) with a frame whose MAP answer lies beyond the prior is served as a
    /// whole by the smoother over that take, instead of solving those frames from their
    /// markers alone by `nn+lm` (docs/estimation.md, "Where the prior does not hold").
    /// Needs the filter's process noise (a model trained by this fastrod stores it);
    /// without it the frames stay with `nn+lm`. (default `true`)
    pub smooth_beyond_prior: bool,
}

impl Default for RecordingOptions {
    fn default() -> RecordingOptions {
        RecordingOptions {
            chunk: 0,
            parallel: true,
            smooth_beyond_prior: true,
        }
    }
}

/// The takes of a recording: runs of frames whose time stamps do not go back (a time
/// stamp before the last one starts the next take, as for the temporal filter).
#[must_use]
pub fn takes(time: &[f64]) -> Vec<core::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..time.len() {
        if time[i] < time[i - 1] {
            out.push(start..i);
            start = i;
        }
    }
    if start < time.len() {
        out.push(start..time.len());
    }
    out
}

/// Settings of a reconstruction of a recording: each frame's reconstructor, and the
/// scheduling of the frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReconstructOptions {
    /// The solver and its settings (default: the best solver the inputs allow).
    pub frame: ReconstructorOptions,
    /// In order or in parallel.
    pub recording: RecordingOptions,
}

impl ReconstructOptions {
    /// The defaults with `solver`.
    #[must_use]
    pub fn new(solver: SolverKind) -> ReconstructOptions {
        ReconstructOptions {
            frame: ReconstructorOptions::new(solver),
            recording: RecordingOptions::default(),
        }
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] naming the setting.
    pub fn validate(&self) -> Result<(), SolveError> {
        self.frame.validate()
    }
}

/// A reconstructed recording with its summary.
#[derive(Clone, Debug)]
pub struct ReconstructionOutput {
    /// The frames (docs/conventions.md §6 schema with [`Reconstruction::write_npz`]).
    pub reconstruction: Reconstruction,
    /// Statistics (and errors against ground truth when the recording has it).
    pub summary: Summary,
    /// Per frame, the posterior covariance of the coefficients (`p × p`, row-major;
    /// NaN for flagged frames), when asked for with [`LmOptions::covariance`](crate::LmOptions::covariance) of a
    /// solver in a basis (`lm`, `nn+lm`).
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Per frame, the posterior variance of each free strain of `lm-full`
    /// ([`FullLm::variance`](crate::FullLm::variance), `N` each in the order of
    /// [`FullLm::variable_layout`](crate::FullLm::variable_layout); NaN for flagged
    /// frames), when asked for with [`LmOptions::covariance`](crate::LmOptions::covariance).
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
/// `options`: a [`Reconstructor`] on `inputs`, looped over the frames
/// ([`Reconstructor::reconstruct_recording`]).
///
/// # Errors
/// [`SolveError::InvalidOption`], [`SolveError::MissingInput`] (a solver without its
/// model or basis), [`SolveError::BasisMismatch`], [`SolveError::RecordingMismatch`],
/// [`SolveError::Frame`], and solver errors (e.g. FB divergence) naming the frame.
pub fn reconstruct(
    inputs: &Inputs,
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
    inputs: &Inputs,
    recording: &MarkerRecording,
    options: &ReconstructOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ReconstructionOutput, SolveError> {
    options.validate()?;
    check_recording(&inputs.arm, recording)?;
    if options.frame.temporal == Temporal::Smoother {
        // the filter forward, then the smoother backward
        let mut frame = options.frame.clone();
        frame.filter.motion = Some(frame.filter.motion_for(Temporal::Smoother));
        frame.temporal = Temporal::Filter;
        let reconstructor = Reconstructor::new(inputs.clone(), frame)?;
        return crate::temporal::smooth_recording(&reconstructor, recording);
    }
    let reconstructor = Reconstructor::new(inputs.clone(), options.frame.clone())?;
    reconstructor.reconstruct_recording_with_progress(recording, &options.recording, progress)
}

/// Serves every take of `recording` that has a frame beyond the prior with the smoother
/// over that take ([`RecordingOptions::smooth_beyond_prior`]): its frames' answers (and
/// covariances, if kept) become the smoothed ones, flagged `smoothed`; `beyond_prior` keeps
/// saying which frames the prior check flagged. The summary is made again.
fn smooth_takes_beyond_prior(
    inputs: &Inputs,
    recording: &MarkerRecording,
    frame_options: &ReconstructorOptions,
    output: &mut ReconstructionOutput,
) -> Result<(), SolveError> {
    let mut frame = frame_options.clone();
    frame.filter.motion = Some(frame.filter.motion_for(Temporal::Smoother));
    frame.temporal = Temporal::Filter;
    let smoother = Reconstructor::new(inputs.clone(), frame)?;
    let frames = &mut output.reconstruction.frames;
    for take in takes(&recording.time) {
        if !frames[take.clone()].iter().any(|f| f.beyond_prior) {
            continue;
        }
        let part = recording.frames_in(take.clone());
        let smoothed = crate::temporal::smooth_recording(&smoother, &part)
            .map_err(|e| shift_frame(e, take.start))?;
        for (i, s) in take.clone().zip(smoothed.reconstruction.frames) {
            if s.flagged {
                continue;
            }
            let out = &mut frames[i];
            copy_posture(&mut out.posture, &s.posture);
            copy_strain(&mut out.strain, &s.strain);
            out.coefficients.copy_from_slice(&s.coefficients);
            out.objective = s.objective;
            out.error = s.error;
            out.normalized_loss = s.normalized_loss;
            out.smoothed = true;
        }
        if let (Some(all), Some(part)) = (&mut output.covariance, smoothed.covariance) {
            for (i, c) in take.zip(part) {
                if c.len() == all[i].len() {
                    all[i] = c;
                }
            }
        }
    }
    output.reconstruction.solver = format!(
        "{} (takes beyond the prior: {}+smoother)",
        output.reconstruction.solver, output.reconstruction.solver
    );
    let valid: Vec<usize> = recording
        .frames
        .iter()
        .map(MarkerFrame::valid_count)
        .collect();
    output.summary = Summary::of(&output.reconstruction, &valid, recording.truth.as_deref());
    Ok(())
}

/// An error of frame `i` of a part of a recording, as frame `start + i` of the whole.
fn shift_frame(e: SolveError, start: usize) -> SolveError {
    match e {
        SolveError::Frame { frame, source } => SolveError::Frame {
            frame: frame + start,
            source,
        },
        SolveError::NoValidMarkers { frame } => SolveError::NoValidMarkers {
            frame: frame + start,
        },
        other => other,
    }
}

impl Reconstructor {
    /// Reconstructs every frame of `recording` (checked first) with forks of this
    /// reconstructor (it is left as it is), in order or in parallel as `options` and the
    /// solver allow.
    ///
    /// Cold solvers (`nn`, and `lm`, `lm-full`, `fb` without warm start) treat every frame
    /// on its own, so frames run in parallel (rayon), each thread with its own
    /// [`fork`](Reconstructor::fork) of the reconstructor. Warm solvers start each frame from
    /// the previous frame's answer, and `nn+lm` fills occluded markers from it, so the
    /// sequence order matters: by default they run in order on one thread (as a live stream
    /// would), or, with [`RecordingOptions::chunk`] `= k > 0`, in parallel chunks of `k`
    /// frames, each chunk starting afresh (cold, occlusions filled from the rest posture) and
    /// warm inside. The answer then depends on `k` only at chunk starts, never on the number
    /// of threads.
    ///
    /// # Errors
    /// [`SolveError::RecordingMismatch`], [`SolveError::Frame`], and solver errors naming
    /// the frame.
    pub fn reconstruct_recording(
        &self,
        recording: &MarkerRecording,
        options: &RecordingOptions,
    ) -> Result<ReconstructionOutput, SolveError> {
        self.reconstruct_recording_with_progress(recording, options, &|_| {})
    }

    /// [`reconstruct_recording`](Self::reconstruct_recording), calling `progress(k)` as
    /// each `k` more frames are done.
    ///
    /// # Errors
    /// As [`reconstruct_recording`](Self::reconstruct_recording).
    pub fn reconstruct_recording_with_progress(
        &self,
        recording: &MarkerRecording,
        options: &RecordingOptions,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<ReconstructionOutput, SolveError> {
        let arm = self.arm();
        check_recording(arm, recording)?;
        let t = recording.len();
        let (n, p) = (arm.elements(), self.parameters());
        let want_uncertainty = self.wants_uncertainty();
        let uncertainty_len = match self.solver() {
            SolverKind::LmFull => crate::FullLm::variable_layout(arm).len(),
            _ => p * p,
        };
        let uncertainty_len = if want_uncertainty { uncertainty_len } else { 0 };
        let mut frames: Vec<ReconstructedFrame> = (0..t).map(|_| blank_frame(n, p)).collect();
        // per frame, the covariance (basis solvers) or the variances (lm-full)
        let mut uncertainty: Vec<Vec<f64>> =
            (0..t).map(|_| vec![f64::NAN; uncertainty_len]).collect();
        let solve = |r: &mut Reconstructor,
                     i: usize,
                     frame: &MarkerFrame,
                     out: &mut ReconstructedFrame,
                     cov: &mut [f64]| {
            let result = r
                .reconstruct_at(frame, recording.time[i])
                .map_err(|e| at_frame(e, i))?;
            write_frame(result, out, cov);
            progress(1);
            Ok::<(), SolveError>(())
        };
        let inputs = &recording.frames;
        // the threads share the setup (a reconstructor itself is not shared)
        let setup = self.setup();
        if !options.parallel || (self.sequential() && options.chunk == 0) {
            let mut r = self.fork();
            for (i, ((out, cov), frame)) in frames
                .iter_mut()
                .zip(uncertainty.iter_mut())
                .zip(inputs)
                .enumerate()
            {
                solve(&mut r, i, frame, out, cov)?;
            }
        } else if self.sequential() {
            let k = options.chunk;
            frames
                .par_chunks_mut(k)
                .zip(uncertainty.par_chunks_mut(k))
                .zip(inputs.par_chunks(k))
                .enumerate()
                .try_for_each(|(c, ((outs, covs), ins))| {
                    let mut r = Reconstructor::fork_of(setup);
                    for (i, ((out, cov), frame)) in
                        outs.iter_mut().zip(covs.iter_mut()).zip(ins).enumerate()
                    {
                        solve(&mut r, c * k + i, frame, out, cov)?;
                    }
                    Ok::<(), SolveError>(())
                })?;
        } else {
            frames
                .par_iter_mut()
                .zip(uncertainty.par_iter_mut())
                .zip(inputs.par_iter())
                .enumerate()
                .try_for_each_init(
                    || Reconstructor::fork_of(setup),
                    |r, (i, ((out, cov), frame))| solve(r, i, frame, out, cov),
                )?;
        }
        if self.solver() == SolverKind::NnLm {
            // the refinement takes its few steps by design: reaching them is no cap to report
            for f in &mut frames {
                f.converged = !f.flagged;
            }
        }
        let reconstruction = Reconstruction {
            arm: arm.clone(),
            time: recording.time.clone(),
            frames,
            solver: match self.options().temporal {
                Temporal::None => self.solver().name().to_string(),
                temporal => format!("{}+{temporal}", self.solver().name()),
            },
        };
        let valid: Vec<usize> = recording
            .frames
            .iter()
            .map(MarkerFrame::valid_count)
            .collect();
        let summary = Summary::of(&reconstruction, &valid, recording.truth.as_deref());
        let (covariance, variance) = match (want_uncertainty, self.solver()) {
            (false, _) => (None, None),
            (true, SolverKind::LmFull) => (None, Some(uncertainty)),
            (true, _) => (Some(uncertainty), None),
        };
        let mut output = ReconstructionOutput {
            reconstruction,
            summary,
            covariance,
            variance,
        };
        let options_of_frames = self.options();
        if options.smooth_beyond_prior
            && self.solver() == SolverKind::NnMap
            && options_of_frames.temporal == Temporal::None
            && options_of_frames.filter.process.is_some()
            && output.summary.beyond_prior > 0
        {
            smooth_takes_beyond_prior(
                &self.setup().inputs(),
                recording,
                options_of_frames,
                &mut output,
            )?;
        }
        Ok(output)
    }
}

/// A frame not solved yet, on the grid of `n` elements with `p` coefficients: the straight
/// rod, zero coefficients, NaN objective and errors.
pub(crate) fn blank_frame(n: usize, p: usize) -> ReconstructedFrame {
    ReconstructedFrame {
        beyond_prior: false,
        smoothed: false,
        posture: Posture::new(n),
        strain: Strain::straight(n),
        coefficients: vec![0.0; p],
        objective: f64::NAN,
        error: f64::NAN,
        normalized_loss: f64::NAN,
        latency_s: 0.0,
        iterations: 0,
        converged: false,
        rejected: Vec::new(),
        flagged: false,
    }
}

/// A reconstructor's result as a frame of a reconstruction file (buffers of its sizes),
/// with its covariance (basis solvers) or strain variances (`lm-full`) into
/// `uncertainty` when that has room for them (it stays NaN where the solver has none).
pub(crate) fn write_frame(
    result: &FrameResult,
    out: &mut ReconstructedFrame,
    uncertainty: &mut [f64],
) {
    copy_posture(&mut out.posture, &result.posture);
    copy_strain(&mut out.strain, &result.strain);
    out.coefficients.copy_from_slice(&result.coefficients);
    out.objective = result.terms.value;
    out.error = result.terms.error();
    out.normalized_loss = result.terms.normalized_loss();
    out.latency_s = result.latency.as_secs_f64();
    out.iterations = result.iterations;
    out.converged = result.converged && !result.flagged();
    out.rejected.clear();
    out.rejected.extend(
        result
            .markers
            .iter()
            .map(|s| *s == crate::MarkerStatus::Rejected),
    );
    out.flagged = result.flagged();
    out.beyond_prior = result.beyond_prior;
    let source = result.covariance().or(result.strain_variance());
    if let Some(v) = source
        && v.len() == uncertainty.len()
    {
        uncertainty.copy_from_slice(v);
    }
}
