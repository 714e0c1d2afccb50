//! Tracking across frames: a causal Kalman filter in coefficient space ([`KalmanFilter`])
//! whose measurement is each frame's MAP refinement, and the fixed-interval
//! Rauch–Tung–Striebel smoother ([`RtsSmoother`]) for recordings.
//!
//! The filter runs inside the [`Reconstructor`](crate::Reconstructor) (option
//! [`Temporal::Filter`](crate::Temporal::Filter) with the `nn+map` solver): per frame it
//! predicts the coefficients from the frames before, the MAP refinement uses that
//! prediction as its prior, and the refined posterior `N(ĉ, H⁻¹)` updates the state. A frame
//! whose markers are all occluded is served by the prediction; occluded markers of the
//! network's input are filled from the predicted posture; a gap in the time stamps widens
//! the prediction. A time stamp before the last one starts a new track (the next take of a
//! recording made of several, a stream restarted): the filter starts again from the prior,
//! and the smoother does not link the tracks. The smoother needs the whole recording
//! ([`reconstruct`](crate::reconstruct) with [`Temporal::Smoother`](crate::Temporal::Smoother)).

mod kalman;
mod smoother;

pub use kalman::KalmanFilter;
pub use smoother::{Gaussian, RtsSmoother};

use crate::error::SolveError;
use crate::estimation::{CoefficientPrior, FilterOptions};
use fastrod_core::dense as cholesky;

/// Small dense row-major products.
pub(crate) mod dense {
    /// `out = A·B` (`A` is `n × k`, `B` is `k × m`).
    pub(crate) fn mat_mul(a: &[f64], b: &[f64], n: usize, k: usize, m: usize, out: &mut [f64]) {
        for i in 0..n {
            let row = &mut out[i * m..(i + 1) * m];
            row.fill(0.0);
            for l in 0..k {
                let x = a[i * k + l];
                if x == 0.0 {
                    continue;
                }
                for (o, y) in row.iter_mut().zip(&b[l * m..(l + 1) * m]) {
                    *o += x * y;
                }
            }
        }
    }

    /// `out = A·Bᵀ` (`A` is `n × k`, `B` is `m × k`).
    pub(crate) fn mat_mul_transposed(
        a: &[f64],
        b: &[f64],
        n: usize,
        k: usize,
        m: usize,
        out: &mut [f64],
    ) {
        for i in 0..n {
            let ai = &a[i * k..(i + 1) * k];
            for j in 0..m {
                out[i * m + j] = ai
                    .iter()
                    .zip(&b[j * k..(j + 1) * k])
                    .map(|(x, y)| x * y)
                    .sum();
            }
        }
    }
}

/// The filter as a reconstructor uses it: the Kalman filter, the frame clock, and the
/// prior of each frame's refinement (`x⁻_c` and `(P⁻_cc)⁻¹`).
#[derive(Clone, Debug)]
pub(crate) struct FrameFilter {
    kalman: KalmanFilter,
    frame_interval: f64,
    last_time: Option<f64>,
    saved_last_time: Option<f64>,
    prior_covariance: Vec<f64>,
    prior_precision: Vec<f64>,
    factor: Vec<f64>,
    column: Vec<f64>,
    covariance: Vec<f64>,
}

impl FrameFilter {
    pub(crate) fn new(
        options: &FilterOptions,
        motion: crate::MotionModel,
        prior: &CoefficientPrior,
    ) -> Result<FrameFilter, SolveError> {
        options.validate()?;
        let process = options.process.as_ref().ok_or(SolveError::MissingInput {
            solver: "the temporal filter",
            needs: "the process noise of the coefficients (FilterOptions::process): a model whose basis was reduced by this fastrod stores it (re-run `fastrod reduce` on the dataset, then `sample` and `train`), or give it",
        })?;
        let kalman = KalmanFilter::new(motion, process, options.process_scale, prior)?;
        let p = prior.parameters();
        Ok(FrameFilter {
            kalman,
            frame_interval: options.frame_interval.unwrap_or(process.frame_interval()),
            last_time: None,
            saved_last_time: None,
            prior_covariance: vec![0.0; p * p],
            prior_precision: vec![0.0; p * p],
            factor: vec![0.0; p * p],
            column: vec![0.0; p],
            covariance: vec![0.0; p * p],
        })
    }

    pub(crate) fn reset(&mut self) {
        self.kalman.reset();
        self.last_time = None;
    }

    /// Saves the state after the last update and the clock (allocation-free).
    pub(crate) fn save(&mut self) {
        self.kalman.save();
        self.saved_last_time = self.last_time;
    }

    /// Restores them from [`save`](Self::save): the next frame predicts from there again.
    pub(crate) fn restore(&mut self) {
        self.kalman.restore();
        self.last_time = self.saved_last_time;
    }

    pub(crate) fn kalman(&self) -> &KalmanFilter {
        &self.kalman
    }

