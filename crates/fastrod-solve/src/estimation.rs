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
    /// Trust the prior everywhere. `false` (the default): an answer whose squared
    /// Mahalanobis distance from the static prior exceeds the `χ²_p` quantile of tail
    /// [`PRIOR_TAIL`] (a posture the prior gives odds of 1 in 100,000 of lying that far) is
    /// a posture the prior does not describe, and the frame is solved again by `nn+lm`
    /// (flagged [`beyond_prior`](crate::FrameResult::beyond_prior); docs/estimation.md,
    /// "Where the prior does not hold"). Without the temporal filter only: the filter's
    /// prior is its own prediction. `true`: always the MAP answer.
    pub trust_prior: bool,
}

/// The tail probability of the prior check ([`MapOptions::trust_prior`]): measured on the
/// octopus demo, 5 of its 12,142 in-sample frames and 743 of the 859 frames of its reaches
/// outside `W` lie beyond it (none of the BR2 demo's).
pub const PRIOR_TAIL: f64 = 1e-5;

/// The upper quantile `x` of `χ²_p` with `P(χ²_p > x) = tail`, by bisection on the
/// regularised upper incomplete gamma function `Q(p/2, x/2)` (series and continued
/// fraction, Press et al., *Numerical Recipes*, 3rd ed., §6.2).
#[must_use]
pub fn chi_square_quantile(p: usize, tail: f64) -> f64 {
    let a = 0.5 * p as f64;
    let mut hi = 2.0 * p as f64 + 10.0;
    while gamma_q(a, 0.5 * hi) > tail {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if gamma_q(a, 0.5 * mid) > tail {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The regularised upper incomplete gamma function `Q(a, x) = Γ(a, x)/Γ(a)`: its series for
/// `x < a + 1`, the continued fraction (modified Lentz) otherwise (Press, Teukolsky,
/// Vetterling & Flannery, *Numerical Recipes*, 3rd ed., §6.2). Why by hand: one function
/// of a few lines, where a statistics crate would be a dependency for it alone.
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        // P(a, x) = e^{−x} x^a / Γ(a) · Σ x^n / (a (a+1) … (a+n))
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        1.0 - front * sum
    } else {
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        front * h
    }
}

/// `ln Γ(a)` for `a > 0` (Lanczos' approximation with `g = 7`, nine coefficients, relative
/// error below 1e-15; Press et al., §6.1).
fn ln_gamma(a: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        // reflection: Γ(a)Γ(1 − a) = π / sin(πa)
        let pi = core::f64::consts::PI;
        return (pi / (pi * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let mut x = G[0];
    for (i, g) in G.iter().enumerate().skip(1) {
        x += g / (a + i as f64);
    }
    let t = a + 7.5;
    0.5 * (2.0 * core::f64::consts::PI).ln() + (a + 0.5) * t.ln() - t + x.ln()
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

    /// The χ² quantiles against exact values (R's `qchisq(1 − tail, p)`), and `ln Γ` at
    /// points where `Γ` is known.
    #[test]
    fn chi_square_quantiles_match_the_tables() {
        for (p, q3, q5) in [
            (1, 10.828, 19.511),
            (5, 20.515, 30.856),
            (9, 27.877, 39.341),
            (13, 34.528, 46.912),
            (24, 51.179, 65.581),
            (50, 86.661, 104.542),
        ] {
            let (a, b) = (chi_square_quantile(p, 1e-3), chi_square_quantile(p, 1e-5));
            assert!((a - q3).abs() < 2e-3, "p = {p}: {a} vs {q3}");
            assert!((b - q5).abs() < 2e-3, "p = {p}: {b} vs {q5}");
        }
        assert!((ln_gamma(5.0) - 24.0_f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - core::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
        assert!((ln_gamma(12.5) - 18.734_347_511_936_445).abs() < 1e-12);
    }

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
