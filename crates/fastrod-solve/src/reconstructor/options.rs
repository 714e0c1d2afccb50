//! What a [`Reconstructor`](crate::Reconstructor) is built from: the solver, its settings,
//! and the inputs (an arm, a basis, a network).

use std::str::FromStr;
use std::sync::Arc;

use fastrod_core::{Arm, InitialGuess, MarkerNoise};

use crate::error::{SolveError, check_option};
use crate::estimation::{CoefficientPrior, FilterOptions, MapOptions, Temporal};
use crate::fb::{FbOptions, fb_names};
use crate::lm::{Basis, LmOptions, lm_names};

/// Which solver reconstructs the frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SolverKind {
    /// The network alone (needs a network); frames with an occluded marker are flagged.
    Nn,
    /// The network, refined by 1–3 Levenberg–Marquardt steps in its basis (needs a
    /// network); serves frames with occluded markers.
    NnLm,
    /// The network, refined by 1–3 Gauss–Newton steps to the MAP estimate under the stated
    /// marker noise and the coefficient prior ([`MapOptions`]; needs a network and the
    /// prior); serves frames with occluded markers, and the temporal filter.
    NnMap,
    /// Levenberg–Marquardt in a basis (a network's or a basis of its own), warm-started
    /// from the previous frame (cold: from the basis offset, `c = 0`).
    Lm,
    /// Levenberg–Marquardt on the full strain field (needs only the arm).
    LmFull,
    /// The forward–backward baseline of the prior work (needs only the arm).
    Fb,
}

impl SolverKind {
    /// All solvers, in the order of their names' listing.
    pub const ALL: [SolverKind; 6] = [
        SolverKind::Nn,
        SolverKind::NnLm,
        SolverKind::NnMap,
        SolverKind::Lm,
        SolverKind::LmFull,
        SolverKind::Fb,
    ];

    /// The name: `nn`, `nn+lm`, `nn+map`, `lm`, `lm-full`, `fb`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Nn => "nn",
            SolverKind::NnLm => "nn+lm",
            SolverKind::NnMap => "nn+map",
            SolverKind::Lm => "lm",
            SolverKind::LmFull => "lm-full",
            SolverKind::Fb => "fb",
        }
    }

    /// Whether it needs a network (an [`InitialGuess`]).
    #[must_use]
    pub fn needs_model(self) -> bool {
        matches!(self, SolverKind::Nn | SolverKind::NnLm | SolverKind::NnMap)
    }

    /// Whether it needs a basis (a network's or a basis of its own).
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
            SolverKind::NnLm | SolverKind::NnMap => true,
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
            .ok_or_else(|| {
                format!("unknown solver `{s}`: use nn, nn+lm, nn+map, lm, lm-full or fb")
            })
    }
}

