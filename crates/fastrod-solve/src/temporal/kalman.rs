//! The Kalman filter in coefficient space.

use crate::error::SolveError;
use crate::estimation::{CoefficientPrior, MotionModel, ProcessNoise};
use crate::temporal::dense::{mat_mul, mat_mul_transposed};
use fastrod_core::dense as cholesky;

/// A Kalman filter on the basis coefficients `c` (random walk: state `x = c`) or on the
/// coefficients and their rates (constant velocity: `x = (c, ċ)`), with the process noise of
/// [`ProcessNoise`] (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking
/// and Navigation*, §5.2 and §6.2):
/// ```text
/// predict:  x⁻ = F x,  P⁻ = F P Fᵀ + Q(Δt)
///   random walk:        F = I,                  Q = Q_rw·Δt
///   constant velocity:  F = [I  Δt·I; 0  I],    Q = [Δt³/3·Q_a  Δt²/2·Q_a; Δt²/2·Q_a  Δt·Q_a]
/// ```
/// The measurement of a frame enters as the posterior of the coefficients it gives,
/// `c | frame ~ N(ĉ, P̂)` (the MAP refinement under the prior `N(x⁻_c, P⁻_cc)`, linearised:
/// an iterated extended Kalman filter, Bell & Cathey 1993), through the conditional of the
/// rest of the state on `c`:
/// ```text
/// K = P⁻_{·c}·(P⁻_cc)⁻¹,   x = x⁻ + K(ĉ − x⁻_c),   P = P⁻ − K(P⁻_cc − P̂)Kᵀ
/// ```
/// which for a linear measurement `z = G·c + v`, `v ~ N(0, R)`, with
/// `P̂ = (P⁻_cc⁻¹ + GᵀR⁻¹G)⁻¹`, `ĉ = P̂(P⁻_cc⁻¹x⁻_c + GᵀR⁻¹z)`, is exactly the textbook update
/// ([`update_linear`](Self::update_linear)). At the first frame (and after
/// [`reset`](Self::reset)) the state is the prior: `c ~ N(μ, Σ)` and, for the constant
/// velocity model, `ċ ~ N(0, Q_rw/Δt₀)` (the rates the dataset's frames show, `Δt₀` its frame
/// interval).
#[derive(Clone, Debug)]
pub struct KalmanFilter {
    p: usize,
    motion: MotionModel,
    q_rw: Vec<f64>,
    q_a: Vec<f64>,
    initial_state: Vec<f64>,
    initial_covariance: Vec<f64>,
    state: Vec<f64>,
    covariance: Vec<f64>,
    predicted_state: Vec<f64>,
    predicted_covariance: Vec<f64>,
    /// The first prediction after a reset keeps the prior (no time has passed).
    fresh: bool,
    /// `Δt` of the last prediction (0 for the first frame).
    last_interval: f64,
    /// Whether the last prediction kept the prior: the first frame of a track.
    started_track: bool,
    // the state saved by `save`
    saved_state: Vec<f64>,
    saved_covariance: Vec<f64>,
    saved_fresh: bool,
    saved_last_interval: f64,
    // scratch
    cc: Vec<f64>,
    gain: Vec<f64>,
    factor: Vec<f64>,
    column: Vec<f64>,
    work: Vec<f64>,
    work2: Vec<f64>,
}

