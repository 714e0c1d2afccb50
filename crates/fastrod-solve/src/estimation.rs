//! What the statistical estimators know about the arm and the markers: the Gaussian prior
//! of the basis coefficients, the stated marker noise, and the process noise of the
//! coefficients' motion from frame to frame (all estimated from the training data and
//! stored with a model), and the settings of the MAP refinement and of the temporal filter.

use std::sync::Arc;

use fastrod_core::MarkerNoise;

use crate::error::SolveError;
use fastrod_core::dense as cholesky;

/// The Gaussian prior of the basis coefficients, `c ~ N(μ, Σ)`: the distribution the
/// training set was drawn from (the dataset's own coefficients, diagonal or full), with its
/// precision `Λ = Σ⁻¹` computed once.
#[derive(Clone, Debug, PartialEq)]
pub struct CoefficientPrior {
    mean: Vec<f64>,
    covariance: Vec<f64>,
    precision: Vec<f64>,
    /// The lower Cholesky factor `L` of `Λ = L·Lᵀ` (its rows are the prior's residual rows:
    /// `r = Lᵀ(c − μ)`, `½|r|² = ½(c − μ)ᵀΛ(c − μ)`).
    precision_factor: Vec<f64>,
}

impl CoefficientPrior {
    /// The prior `N(mean, covariance)` (`covariance` row-major `p × p`, symmetric positive
    /// definite).
    ///
    /// # Errors
    /// [`SolveError::InvalidPrior`] when the sizes differ, a value is not finite, or the
    /// covariance is not symmetric positive definite.
    pub fn new(mean: Vec<f64>, covariance: Vec<f64>) -> Result<CoefficientPrior, SolveError> {
        let p = mean.len();
        let bad = |problem: String| SolveError::InvalidPrior { problem };
        if p == 0 {
            return Err(bad("it has no coefficients".into()));
        }
        if covariance.len() != p * p {
            return Err(bad(format!(
                "the mean has {p} coefficients but the covariance {} entries (expected {})",
                covariance.len(),
                p * p
            )));
        }
        if mean.iter().chain(&covariance).any(|v| !v.is_finite()) {
            return Err(bad("its mean or covariance holds NaN or infinity".into()));
        }
        for i in 0..p {
            for j in 0..i {
                let (a, b) = (covariance[i * p + j], covariance[j * p + i]);
                if (a - b).abs() > 1e-9 * (a.abs() + b.abs()).max(f64::MIN_POSITIVE) {
                    return Err(bad(format!(
                        "its covariance is not symmetric (entry ({i}, {j}) = {a}, ({j}, {i}) = {b})"
                    )));
                }
            }
        }
        let mut factor = covariance.clone();
        cholesky::factor_in_place(&mut factor, p).map_err(|e| {
            bad(format!(
                "its covariance is not positive definite (pivot {} = {:e}); drop the basis functions without variance (fewer components)",
                e.pivot, e.value
            ))
        })?;
        let mut precision = vec![0.0; p * p];
        let mut column = vec![0.0; p];
        cholesky::inverse_into(&factor, p, &mut column, &mut precision);
        let mut precision_factor = precision.clone();
        cholesky::factor_in_place(&mut precision_factor, p).map_err(|e| {
            bad(format!(
                "its covariance is too ill-conditioned to invert (pivot {} of the precision = {:e})",
                e.pivot, e.value
            ))
        })?;
        for i in 0..p {
            for j in i + 1..p {
                precision_factor[i * p + j] = 0.0;
            }
        }
        Ok(CoefficientPrior {
            mean,
            covariance,
            precision,
            precision_factor,
        })
    }

    /// The prior with independent coefficients, `N(mean, diag(variance))`.
    ///
    /// # Errors
    /// As [`new`](Self::new) (a variance that is not positive).
    pub fn diagonal(mean: Vec<f64>, variance: &[f64]) -> Result<CoefficientPrior, SolveError> {
        let p = variance.len();
        let mut covariance = vec![0.0; p * p];
        for (j, v) in variance.iter().enumerate() {
            covariance[j * p + j] = *v;
        }
        CoefficientPrior::new(mean, covariance)
    }