/// Settings of a [`Reconstructor`](crate::Reconstructor). Build them from
/// [`Default`] (the best solver the inputs allow, the refinement of
/// [`LmOptions::refinement`], warm start) with the `with_*` methods:
///
/// ```
/// use fastrod_solve::{ReconstructorOptions, SolverKind};
///
/// let options = ReconstructorOptions::default()
///     .with_solver(SolverKind::NnLm)
///     .with_refine_steps(3)
///     .with_huber(Some(0.02))
///     .with_covariance(true);
/// assert_eq!(options.refine.max_iterations, 3);
/// assert!(options.validate().is_ok());
/// ```
///
/// New settings arrive as new fields with defaults that keep today's behaviour (the
/// struct is `#[non_exhaustive]`: it cannot be written as a literal outside this crate).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct ReconstructorOptions {
    /// The solver; `None`: the best the inputs allow ([`Inputs::best_solver`]: `nn+lm` with
    /// a network — `nn+map` when [`map`](Self::map) has a prior, as a model trained by this
    /// fastrod gives it, or a temporal model is set —, `lm` with a basis, `lm-full` with an
    /// arm alone). (default: `None`)
    pub solver: Option<SolverKind>,
    /// Levenberg–Marquardt settings of `lm` and `lm-full`. (default: [`LmOptions::default`])
    pub lm: LmOptions,
    /// The refinement of `nn+lm`. (default: [`LmOptions::refinement`]: at most 2 steps)
    pub refine: LmOptions,
    /// The forward–backward baseline's settings. (default: [`FbOptions::default`])
    pub fb: FbOptions,
    /// Start `lm`, `lm-full` and `fb` from the previous frame's answer (unless the cold
    /// start fits the new frame better). `nn+lm` always fills occluded markers from the
    /// previous answer. (default: `true`)
    pub warm_start: bool,
    /// The weight `η` of the marker mismatch in `J = U + η/2·Φ`. (default: `None`, the
    /// arm's `reconstruction.eta`)
    pub eta: Option<f64>,
    /// The MAP refinement's noise and prior (`nn+map`). (default: [`MapOptions::default`]:
    /// both from the model)
    pub map: MapOptions,
    /// Tracking across frames: [`Temporal::Filter`] needs `nn+map`;
    /// [`Temporal::Smoother`] only runs over a recording ([`reconstruct`](crate::reconstruct)),
    /// a reconstructor of a stream refuses it. (default: [`Temporal::None`])
    pub temporal: Temporal,
    /// The filter's settings. (default: [`FilterOptions::default`])
    pub filter: FilterOptions,
    /// The outlier test: after the fit, a marker whose misfit lies beyond a multiple of the
    /// noise level is rejected and the frame solved again without it. `None` turns it
    /// off. (default: [`OutlierTest::default`], on)
    pub outliers: Option<OutlierTest>,
}

/// The outlier test of a frame (docs/conventions.md §4): a marker is rejected when its
/// misfit after the fit,
///
/// ```text
/// Φ_m = |x(s_m) − x_m|²/L² + ‖R(s_m) − R_m‖²_F/8,
/// ```
///
/// exceeds `k²` times the misfit that the markers' noise alone gives on average,
///
/// ```text
/// E[Φ_m] = 3σ_p² + ¾σ_a²
/// ```
///
/// (position noise `σ_p·L` per coordinate, rotation noise `σ_a` per rotation-vector
/// component: `‖I − Exp(ξ)‖²_F = 4(1 − cos|ξ|) ≈ 2|ξ|²`), i.e. when its residual
/// `√Φ_m` lies beyond `k` noise levels. The worst such marker is rejected and the frame
/// solved again from the same start without it, until none is left, at most
/// `⌊(N_valid − 1)/2⌋` markers per frame (a minority: with 3 markers one, with 8 three);
/// frames with fewer than 3 valid markers are not tested (two markers cannot tell which
/// of them is wrong), nor are the frames of the network alone (`nn`), which fits nothing. Rejected markers are reported per frame
/// ([`MarkerStatus::Rejected`](crate::MarkerStatus::Rejected)).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct OutlierTest {
    /// `k`: the residual, in noise levels, beyond which a marker is rejected.
    /// (default: `5`)
    pub threshold: f64,
    /// The markers' noise level. (default: [`MarkerNoise::REFERENCE`], 0.02·L and
    /// 0.02 rad, the training noise of the built-in pipeline)
    pub noise: MarkerNoise,
}

impl Default for OutlierTest {
    fn default() -> OutlierTest {
        OutlierTest {
            threshold: 5.0,
            noise: MarkerNoise::REFERENCE,
        }
    }
}

impl OutlierTest {
    /// The test with `k = threshold` and the noise level `noise`.
    #[must_use]
    pub fn new(threshold: f64, noise: MarkerNoise) -> OutlierTest {
        OutlierTest { threshold, noise }
    }

    /// The misfit the noise alone gives on average, `3σ_p² + ¾σ_a²`.
    #[must_use]
    pub fn expected_misfit(&self) -> f64 {
        3.0 * self.noise.position * self.noise.position + 0.75 * self.noise.angle * self.noise.angle
    }