impl KalmanFilter {
    /// A filter for the coefficients of `prior` with `process` noise (scaled by `scale`).
    ///
    /// # Errors
    /// [`SolveError::InvalidPrior`] when the prior and the process noise have different
    /// sizes, [`SolveError::InvalidOption`] for a scale that is not positive.
    pub fn new(
        motion: MotionModel,
        process: &ProcessNoise,
        scale: f64,
        prior: &CoefficientPrior,
    ) -> Result<KalmanFilter, SolveError> {
        crate::error::check_option(
            scale.is_finite() && scale > 0.0,
            "FilterOptions::process_scale",
            scale,
            "a positive factor on the process noise, e.g. 1",
        )?;
        let p = prior.parameters();
        if process.parameters() != p {
            return Err(SolveError::InvalidPrior {
                problem: format!(
                    "the process noise has {} coefficients but the prior {p}; use the statistics of one basis",
                    process.parameters()
                ),
            });
        }
        let q_rw: Vec<f64> = process.random_walk().iter().map(|v| v * scale).collect();
        let q_a: Vec<f64> = process.acceleration().iter().map(|v| v * scale).collect();
        let n = match motion {
            MotionModel::RandomWalk => p,
            MotionModel::ConstantVelocity => 2 * p,
        };
        let mut initial_state = vec![0.0; n];
        initial_state[..p].copy_from_slice(prior.mean());
        let mut initial_covariance = vec![0.0; n * n];
        for i in 0..p {
            for j in 0..p {
                initial_covariance[i * n + j] = prior.covariance()[i * p + j];
                if n > p {
                    initial_covariance[(p + i) * n + p + j] =
                        q_rw[i * p + j] / process.frame_interval();
                }
            }
        }
        Ok(KalmanFilter::from_parts(
            motion,
            q_rw,
            q_a,
            initial_state,
            initial_covariance,
        ))
    }

    /// A filter from its matrices: `Q_rw`, `Q_a` (`p × p`) and the initial state
    /// distribution (`n` and `n × n`, `n = p` or `2p` as the motion model says).
    ///
    /// # Panics
    /// If the sizes do not fit.
    #[must_use]
    pub fn from_parts(
        motion: MotionModel,
        q_rw: Vec<f64>,
        q_a: Vec<f64>,
        initial_state: Vec<f64>,
        initial_covariance: Vec<f64>,
    ) -> KalmanFilter {
        let p = (q_rw.len() as f64).sqrt() as usize;
        let n = match motion {
            MotionModel::RandomWalk => p,
            MotionModel::ConstantVelocity => 2 * p,
        };
        assert_eq!(q_rw.len(), p * p, "Q_rw is p × p");
        assert_eq!(q_a.len(), p * p, "Q_a is p × p");
        assert_eq!(initial_state.len(), n, "the initial state has n entries");
        assert_eq!(
            initial_covariance.len(),
            n * n,
            "the initial covariance is n × n"
        );
        KalmanFilter {
            p,
            motion,
            q_rw,
            q_a,
            state: initial_state.clone(),
            covariance: initial_covariance.clone(),
            saved_state: initial_state.clone(),
            saved_covariance: initial_covariance.clone(),
            saved_fresh: true,
            saved_last_interval: 0.0,
            predicted_state: initial_state.clone(),
            predicted_covariance: initial_covariance.clone(),
            initial_state,
            initial_covariance,
            fresh: true,
            last_interval: 0.0,
            started_track: false,
            cc: vec![0.0; p * p],
            gain: vec![0.0; n * p],
            factor: vec![0.0; p * p],
            column: vec![0.0; n.max(p)],
            work: vec![0.0; n * n],
            work2: vec![0.0; n * n],
        }
    }