    /// Number of coefficients `p`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.mean.len()
    }

    /// The mean `μ`.
    #[must_use]
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The covariance `Σ` (row-major `p × p`).
    #[must_use]
    pub fn covariance(&self) -> &[f64] {
        &self.covariance
    }

    /// The precision `Λ = Σ⁻¹` (row-major `p × p`).
    #[must_use]
    pub fn precision(&self) -> &[f64] {
        &self.precision
    }

    /// The lower Cholesky factor `L` of the precision, `Λ = L·Lᵀ` (row-major, zero above
    /// the diagonal).
    #[must_use]
    pub fn precision_factor(&self) -> &[f64] {
        &self.precision_factor
    }

    /// `½(c − μ)ᵀΛ(c − μ)`, the negative log-density up to a constant.
    ///
    /// # Panics
    /// If `c` has another length.
    #[must_use]
    pub fn energy(&self, c: &[f64]) -> f64 {
        quadratic(&self.precision, &self.mean, c)
    }
}

/// `½(c − μ)ᵀA(c − μ)`.
pub(crate) fn quadratic(a: &[f64], mu: &[f64], c: &[f64]) -> f64 {
    let p = mu.len();
    assert_eq!(c.len(), p, "expected {p} coefficients");
    let mut v = 0.0;
    for i in 0..p {
        let di = c[i] - mu[i];
        let row = &a[i * p..(i + 1) * p];
        let s: f64 = row
            .iter()
            .zip(c.iter().zip(mu))
            .map(|(a, (c, m))| a * (c - m))
            .sum();
        v += di * s;
    }
    0.5 * v
}

/// Checks a stated marker noise for estimation: both levels finite and positive (a
/// likelihood needs a spread; exact markers are a limit, not a setting).
///
/// # Errors
/// [`SolveError::InvalidOption`] naming the level.
pub fn check_noise(noise: &MarkerNoise) -> Result<(), SolveError> {
    crate::error::check_option(
        noise.position.is_finite() && noise.position > 0.0,
        "MapOptions::noise.position (σ_p)",
        noise.position,
        "the markers' position noise as a positive fraction of L per coordinate, e.g. 0.02; a small value (1e-4) for near-exact markers",
    )?;
    crate::error::check_option(
        noise.angle.is_finite() && noise.angle > 0.0,
        "MapOptions::noise.angle (σ_a)",
        noise.angle,
        "the markers' orientation noise as a positive angle in rad per rotation-vector component, e.g. 0.02",
    )
}

/// Settings of the MAP refinement (`nn+map`). Its iteration settings are those of the
/// refinement ([`ReconstructorOptions::refine`](crate::ReconstructorOptions::refine)).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapOptions {
    /// The stated marker noise: position `σ_p` (fraction of L, per coordinate) and angle
    /// `σ_a` (rad, per rotation-vector component). `None`: the noise stored with the model
    /// (its training set's). (default: `None`)
    pub noise: Option<MarkerNoise>,
    /// The coefficient prior. `None`: the one stored with the model (its training set's
    /// Gaussian). (default: `None`)
    pub prior: Option<Arc<CoefficientPrior>>,
}

/// How the coefficients move between frames (the process model of the filter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MotionModel {
    /// `c_k = c_{k−1} + w`, `w ~ N(0, Q_rw·Δt)`: the coefficients wander.
    RandomWalk,
    /// `c_k = c_{k−1} + Δt·ċ_{k−1} + …`, white-noise acceleration of spectral density
    /// `Q_a` (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and
    /// Navigation*, §6.2): the coefficients move on, at the rate they had.
    ConstantVelocity,
}

impl MotionModel {
    /// `random-walk` or `constant-velocity`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            MotionModel::RandomWalk => "random-walk",
            MotionModel::ConstantVelocity => "constant-velocity",
        }
    }
}

impl std::str::FromStr for MotionModel {
    type Err = String;

    fn from_str(s: &str) -> Result<MotionModel, String> {
        match s {
            "random-walk" | "rw" => Ok(MotionModel::RandomWalk),
            "constant-velocity" | "cv" => Ok(MotionModel::ConstantVelocity),
            _ => Err(format!(
                "unknown motion model `{s}`: use random-walk or constant-velocity"
            )),
        }
    }
}

