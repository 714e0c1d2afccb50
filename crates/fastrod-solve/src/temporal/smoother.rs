//! The fixed-interval Rauch–Tung–Striebel smoother over a filtered recording.

use crate::error::SolveError;
use crate::temporal::dense::{mat_mul, mat_mul_transposed};
use crate::temporal::kalman::KalmanFilter;
use fastrod_core::dense as cholesky;

/// The filter's prediction and update of one frame, as the smoother needs them.
#[derive(Clone, Debug, PartialEq)]
struct Step {
    /// `Δt` of the prediction into this frame.
    interval: f64,
    /// Whether the prediction into this frame was the prior (a new track).
    starts_track: bool,
    predicted_state: Vec<f64>,
    predicted_covariance: Vec<f64>,
    state: Vec<f64>,
    covariance: Vec<f64>,
}

/// A Gaussian as its mean and its covariance (row-major `n × n`).
pub type Gaussian = (Vec<f64>, Vec<f64>);

/// The Rauch–Tung–Striebel smoother (Rauch, Tung & Striebel 1965; Särkkä, *Bayesian
/// Filtering and Smoothing*, §8.2): after the filter has run forward over a recording,
/// recording each frame's prediction `(x⁻_k, P⁻_k)` and update `(x_k, P_k)`
/// ([`record`](Self::record)), one backward pass gives every frame the estimate from the
/// whole recording:
/// ```text
/// C_k   = P_k F_{k+1}ᵀ (P⁻_{k+1})⁻¹
/// xˢ_k  = x_k + C_k (xˢ_{k+1} − x⁻_{k+1})
/// Pˢ_k  = P_k + C_k (Pˢ_{k+1} − P⁻_{k+1}) C_kᵀ,        xˢ_T = x_T, Pˢ_T = P_T
/// ```
/// With the filter's measurements linearised at the filtered estimates, this is the
/// extended RTS smoother. A frame whose prediction was the prior (the filter was
/// [`reset`](KalmanFilter::reset): a new track, such as the next take of a recording made of
/// several) ends the track before it: `xˢ_k = x_k`, `Pˢ_k = P_k` for the frame before, and
/// no gain links the two tracks.
#[derive(Clone, Debug, Default)]
pub struct RtsSmoother {
    steps: Vec<Step>,
}

impl RtsSmoother {
    /// An empty smoother.
    #[must_use]
    pub fn new() -> RtsSmoother {
        RtsSmoother::default()
    }

    /// Records the filter's last prediction and update (call once per frame, after the
    /// update or [`KalmanFilter::skip_update`]).
    pub fn record(&mut self, filter: &KalmanFilter) {
        self.steps.push(Step {
            interval: filter.last_interval(),
            starts_track: filter.started_track(),
            predicted_state: filter.predicted_state().to_vec(),
            predicted_covariance: filter.predicted_covariance().to_vec(),
            state: filter.state().to_vec(),
            covariance: filter.covariance().to_vec(),
        });
    }

    /// Frames recorded.
    #[must_use]
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether no frame was recorded.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// The smoothed states and covariances ([`Gaussian`]s) of every recorded frame (in
    /// order), with the filter's transition model.
    ///
    /// # Errors
    /// [`SolveError::InvalidPrior`] when a predicted covariance is not positive definite.
    pub fn smooth(&self, filter: &KalmanFilter) -> Result<Vec<Gaussian>, SolveError> {
        let Some(last) = self.steps.last() else {
            return Ok(Vec::new());
        };
        let n = last.state.len();
        let t = self.steps.len();
        let mut out = vec![(Vec::new(), Vec::new()); t];
        out[t - 1] = (last.state.clone(), last.covariance.clone());
        let mut factor = vec![0.0; n * n];
        let mut fp = vec![0.0; n * n];
        let mut gain = vec![0.0; n * n];
        let mut col = vec![0.0; n];
        let mut diff = vec![0.0; n * n];
        let mut tmp = vec![0.0; n * n];
        for k in (0..t - 1).rev() {
            let (now, next) = (&self.steps[k], &self.steps[k + 1]);
            if next.starts_track {
                // the last frame of a track: its filtered estimate is its smoothed one
                out[k] = (now.state.clone(), now.covariance.clone());
                continue;
            }
            let f = filter.transition(next.interval);
            // Cᵀ = (P⁻_{k+1})⁻¹ F P_k
            // a prior without variance in some direction (a basis function the dataset
            // never moved) leaves P⁻ singular there, and P_k with it: a jitter relative to
            // its largest variance makes the gain vanish in that direction instead
            let scale = (0..n)
                .map(|i| next.predicted_covariance[i * n + i])
                .fold(0.0, f64::max)
                .max(f64::MIN_POSITIVE);
            let mut factored = Err(cholesky::NotPositiveDefinite {
                pivot: 0,
                value: f64::NAN,
            });
            for jitter in [0.0, 1e-12, 1e-9, 1e-6] {
                factor.copy_from_slice(&next.predicted_covariance);
                for i in 0..n {
                    factor[i * n + i] += jitter * scale;
                }
                factored = cholesky::factor_in_place(&mut factor, n);
                if factored.is_ok() {
                    break;
                }
            }
            factored.map_err(|e| SolveError::InvalidPrior {
                problem: format!(
                    "the smoother: the predicted covariance of frame {} is not positive definite (pivot {} = {:e})",
                    k + 1,
                    e.pivot,
                    e.value
                ),
            })?;
            mat_mul(&f, &now.covariance, n, n, n, &mut fp);
            for j in 0..n {
                for i in 0..n {
                    col[i] = fp[i * n + j];
                }
                cholesky::solve_in_place(&factor, n, &mut col);
                // column j of Cᵀ = row j of C
                gain[j * n..(j + 1) * n].copy_from_slice(&col);
            }
            let (xs_next, ps_next) = (&out[k + 1].0, &out[k + 1].1);
            let mut xs = now.state.clone();
            for i in 0..n {
                xs[i] += (0..n)
                    .map(|j| gain[i * n + j] * (xs_next[j] - next.predicted_state[j]))
                    .sum::<f64>();
            }
            for ((d, a), b) in diff.iter_mut().zip(ps_next).zip(&next.predicted_covariance) {
                *d = a - b;
            }
            mat_mul(&gain, &diff, n, n, n, &mut tmp);
            let mut ps = vec![0.0; n * n];
            mat_mul_transposed(&tmp, &gain, n, n, n, &mut ps);
            for (s, p) in ps.iter_mut().zip(&now.covariance) {
                *s += p;
            }
            out[k] = (xs, ps);
        }
        Ok(out)
    }
}