    /// Coefficients `p`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.p
    }

    /// The state's length `n` (`p`, or `2p` with rates).
    #[must_use]
    pub fn state_len(&self) -> usize {
        self.state.len()
    }

    /// The motion model.
    #[must_use]
    pub fn motion(&self) -> MotionModel {
        self.motion
    }

    /// Saves the state after the last update (allocation-free), for
    /// [`restore`](Self::restore).
    pub(crate) fn save(&mut self) {
        self.saved_state.copy_from_slice(&self.state);
        self.saved_covariance.copy_from_slice(&self.covariance);
        self.saved_fresh = self.fresh;
        self.saved_last_interval = self.last_interval;
    }

    /// Back to the state of [`save`](Self::save): a frame solved again (the outlier
    /// test's second solve) predicts and updates from there, once.
    pub(crate) fn restore(&mut self) {
        self.state.copy_from_slice(&self.saved_state);
        self.covariance.copy_from_slice(&self.saved_covariance);
        self.fresh = self.saved_fresh;
        self.last_interval = self.saved_last_interval;
    }

    /// Back to the prior: the next [`predict`](Self::predict) keeps it.
    pub fn reset(&mut self) {
        self.state.copy_from_slice(&self.initial_state);
        self.covariance.copy_from_slice(&self.initial_covariance);
        self.fresh = true;
    }

    /// `F(Δt)` (row-major `n × n`).
    #[must_use]
    pub fn transition(&self, dt: f64) -> Vec<f64> {
        let n = self.state_len();
        let mut f = vec![0.0; n * n];
        for i in 0..n {
            f[i * n + i] = 1.0;
        }
        if self.motion == MotionModel::ConstantVelocity {
            for i in 0..self.p {
                f[i * n + self.p + i] = dt;
            }
        }
        f
    }

    /// `Q(Δt)` (row-major `n × n`).
    #[must_use]
    pub fn process_covariance(&self, dt: f64) -> Vec<f64> {
        let (n, p) = (self.state_len(), self.p);
        let mut q = vec![0.0; n * n];
        for i in 0..p {
            for j in 0..p {
                match self.motion {
                    MotionModel::RandomWalk => q[i * n + j] = self.q_rw[i * p + j] * dt,
                    MotionModel::ConstantVelocity => {
                        let a = self.q_a[i * p + j];
                        q[i * n + j] = a * dt * dt * dt / 3.0;
                        q[i * n + p + j] = a * dt * dt / 2.0;
                        q[(p + i) * n + j] = a * dt * dt / 2.0;
                        q[(p + i) * n + p + j] = a * dt;
                    }
                }
            }
        }
        q
    }

    /// The prediction `Δt` after the last update (the prior itself on the first frame
    /// after a reset). Allocation-free. A negative `Δt` counts as 0 (the reconstructor's
    /// filter, whose clock went back, resets instead: a new track).
    pub fn predict(&mut self, dt: f64) {
        let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
        self.started_track = self.fresh;
        if self.fresh {
            self.fresh = false;
            self.last_interval = 0.0;
            self.predicted_state.copy_from_slice(&self.state);
            self.predicted_covariance.copy_from_slice(&self.covariance);
            return;
        }
        self.last_interval = dt;
        let (n, p) = (self.state_len(), self.p);
        let (x, pc) = (&self.state, &self.covariance);
        let (xp, pp) = (&mut self.predicted_state, &mut self.predicted_covariance);
        match self.motion {
            MotionModel::RandomWalk => {
                xp.copy_from_slice(x);
                for ((o, v), q) in pp.iter_mut().zip(pc).zip(&self.q_rw) {
                    *o = v + q * dt;
                }
            }
            MotionModel::ConstantVelocity => {
                // F P Fᵀ by blocks: P = [A B; Bᵀ D]
                for i in 0..p {
                    xp[i] = x[i] + dt * x[p + i];
                    xp[p + i] = x[p + i];
                }
                let (dt2, dt3) = (dt * dt, dt * dt * dt);
                for i in 0..p {
                    for j in 0..p {
                        let a = pc[i * n + j];
                        let b = pc[i * n + p + j];
                        let bt = pc[(p + i) * n + j];
                        let d = pc[(p + i) * n + p + j];
                        let qa = self.q_a[i * p + j];
                        pp[i * n + j] = a + dt * (b + bt) + dt2 * d + qa * dt3 / 3.0;
                        pp[i * n + p + j] = b + dt * d + qa * dt2 / 2.0;
                        pp[(p + i) * n + j] = bt + dt * d + qa * dt2 / 2.0;
                        pp[(p + i) * n + p + j] = d + qa * dt;
                    }
                }
            }
        }
    }

    /// `Δt` of the last [`predict`](Self::predict) (0 when it kept the prior).
    #[must_use]
    pub fn last_interval(&self) -> f64 {
        self.last_interval
    }

    /// Whether the last [`predict`](Self::predict) kept the prior (the first frame after
    /// construction or a [`reset`](Self::reset)): the frame starts a track, which the
    /// smoother does not link to the frames before it.
    #[must_use]
    pub fn started_track(&self) -> bool {
        self.started_track
    }

    /// The predicted coefficients `x⁻_c` and their covariance `P⁻_cc` (into `cov`,
    /// `p × p`): the prior of the frame's refinement.
    pub fn predicted_coefficients(&self, cov: &mut [f64]) -> &[f64] {
        let (n, p) = (self.state_len(), self.p);
        for i in 0..p {
            cov[i * p..(i + 1) * p].copy_from_slice(&self.predicted_covariance[i * n..i * n + p]);
        }
        &self.predicted_state[..p]
    }

    /// The update with the posterior `N(ĉ, P̂)` of the coefficients that a frame gives
    /// (see the type's documentation). Allocation-free.
    ///
    /// # Errors
    /// [`SolveError::InvalidPrior`] when `P⁻_cc` is not positive definite.
    ///
    /// # Panics
    /// If the sizes differ.
    pub fn update_coefficients(
        &mut self,
        coefficients: &[f64],
        covariance: &[f64],
    ) -> Result<(), SolveError> {
        let (n, p) = (self.state_len(), self.p);
        assert_eq!(coefficients.len(), p, "expected {p} coefficients");
        assert_eq!(covariance.len(), p * p, "expected a p × p covariance");
        if n == p {
            self.state.copy_from_slice(coefficients);
            self.covariance.copy_from_slice(covariance);
            return Ok(());
        }
        // K = [I; K_v],  K_v = P⁻_vc (P⁻_cc)⁻¹  (rows of K_vᵀ solved against P⁻_cc)
        let pp = &self.predicted_covariance;
        for i in 0..p {
            self.factor[i * p..(i + 1) * p].copy_from_slice(&pp[i * n..i * n + p]);
        }
        cholesky::factor_in_place(&mut self.factor, p).map_err(|e| SolveError::InvalidPrior {
            problem: format!(
                "the filter's predicted covariance is not positive definite (pivot {} = {:e}); raise the process noise",
                e.pivot, e.value
            ),
        })?;
        // K_vᵀ = (P⁻_cc)⁻¹ P⁻_cv: column j of P⁻_cv is row j of P⁻_vc
        let kv = &mut self.gain; // p × p, K_v row-major
        for j in 0..p {
            let col = &mut self.column[..p];
            for i in 0..p {
                col[i] = pp[(p + j) * n + i];
            }
            cholesky::solve_in_place(&self.factor, p, col);
            kv[j * p..(j + 1) * p].copy_from_slice(col);
        }
        // state
        let (xp, x) = (&self.predicted_state, &mut self.state);
        x[..p].copy_from_slice(&coefficients[..p]);
        for i in 0..p {
            let s: f64 = (0..p)
                .map(|j| kv[i * p + j] * (coefficients[j] - xp[j]))
                .sum();
            x[p + i] = xp[p + i] + s;
        }
        // D = P⁻_cc − P̂ into work (p × p)
        let d = &mut self.work[..p * p];
        for i in 0..p {
            for j in 0..p {
                d[i * p + j] = pp[i * n + j] - covariance[i * p + j];
            }
        }
        let cov = &mut self.covariance;
        // P_cc = P̂;  P_vc = K_v·P̂;  P_vv = P⁻_vv − K_v·D·K_vᵀ
        let kvp = &mut self.work2[..p * p];
        mat_mul(kv, covariance, p, p, p, kvp);
        for i in 0..p {
            for j in 0..p {
                cov[i * n + j] = covariance[i * p + j];
                cov[(p + i) * n + j] = kvp[i * p + j];
                cov[i * n + p + j] = kvp[j * p + i];
            }
        }
        let kvd = &mut self.cc;
        mat_mul(kv, d, p, p, p, kvd);
        let kdk = &mut self.work2[..p * p];
        mat_mul_transposed(kvd, kv, p, p, p, kdk);
        for i in 0..p {
            for j in 0..p {
                cov[(p + i) * n + p + j] = pp[(p + i) * n + p + j] - kdk[i * p + j];
            }
        }
        Ok(())
    }

    /// The textbook update with a linear measurement `z = G·x + v`, `v ~ N(0, R)` (`G`
    /// row-major `k × n`, `R` `k × k`):
    /// `S = G P⁻ Gᵀ + R`, `K = P⁻ Gᵀ S⁻¹`, `x = x⁻ + K(z − G x⁻)`, `P = (I − KG) P⁻`.
    /// Allocates; for linear measurements and the checks of
    /// [`update_coefficients`](Self::update_coefficients).
    ///
    /// # Errors
    /// [`SolveError::InvalidPrior`] when `S` is not positive definite.
    ///
    /// # Panics
    /// If the sizes differ.
    pub fn update_linear(&mut self, z: &[f64], g: &[f64], r: &[f64]) -> Result<(), SolveError> {
        let n = self.state_len();
        let k = z.len();
        assert_eq!(g.len(), k * n, "G is k × n");
        assert_eq!(r.len(), k * k, "R is k × k");
        let pp = &self.predicted_covariance;
        // PGᵀ (n × k)
        let mut pgt = vec![0.0; n * k];
        mat_mul_transposed(pp, g, n, n, k, &mut pgt);
        let mut s = vec![0.0; k * k];
        mat_mul(g, &pgt, k, n, k, &mut s);
        for (a, b) in s.iter_mut().zip(r) {
            *a += b;
        }
        cholesky::factor_in_place(&mut s, k).map_err(|e| SolveError::InvalidPrior {
            problem: format!(
                "the innovation covariance is not positive definite (pivot {} = {:e})",
                e.pivot, e.value
            ),
        })?;
        // Kᵀ = S⁻¹ (PGᵀ)ᵀ, column by column
        let mut gain = vec![0.0; n * k];
        let mut col = vec![0.0; k];
        for i in 0..n {
            col.copy_from_slice(&pgt[i * k..(i + 1) * k]);
            cholesky::solve_in_place(&s, k, &mut col);
            gain[i * k..(i + 1) * k].copy_from_slice(&col);
        }
        let mut innovation = z.to_vec();
        for (a, innov) in innovation.iter_mut().enumerate() {
            *innov -= (0..n)
                .map(|j| g[a * n + j] * self.predicted_state[j])
                .sum::<f64>();
        }
        for i in 0..n {
            self.state[i] = self.predicted_state[i]
                + (0..k).map(|a| gain[i * k + a] * innovation[a]).sum::<f64>();
        }
        // P = P⁻ − K (P Gᵀ)ᵀ
        for i in 0..n {
            for j in 0..n {
                self.covariance[i * n + j] = pp[i * n + j]
                    - (0..k)
                        .map(|a| gain[i * k + a] * pgt[j * k + a])
                        .sum::<f64>();
            }
        }
        Ok(())
    }

    /// No measurement (every marker occluded, or a dropped frame): the posterior is the
    /// prediction.
    pub fn skip_update(&mut self) {
        self.state.copy_from_slice(&self.predicted_state);
        self.covariance.copy_from_slice(&self.predicted_covariance);
    }

    /// The state after the last update (`n`).
    #[must_use]
    pub fn state(&self) -> &[f64] {
        &self.state
    }

    /// Its covariance (`n × n`).
    #[must_use]
    pub fn covariance(&self) -> &[f64] {
        &self.covariance
    }

    /// The last prediction (`n`).
    #[must_use]
    pub fn predicted_state(&self) -> &[f64] {
        &self.predicted_state
    }

    /// Its covariance (`n × n`).
    #[must_use]
    pub fn predicted_covariance(&self) -> &[f64] {
        &self.predicted_covariance
    }

    /// The coefficients of the state after the last update (`p`).
    #[must_use]
    pub fn coefficients(&self) -> &[f64] {
        &self.state[..self.p]
    }

    /// Their covariance `P_cc` into `out` (`p × p`).
    pub fn coefficient_covariance_into(&self, out: &mut [f64]) {
        let (n, p) = (self.state_len(), self.p);
        for i in 0..p {
            out[i * p..(i + 1) * p].copy_from_slice(&self.covariance[i * n..i * n + p]);
        }
    }
}