impl std::fmt::Display for MotionModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The process noise of the coefficients, estimated from the frame-to-frame changes of a
/// dataset's coefficients within each of its runs (frames `Δt` apart):
/// ```text
/// Q_rw = Cov(c_{k+1} − c_k) / Δt                          (random walk, per second)
/// Q_a  = 3·Cov(c_{k+1} − 2c_k + c_{k−1}) / (2·Δt³)        (white-noise acceleration density)
/// ```
/// (for a white-noise acceleration of density `Q_a` the second difference has covariance
/// `⅔·Q_a·Δt³`).
#[derive(Clone, Debug, PartialEq)]
pub struct ProcessNoise {
    random_walk: Vec<f64>,
    acceleration: Vec<f64>,
    frame_interval: f64,
}

impl ProcessNoise {
    /// The process noise from its two matrices (row-major `p × p`, symmetric positive
    /// semi-definite) and the frame interval `Δt` of the dataset they come from \[s\].
    ///
    /// # Errors
    /// [`SolveError::InvalidPrior`] when sizes differ, values are not finite, a diagonal
    /// entry is negative, or `Δt` is not positive.
    pub fn new(
        random_walk: Vec<f64>,
        acceleration: Vec<f64>,
        frame_interval: f64,
    ) -> Result<ProcessNoise, SolveError> {
        let bad = |problem: String| SolveError::InvalidPrior {
            problem: format!("the process noise: {problem}"),
        };
        let p = (random_walk.len() as f64).sqrt() as usize;
        if p == 0 || p * p != random_walk.len() || acceleration.len() != random_walk.len() {
            return Err(bad(format!(
                "its matrices have {} and {} entries; both must be p × p",
                random_walk.len(),
                acceleration.len()
            )));
        }
        if random_walk
            .iter()
            .chain(&acceleration)
            .any(|v| !v.is_finite())
        {
            return Err(bad("it holds NaN or infinity".into()));
        }
        if (0..p).any(|j| random_walk[j * p + j] < 0.0 || acceleration[j * p + j] < 0.0) {
            return Err(bad("a variance is negative".into()));
        }
        if !(frame_interval.is_finite() && frame_interval > 0.0) {
            return Err(bad(format!(
                "its frame interval {frame_interval} s is not positive"
            )));
        }
        Ok(ProcessNoise {
            random_walk,
            acceleration,
            frame_interval,
        })
    }

    /// Number of coefficients `p`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        (self.random_walk.len() as f64).sqrt() as usize
    }

    /// `Q_rw` per second (row-major `p × p`).
    #[must_use]
    pub fn random_walk(&self) -> &[f64] {
        &self.random_walk
    }

    /// `Q_a`, the white-noise acceleration density (row-major `p × p`, per s³).
    #[must_use]
    pub fn acceleration(&self) -> &[f64] {
        &self.acceleration
    }

    /// The frame interval `Δt` of the dataset the noise was estimated on \[s\].
    #[must_use]
    pub fn frame_interval(&self) -> f64 {
        self.frame_interval
    }
}

/// Whether and how frames are tracked over time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Temporal {
    /// Every frame on its own. (default)
    #[default]
    None,
    /// A causal Kalman filter in coefficient space ([`FilterOptions`]): each frame's MAP
    /// refinement uses the prediction from the frames before it as its prior.
    Filter,
    /// The filter followed by a fixed-interval Rauch–Tung–Striebel smoother: every frame
    /// uses the whole recording. Only for recordings; a stream cannot be smoothed.
    Smoother,
}

impl Temporal {
    /// `none`, `filter` or `smoother`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Temporal::None => "none",
            Temporal::Filter => "filter",
            Temporal::Smoother => "smoother",
        }
    }
}

impl std::str::FromStr for Temporal {
    type Err = String;

    fn from_str(s: &str) -> Result<Temporal, String> {
        match s {
            "none" => Ok(Temporal::None),
            "filter" => Ok(Temporal::Filter),
            "smoother" => Ok(Temporal::Smoother),
            _ => Err(format!(
                "unknown temporal model `{s}`: use none, filter or smoother"
            )),
        }
    }
}