    /// Predicts to `time` (`None`: one frame interval on) and prepares the refinement's
    /// prior. A `time` before the last one starts a new track: the prediction is the prior.
    pub(crate) fn predict(&mut self, time: Option<f64>) {
        if let (Some(t), Some(last)) = (time, self.last_time)
            && t < last
        {
            // the clock went back: another take, not a motion of −Δt
            self.kalman.reset();
        }
        let dt = match (time, self.last_time) {
            (Some(t), Some(last)) => t - last,
            _ => self.frame_interval,
        };
        self.last_time = Some(match (time, self.last_time) {
            (Some(t), _) => t,
            (None, Some(last)) => last + self.frame_interval,
            (None, None) => 0.0,
        });
        self.kalman.predict(dt);
        let p = self.kalman.parameters();
        let _ = self
            .kalman
            .predicted_coefficients(&mut self.prior_covariance);
        self.factor.copy_from_slice(&self.prior_covariance);
        if cholesky::factor_in_place(&mut self.factor, p).is_ok() {
            cholesky::inverse_into(&self.factor, p, &mut self.column, &mut self.prior_precision);
        }
    }

    /// The prior of this frame's refinement: `x⁻_c`, `(P⁻_cc)⁻¹` and `P⁻_cc`.
    pub(crate) fn coefficient_prior(&self) -> (&[f64], &[f64], &[f64]) {
        let p = self.kalman.parameters();
        (
            &self.kalman.predicted_state()[..p],
            &self.prior_precision,
            &self.prior_covariance,
        )
    }

    /// The update with the frame's posterior `N(ĉ, P̂)`.
    pub(crate) fn update(&mut self, coefficients: &[f64], covariance: &[f64]) {
        if self
            .kalman
            .update_coefficients(coefficients, covariance)
            .is_err()
        {
            self.kalman.skip_update();
        }
        self.kalman
            .coefficient_covariance_into(&mut self.covariance);
    }

    /// No measurement: the prediction.
    pub(crate) fn skip_update(&mut self) {
        self.kalman.skip_update();
        self.kalman
            .coefficient_covariance_into(&mut self.covariance);
    }

    /// The coefficients after the last update.
    pub(crate) fn coefficients(&self) -> &[f64] {
        self.kalman.coefficients()
    }

    /// Their covariance.
    pub(crate) fn coefficient_covariance(&self) -> &[f64] {
        &self.covariance
    }
}

/// The smoother over a recording: the filter of `reconstructor` forward over every frame in
/// order (each frame's prediction and update recorded), the Rauch–Tung–Striebel pass
/// backward, and every frame's posture, strains and `J` from its smoothed coefficients.
pub(crate) fn smooth_recording(
    reconstructor: &crate::Reconstructor,
    recording: &fastrod_io::MarkerRecording,
) -> Result<crate::ReconstructionOutput, SolveError> {
    use crate::pipeline::{blank_frame, write_frame};
    use fastrod_core::{MarkerFrame, Workspace, integrate_into};

    let arm = reconstructor.arm().clone();
    crate::check_recording(&arm, recording)?;
    let (n, p) = (arm.elements(), reconstructor.parameters());
    let want_covariance = reconstructor.wants_uncertainty();
    let t = recording.len();
    let mut frames: Vec<_> = (0..t).map(|_| blank_frame(n, p)).collect();
    let mut smoother = RtsSmoother::new();
    let mut r = reconstructor.fork();
    let mut scratch = vec![];
    for (i, (frame, out)) in recording.frames.iter().zip(frames.iter_mut()).enumerate() {
        let result = r
            .reconstruct_at(frame, recording.time[i])
            .map_err(|e| crate::reconstructor::at_frame(e, i))?;
        write_frame(result, out, &mut scratch);
        let filter = r.filter().ok_or(SolveError::InvalidOption {
            option: "ReconstructorOptions::temporal",
            value: "smoother".into(),
            expected: "the smoother runs on the temporal filter of nn+map",
        })?;
        smoother.record(filter);
    }
    let filter = r.filter().expect("checked on every frame");
    let smoothed = smoother.smooth(filter)?;
    let basis = reconstructor.basis().expect("nn+map has a basis");
    let (map, objective) = (basis.map(), basis.objective());
    let mut ws = Workspace::new(&arm);
    let ns = filter.state_len();
    let mut covariance = want_covariance.then(|| vec![vec![f64::NAN; p * p]; t]);
    for (i, ((state, cov), out)) in smoothed.iter().zip(frames.iter_mut()).enumerate() {
        if out.flagged {
            continue;
        }
        out.coefficients.copy_from_slice(&state[..p]);
        out.smoothed = true;
        let frame: &MarkerFrame = &recording.frames[i];
        let terms = objective.value_coefficients(&arm, map, &out.coefficients, frame, &mut ws);
        crate::lm::copy_strain(&mut out.strain, &ws.strain);
        integrate_into(&arm, &out.strain, &mut out.posture);
        out.objective = terms.value;
        out.error = terms.error();
        out.normalized_loss = terms.normalized_loss();
        if let Some(c) = &mut covariance {
            for a in 0..p {
                c[i][a * p..(a + 1) * p].copy_from_slice(&cov[a * ns..a * ns + p]);
            }
        }
    }
    let reconstruction = fastrod_io::Reconstruction {
        arm: arm.clone(),
        time: recording.time.clone(),
        frames,
        solver: format!("{}+smoother", reconstructor.solver().name()),
    };
    let valid: Vec<usize> = recording
        .frames
        .iter()
        .map(MarkerFrame::valid_count)
        .collect();
    let summary = crate::Summary::of(&reconstruction, &valid, recording.truth.as_deref());
    Ok(crate::ReconstructionOutput {
        reconstruction,
        summary,
        covariance,
        variance: None,
    })
}