    /// The misfit above which a marker is rejected, `k²·E[Φ_m]`.
    #[must_use]
    pub fn limit(&self) -> f64 {
        self.threshold * self.threshold * self.expected_misfit()
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`].
    pub fn validate(&self) -> Result<(), SolveError> {
        check_option(
            self.threshold.is_finite() && self.threshold > 0.0,
            "OutlierTest::threshold",
            self.threshold,
            "a positive number of noise levels, e.g. 5",
        )?;
        check_option(
            self.noise.is_valid() && self.expected_misfit() > 0.0,
            "OutlierTest::noise",
            self.noise.position,
            "a positive marker noise level (position as a fraction of L, angle in rad)",
        )
    }
}

impl Default for ReconstructorOptions {
    fn default() -> ReconstructorOptions {
        ReconstructorOptions {
            solver: None,
            lm: LmOptions::default(),
            refine: LmOptions::refinement(),
            fb: FbOptions::default(),
            warm_start: true,
            eta: None,
            map: MapOptions::default(),
            temporal: Temporal::None,
            filter: FilterOptions::default(),
            outliers: Some(OutlierTest::default()),
        }
    }
}

impl ReconstructorOptions {
    /// The defaults with `solver`.
    #[must_use]
    pub fn new(solver: SolverKind) -> ReconstructorOptions {
        ReconstructorOptions::default().with_solver(solver)
    }

    /// With `solver`.
    #[must_use]
    pub fn with_solver(mut self, solver: SolverKind) -> ReconstructorOptions {
        self.solver = Some(solver);
        self
    }

    /// With at most `steps` Levenberg–Marquardt steps after the network (`nn+lm`).
    #[must_use]
    pub fn with_refine_steps(mut self, steps: u32) -> ReconstructorOptions {
        self.refine.max_iterations = steps;
        self
    }

    /// With (`true`) or without warm start.
    #[must_use]
    pub fn with_warm_start(mut self, warm_start: bool) -> ReconstructorOptions {
        self.warm_start = warm_start;
        self
    }

    /// With the Huber threshold `δ` on each marker's misfit `√Φ_m` ([`LmOptions::huber`])
    /// for `lm`, `lm-full` and the refinement; `None` for plain least squares.
    #[must_use]
    pub fn with_huber(mut self, delta: Option<f64>) -> ReconstructorOptions {
        self.lm.huber = delta;
        self.refine.huber = delta;
        self
    }

    /// With (`true`) or without the posterior uncertainty of every frame
    /// ([`LmOptions::covariance`]): the coefficients' covariance and information matrix of
    /// the solvers in a basis, the strains' variances of `lm-full`.
    #[must_use]
    pub fn with_covariance(mut self, covariance: bool) -> ReconstructorOptions {
        self.lm.covariance = covariance;
        self.refine.covariance = covariance;
        self
    }

    /// With the marker weight `η` (`None`: the arm's).
    #[must_use]
    pub fn with_eta(mut self, eta: Option<f64>) -> ReconstructorOptions {
        self.eta = eta;
        self
    }

    /// With the Levenberg–Marquardt settings of `lm` and `lm-full`.
    #[must_use]
    pub fn with_lm(mut self, lm: LmOptions) -> ReconstructorOptions {
        self.lm = lm;
        self
    }

    /// With the refinement settings of `nn+lm`.
    #[must_use]
    pub fn with_refine(mut self, refine: LmOptions) -> ReconstructorOptions {
        self.refine = refine;
        self
    }

    /// With the stated marker noise of the MAP refinement (`None`: the model's).
    #[must_use]
    pub fn with_noise(mut self, noise: Option<fastrod_core::MarkerNoise>) -> ReconstructorOptions {
        self.map.noise = noise;
        self
    }

    /// With the MAP refinement's coefficient prior (`None`: the model's).
    #[must_use]
    pub fn with_prior(mut self, prior: Option<Arc<CoefficientPrior>>) -> ReconstructorOptions {
        self.map.prior = prior;
        self
    }

    /// [`MapOptions::trust_prior`](crate::MapOptions::trust_prior): keep the MAP answer
    /// also beyond the prior's threshold (`true`), or solve such frames by `nn+lm` (`false`,
    /// the default).
    #[must_use]
    pub fn with_trust_prior(mut self, trust: bool) -> ReconstructorOptions {
        self.map.trust_prior = trust;
        self
    }

    /// With tracking across frames.
    #[must_use]
    pub fn with_temporal(mut self, temporal: Temporal) -> ReconstructorOptions {
        self.temporal = temporal;
        self
    }

    /// With the filter's settings.
    #[must_use]
    pub fn with_filter(mut self, filter: FilterOptions) -> ReconstructorOptions {
        self.filter = filter;
        self
    }

    /// With the forward–backward settings.
    #[must_use]
    pub fn with_fb(mut self, fb: FbOptions) -> ReconstructorOptions {
        self.fb = fb;
        self
    }

    /// With the outlier test `test` (`None`: off).
    #[must_use]
    pub fn with_outliers(mut self, test: Option<OutlierTest>) -> ReconstructorOptions {
        self.outliers = test;
        self
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] naming the setting (`ReconstructorOptions::lm.tolerance`,
    /// …).
    pub fn validate(&self) -> Result<(), SolveError> {
        self.lm
            .validate_named(&lm_names!("ReconstructorOptions::lm."))?;
        self.refine
            .validate_named(&lm_names!("ReconstructorOptions::refine."))?;
        self.fb
            .validate_named(&fb_names!("ReconstructorOptions::fb."))?;
        self.filter.validate()?;
        if let Some(noise) = &self.map.noise {
            crate::estimation::check_noise(noise)?;
        }
        if let Some(t) = &self.outliers {
            t.validate()?;
        }
        if let Some(eta) = self.eta {
            check_option(
                eta.is_finite() && eta > 0.0,
                "ReconstructorOptions::eta",
                eta,
                "a positive weight of the marker mismatch, e.g. 1e4 (leave it out for the arm's)",
            )?;
        }
        Ok(())
    }
}

/// What a reconstruction uses besides the frames: the arm, and (as the solver needs) a
/// basis and a network. Cheap to clone (the basis and the network are shared).
#[derive(Clone)]
pub struct Inputs {
    /// The arm.
    pub arm: Arm,
    /// A basis for `lm` (the network's is used when absent).
    pub basis: Option<Basis>,
    /// A network (or another source of starting coefficients) for `nn` and `nn+lm`.
    pub guess: Option<Arc<dyn InitialGuess>>,
}

impl std::fmt::Debug for Inputs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Inputs")
            .field("arm", &self.arm.name())
            .field("basis", &self.basis.as_ref().map(Basis::parameters))
            .field("guess", &self.guess.as_ref().map(|g| g.arm().name()))
            .finish()
    }
}

impl Inputs {
    /// A network on its own arm (its basis serves `lm`; `lm-full` and `fb` use its arm).
    #[must_use]
    pub fn with_guess(guess: Arc<dyn InitialGuess>) -> Inputs {
        Inputs {
            arm: guess.arm().clone(),
            basis: None,
            guess: Some(guess),
        }
    }

    /// A basis on its arm (`lm`; `lm-full` and `fb` use its arm).
    #[must_use]
    pub fn with_basis(basis: Basis) -> Inputs {
        Inputs {
            arm: basis.arm().clone(),
            basis: Some(basis),
            guess: None,
        }
    }

    /// An arm alone (`lm-full`, `fb`).
    #[must_use]
    pub fn with_arm(arm: Arm) -> Inputs {
        Inputs {
            arm,
            basis: None,
            guess: None,
        }
    }

    /// Whether these inputs serve `solver` (a network for `nn` and `nn+lm`, a basis or a
    /// network for `lm`).
    #[must_use]
    pub fn allows(&self, solver: SolverKind) -> bool {
        (!solver.needs_model() || self.guess.is_some())
            && (!solver.needs_basis() || self.guess.is_some() || self.basis.is_some())
    }

    /// The solver of choice for these inputs: `nn+lm` with a network, `lm` with a basis,
    /// `lm-full` with an arm alone.
    #[must_use]
    pub fn best_solver(&self) -> SolverKind {
        if self.guess.is_some() {
            SolverKind::NnLm
        } else if self.basis.is_some() {
            SolverKind::Lm
        } else {
            SolverKind::LmFull
        }
    }
}