impl std::fmt::Display for Temporal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Settings of the temporal filter (and of the smoother that runs it forward).
#[derive(Clone, Debug, PartialEq)]
pub struct FilterOptions {
    /// The process model. `None`: [`MotionModel::RandomWalk`] for the filter,
    /// [`MotionModel::ConstantVelocity`] for the smoother (measured on held-out BR2
    /// schedules at 2 % noise: the random walk filters 7 % better, the constant velocity
    /// smooths 15 % better). (default: `None`)
    pub motion: Option<MotionModel>,
    /// The process noise. `None`: the one stored with the model (from its dataset's
    /// frame-to-frame changes). (default: `None`)
    pub process: Option<Arc<ProcessNoise>>,
    /// A factor on the process noise (above 1 the filter follows faster motion than the
    /// dataset's, below 1 it smooths more). (default: `1`)
    pub process_scale: f64,
    /// The time between frames that come without a time stamp
    /// ([`Reconstructor::reconstruct`](crate::Reconstructor::reconstruct)) \[s\]. `None`:
    /// the frame interval of the dataset the process noise comes from. (default: `None`)
    pub frame_interval: Option<f64>,
}

impl Default for FilterOptions {
    fn default() -> FilterOptions {
        FilterOptions {
            motion: None,
            process: None,
            process_scale: 1.0,
            frame_interval: None,
        }
    }
}

impl FilterOptions {
    /// The motion model for `temporal` (see [`motion`](Self::motion)).
    #[must_use]
    pub fn motion_for(&self, temporal: Temporal) -> MotionModel {
        self.motion.unwrap_or(match temporal {
            Temporal::Smoother => MotionModel::ConstantVelocity,
            _ => MotionModel::RandomWalk,
        })
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] naming the setting.
    pub fn validate(&self) -> Result<(), SolveError> {
        crate::error::check_option(
            self.process_scale.is_finite() && self.process_scale > 0.0,
            "FilterOptions::process_scale",
            self.process_scale,
            "a positive factor on the process noise, e.g. 1",
        )?;
        if let Some(dt) = self.frame_interval {
            crate::error::check_option(
                dt.is_finite() && dt > 0.0,
                "FilterOptions::frame_interval",
                dt,
                "a positive time between frames in s, e.g. 0.01 for 100 Hz",
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prior_inverts_its_covariance() {
        let cov = vec![4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0];
        let prior = CoefficientPrior::new(vec![1.0, -1.0, 0.5], cov.clone()).unwrap();
        let lam = prior.precision();
        for i in 0..3 {
            for j in 0..3 {
                let e: f64 = (0..3).map(|k| cov[i * 3 + k] * lam[k * 3 + j]).sum();
                assert!((e - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        // Λ = L·Lᵀ
        let l = prior.precision_factor();
        for i in 0..3 {
            for j in 0..3 {
                let e: f64 = (0..3).map(|k| l[i * 3 + k] * l[j * 3 + k]).sum();
                assert!((e - lam[i * 3 + j]).abs() < 1e-12);
            }
        }
        assert_eq!(prior.energy(prior.mean()), 0.0);
        let c = [2.0, -1.0, 0.5];
        assert!((prior.energy(&c) - 0.5 * lam[0]).abs() < 1e-12);
    }

    #[test]
    fn bad_priors_and_noise_are_refused() {
        let e = CoefficientPrior::new(vec![0.0; 2], vec![1.0, 2.0, 2.0, 1.0]).unwrap_err();
        assert!(e.to_string().contains("positive definite"), "{e}");
        let e = CoefficientPrior::new(vec![0.0; 2], vec![1.0, 0.0, 0.5, 1.0]).unwrap_err();
        assert!(e.to_string().contains("symmetric"), "{e}");
        let e = CoefficientPrior::diagonal(vec![f64::NAN], &[1.0]).unwrap_err();
        assert!(e.to_string().contains("NaN"), "{e}");
        for (p, a) in [
            (0.0, 0.02),
            (-0.01, 0.02),
            (f64::NAN, 0.02),
            (0.02, 0.0),
            (0.02, f64::INFINITY),
        ] {
            let e = check_noise(&MarkerNoise {
                position: p,
                angle: a,
            })
            .unwrap_err();
            let s = e.to_string();
            assert!(s.contains("MapOptions::noise"), "{s}");
        }
        assert!(check_noise(&MarkerNoise::REFERENCE).is_ok());
        let e = ProcessNoise::new(vec![1.0], vec![1.0], 0.0).unwrap_err();
        assert!(e.to_string().contains("frame interval"), "{e}");
    }
}
