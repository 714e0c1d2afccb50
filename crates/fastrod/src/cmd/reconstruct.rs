//! `fastrod reconstruct`: a marker recording → a reconstruction, with the solver of
//! choice (`nn`, `nn+lm`, `lm`, `lm-full`, `fb`).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, bail};
use fastrod_core::{Arm, MarkerNoise};
use fastrod_io::npz::NpzOut;
use fastrod_io::tolerance::Precision;
use fastrod_io::{MarkerMap, MarkerRecording, MocapRecording};
use fastrod_learn::{Model, StrainBasis};
use fastrod_solve::{
    Basis, FbOptions, FilterOptions, FullLm, Inputs, LmOptions, MotionModel, OutlierTest,
    ReconstructOptions, ReconstructorOptions, RecordingOptions, SolverKind, Temporal,
    reconstruct_with_progress,
};

/// Where the solvers' model, basis and arm come from (`nn` and `nn+lm` need a model,
/// `lm` a basis or a model, `lm-full` and `fb` only an arm).
#[derive(clap::Args, Clone, Debug)]
pub struct InputArgs {
    /// A trained model (from `fastrod train`): its network, basis and arm.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// A PCA basis file (from `fastrod reduce`) for `lm`, when there is no model.
    #[arg(long)]
    pub basis: Option<PathBuf>,
    /// The arm (a preset or an arm file) for `lm-full` and `fb`; default: the model's,
    /// the basis', or the one the recording names.
    #[arg(long)]
    pub arm: Option<String>,
}

/// The stated marker noise of `--noise-position`/`--noise-angle` (`None`: neither given, the
/// model's; one given alone takes the other from the model), checked.
pub fn stated_noise(
    position: Option<f64>,
    angle: Option<f64>,
    model: Option<&Model>,
) -> anyhow::Result<Option<MarkerNoise>> {
    let stored = model.map(Model::noise);
    let noise = match (position, angle, stored) {
        (None, None, _) => return Ok(None),
        (Some(p), Some(a), _) => MarkerNoise {
            position: p,
            angle: a,
        },
        (Some(p), None, Some(s)) => MarkerNoise {
            position: p,
            angle: s.angle,
        },
        (None, Some(a), Some(s)) => MarkerNoise {
            position: s.position,
            angle: a,
        },
        _ => bail!(
            "give both --noise-position and --noise-angle (there is no model to take the other from)"
        ),
    };
    fastrod_solve::check_noise(&noise)
        .map_err(|e| anyhow::anyhow!("--noise-position / --noise-angle: {e}"))?;
    Ok(Some(noise))
}

/// Settings of the solvers.
#[derive(clap::Args, Clone, Debug)]
pub struct SolverArgs {
    /// Levenberg–Marquardt (`lm`, `lm-full`): cap on trial steps.
    #[arg(long, default_value_t = LmOptions::default().max_iterations)]
    pub lm_iterations: u32,
    /// Levenberg–Marquardt: stop when a step lowers J by less than this fraction.
    #[arg(long, default_value_t = LmOptions::default().tolerance)]
    pub lm_tolerance: f64,
    /// Levenberg–Marquardt: stop when the scaled gradient is below this times √J.
    #[arg(long, default_value_t = LmOptions::default().gradient_tolerance)]
    pub lm_gradient_tolerance: f64,
    /// Levenberg–Marquardt: stop when the step is below this relative to the estimate.
    #[arg(long, default_value_t = LmOptions::default().step_tolerance)]
    pub lm_step_tolerance: f64,
    /// Levenberg–Marquardt: initial damping λ of (H + λ·diag H)·δ = −g.
    #[arg(long, default_value_t = LmOptions::default().damping)]
    pub lm_damping: f64,
    /// `nn+lm`: refinement steps after the network (1–3 is the intent).
    #[arg(long, default_value_t = LmOptions::refinement().max_iterations)]
    pub refine_iterations: u32,
    /// `nn+lm`: stop refining when a step lowers J by less than this fraction.
    #[arg(long, default_value_t = LmOptions::refinement().tolerance)]
    pub refine_tolerance: f64,
    /// Huber threshold on a marker's misfit √Φ_m (e.g. 0.02): robust marker weights for
    /// `lm`, `lm-full` and the refinement. Default: plain least squares.
    #[arg(long)]
    pub huber: Option<f64>,
    /// FB: normalised gradient step (guaranteed stable below 2).
    #[arg(long, default_value_t = FbOptions::default().step)]
    pub fb_step: f64,
    /// FB: stop when the relative change of J falls below this (the prior work's 1e-5).
    #[arg(long, default_value_t = FbOptions::default().tolerance)]
    pub fb_tolerance: f64,
    /// FB: iteration cap.
    #[arg(long, default_value_t = FbOptions::default().max_iterations)]
    pub fb_iterations: u32,
    /// FB: make the base strain a variable too (the prior work holds it fixed).
    #[arg(long)]
    pub fb_free_base: bool,
    /// `nn+map`, the filter and the outlier test: the stated marker position noise σ_p as
    /// a fraction of L (default: the model's training noise).
    #[arg(long)]
    pub noise_position: Option<f64>,
    /// `nn+map`, the filter and the outlier test: the stated marker orientation noise σ_a
    /// in rad (default: the model's training noise).
    #[arg(long)]
    pub noise_angle: Option<f64>,
    /// `nn+map` without the filter: always keep the MAP answer. By default a frame whose
    /// MAP answer lies beyond the prior's χ²_p quantile of tail 1e-5 (a posture outside
    /// the training motions) is solved by nn+lm instead (`fastrod reconstruct`: its take is
    /// served by the smoother, see `--frame-by-frame`) and counted in the summary
    /// (docs/estimation.md, "Where the prior does not hold").
    #[arg(long)]
    pub trust_prior: bool,
    /// The filter's motion model: random-walk or constant-velocity (default: random-walk
    /// for the filter, constant-velocity for the smoother).
    #[arg(long)]
    pub motion: Option<MotionModel>,
    /// A factor on the filter's process noise (from the model's dataset): above 1 it
    /// follows faster motion, below 1 it smooths more.
    #[arg(long, default_value_t = 1.0)]
    pub process_scale: f64,
    /// The outlier test: a marker whose residual after the fit lies beyond this many noise
    /// levels is rejected and the frame solved again without it (docs/conventions.md §4).
    #[arg(long, default_value_t = OutlierTest::default().threshold)]
    pub outlier_threshold: f64,
    /// Turn the outlier test off.
    #[arg(long)]
    pub no_outlier_test: bool,
    /// The outlier test's marker noise, position σ_p as a fraction of L per coordinate
    /// (default: --noise-position, else the model's training noise, else 0.02).
    #[arg(long)]
    pub outlier_noise_position: Option<f64>,
    /// The outlier test's marker noise, angle σ_a in rad per rotation-vector component
    /// (default: --noise-angle, else the model's training noise, else 0.02).
    #[arg(long)]
    pub outlier_noise_angle: Option<f64>,
}

impl SolverArgs {
    /// The outlier test (`None` when turned off). Its noise level, unless
    /// `--outlier-noise-*` gives one: the stated noise `stated` (`--noise-position` /
    /// `--noise-angle`, the MAP refinement's), else the training noise of `model`, else
    /// the reference 0.02.
    pub fn outliers(
        &self,
        model: Option<&Model>,
        stated: Option<MarkerNoise>,
    ) -> Option<OutlierTest> {
        if self.no_outlier_test {
            return None;
        }
        let base = stated
            .or(model.map(Model::noise))
            .unwrap_or(OutlierTest::default().noise);
        let noise = MarkerNoise {
            position: self.outlier_noise_position.unwrap_or(base.position),
            angle: self.outlier_noise_angle.unwrap_or(base.angle),
        };
        Some(OutlierTest::new(self.outlier_threshold, noise))
    }

    /// The LM, refinement and FB options.
    pub fn options(&self) -> (LmOptions, LmOptions, FbOptions) {
        let lm = LmOptions {
            max_iterations: self.lm_iterations,
            tolerance: self.lm_tolerance,
            gradient_tolerance: self.lm_gradient_tolerance,
            step_tolerance: self.lm_step_tolerance,
            damping: self.lm_damping,
            huber: self.huber,
            ..LmOptions::default()
        };
        let refine = LmOptions {
            max_iterations: self.refine_iterations,
            tolerance: self.refine_tolerance,
            huber: self.huber,
            ..LmOptions::refinement()
        };
        let fb = FbOptions {
            step: self.fb_step,
            tolerance: self.fb_tolerance,
            max_iterations: self.fb_iterations,
            fixed_base: !self.fb_free_base,
            ..FbOptions::default()
        };
        (lm, refine, fb)
    }

    /// The stated noise of `--noise-position`/`--noise-angle` ([`stated_noise`]).
    pub fn noise(&self, model: Option<&Model>) -> anyhow::Result<Option<MarkerNoise>> {
        stated_noise(self.noise_position, self.noise_angle, model)
    }

    /// The filter's settings.
    pub fn filter(&self) -> FilterOptions {
        FilterOptions {
            motion: self.motion,
            process_scale: self.process_scale,
            ..FilterOptions::default()
        }
    }
}

/// Reconstruct a marker recording: network, refinement, Levenberg–Marquardt or the FB
/// baseline; writes the reconstruction (.npz) and prints J, losses, timing and, with
/// ground truth, the errors.
#[derive(clap::Args)]
pub struct Args {
    /// The marker recording (.npz).
    recording: PathBuf,
    /// Output reconstruction (.npz, docs/conventions.md §6).
    #[arg(long, default_value = "reconstruction.npz")]
    out: PathBuf,
    /// The solver: nn, nn+lm, nn+map, lm, lm-full or fb (default: nn+map with a model
    /// that stores its coefficient prior — every model trained by this fastrod — of an arm
    /// whose `reconstruction.map_refinement` is set (br2), or with --temporal; nn+lm
    /// otherwise, with an older model or with --huber; lm with --basis; lm-full with
    /// --arm).
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Tracking across frames (with nn+map): none, filter (causal Kalman filter in
    /// coefficient space) or smoother (the filter, then a Rauch–Tung–Striebel pass over the
    /// whole recording).
    #[arg(long, default_value_t = Temporal::None)]
    temporal: Temporal,
    #[command(flatten)]
    inputs: InputArgs,
    #[command(flatten)]
    settings: SolverArgs,
    /// Start `lm`, `lm-full` and `fb` from the basis offset / rest strain on every frame
    /// instead of the previous frame's answer (then frames run in parallel).
    #[arg(long)]
    cold: bool,
    /// Warm solvers and `nn+lm` run in order; with `--chunk K` in parallel chunks of K
    /// frames, each starting afresh.
    #[arg(long, default_value_t = 0)]
    chunk: usize,
    /// `nn+map`: solve each frame whose MAP answer lies beyond the prior by nn+lm, from its
    /// markers alone. By default a take (the frames between two time stamps that go back)
    /// with such a frame is served as a whole by the smoother over the take, which
    /// estimates a posture outside the training motions from the frames around it
    /// (docs/estimation.md, "Where the prior does not hold").
    #[arg(long)]
    frame_by_frame: bool,
    /// Worker threads for frames run in parallel (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// A marker map (TOML, docs/markers.md): register the raw motion-capture poses that
    /// `fastrod import` kept in the recording with it (e.g. after `fastrod calibrate`),
    /// instead of using the recording's own marker poses.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Also write the posterior uncertainty per frame to this .npz, with `time (T)`: for
    /// `lm` and `nn+lm` the covariance of the coefficients (`covariance (T, P, P)`), for
    /// `lm-full` the variance of each free strain (`strain_variance (T, N)`, the
    /// diagonal of the posterior covariance; its layout in `strain_variance_component
    /// (N)`, 0–5 for κ₁ κ₂ κ₃ ν₁ ν₂ ν₃, and `strain_variance_point (N)`, the grid point).
    /// NaN for flagged frames.
    #[arg(long)]
    covariance: Option<PathBuf>,
}

/// The arm, model and basis a command works with.
pub struct Loaded {
    /// The arm.
    pub arm: Arm,
    /// The model, when given.
    pub model: Option<Arc<Model>>,
    /// The basis (the basis file's), when given.
    pub basis: Option<Basis>,
}

impl Loaded {
    /// The solvers' inputs.
    pub fn inputs(&self) -> Inputs {
        Inputs {
            arm: self.arm.clone(),
            basis: self.basis.clone(),
            guess: self
                .model
                .clone()
                .map(|m| m as Arc<dyn fastrod_solve::InitialGuess>),
        }
    }
}

/// Loads the model, basis and arm named by `args` (the arm from the recording when
/// nothing else names one).
pub fn load(args: &InputArgs, recording: &MarkerRecording) -> anyhow::Result<Loaded> {
    use fastrod_io::kind::FileKind;
    if let Some(p) = &args.model {
        super::expect_kind(p, FileKind::Model)?;
    }
    if let Some(p) = &args.basis {
        super::expect_kind(p, FileKind::Basis)?;
    }
    let model = args
        .model
        .as_deref()
        .map(|p| Model::load(p).with_context(|| format!("cannot load the model `{}`", p.display())))
        .transpose()?;
    let basis_file = args
        .basis
        .as_deref()
        .map(|p| {
            StrainBasis::read_npz(p)
                .with_context(|| format!("cannot read the basis `{}`", p.display()))
        })
        .transpose()?;
    let named = super::optional_arm(args.arm.as_deref())?;
    let arm = match (&model, &basis_file, named) {
        (Some(m), _, Some(a)) => {
            if let Some(d) = a.difference(m.arm()) {
                bail!(
                    "--arm `{}` is not the arm the model was trained for (`{}`): {d}",
                    a.name(),
                    m.arm().name()
                );
            }
            // the same rod; the model's reconstruction settings (its free strains)
            m.arm().clone()
        }
        (Some(m), _, None) => m.arm().clone(),
        (None, Some(b), Some(a)) => {
            if let Some(d) = a.difference(b.arm()) {
                bail!(
                    "--arm `{}` is not the arm of the basis (`{}`): {d}",
                    a.name(),
                    b.arm().name()
                );
            }
            b.arm().clone()
        }
        (None, Some(b), None) => b.arm().clone(),
        (None, None, Some(a)) => a,
        (None, None, None) => match &recording.arm {
            Some(a) => a.clone(),
            None => bail!(
                "the recording does not say which arm it is for: pass --model, --basis or --arm <preset|file>"
            ),
        },
    };
    let basis = basis_file
        .map(|b| Basis::new(b.arm(), b.map()))
        .transpose()
        .context("the basis file is unusable")?;
    Ok(Loaded {
        arm,
        model: model.map(Arc::new),
        basis,
    })
}

/// Runs `fastrod reconstruct`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(n) = args.threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("cannot start the worker threads")?;
    }
    if args.temporal != Temporal::None && args.solver.is_some_and(|s| s != SolverKind::NnMap) {
        bail!(
            "--temporal {} runs on the MAP refinement: use --solver nn+map (or leave --solver out)",
            args.temporal
        );
    }
    let mut inputs: Vec<&std::path::Path> = vec![&args.recording];
    inputs.extend(args.inputs.model.as_deref());
    inputs.extend(args.inputs.basis.as_deref());
    inputs.extend(args.map.as_deref());
    super::distinct(&args.out, &inputs)?;
    if let Some(c) = &args.covariance {
        super::distinct(c, &inputs)?;
        if super::same_file(c, &args.out) {
            bail!("--covariance and --out name the same file; give them different names");
        }
    }
    super::expect_kind(&args.recording, fastrod_io::kind::FileKind::MarkerRecording)?;
    let recording = match &args.map {
        None => MarkerRecording::read_npz(&args.recording)
            .with_context(|| format!("cannot read the recording `{}`", args.recording.display()))?,
        Some(map_path) => {
            let map = MarkerMap::read(map_path).context("cannot read the marker map")?;
            let mocap = MocapRecording::read_npz(&args.recording).with_context(|| {
                format!(
                    "cannot read raw motion-capture poses from `{}` (--map registers files written by `fastrod import`)",
                    args.recording.display()
                )
            })?;
            let shown = map_path.display().to_string();
            let arm = super::import::arm_of(None, &map, &shown)?;
            mocap.register(&map, &shown, arm.as_ref())?
        }
    };
    if !recording.input.is_clean() || recording.input.precision != Precision::F64 {
        eprintln!(
            "read `{}`: {}",
            args.recording.display(),
            recording.input.describe()
        );
    }
    let loaded = load(&args.inputs, &recording)?;
    // the library's choice when none is given: nn+map with a model that stores a usable
    // prior on an arm where it is measured better (`reconstruction.map_refinement`: br2,
    // octopus), or with a temporal model; nn+lm otherwise (and with --huber, or with a
    // degenerate prior, said); lm with a basis, lm-full with an arm alone
    let map_default = match (&loaded.model, args.settings.huber) {
        (Some(m), None) if args.solver.is_none() => fastrod::map_by_default(m).unwrap_or_else(|why| {
            eprintln!(
                "refining with nn+lm: the model's coefficient prior cannot serve the MAP refinement ({why})"
            );
            false
        }),
        _ => false,
    };
    let solver = args
        .solver
        .unwrap_or_else(|| match loaded.inputs().best_solver() {
            // Huber weights (--huber) belong to the plain refinement
            SolverKind::NnLm if args.temporal != Temporal::None || map_default => SolverKind::NnMap,
            best => best,
        });
    if args.covariance.is_some() && matches!(solver, SolverKind::Nn | SolverKind::Fb) {
        bail!("{}", covariance_needs(solver));
    }
    let (lm, mut refine, fb) = args.settings.options();
    refine.covariance = args.covariance.is_some();
    let stated = args.settings.noise(loaded.model.as_deref())?;
    let mut frame = ReconstructorOptions::new(solver)
        .with_lm(LmOptions {
            covariance: args.covariance.is_some(),
            ..lm
        })
        .with_refine(refine)
        .with_fb(fb)
        .with_warm_start(!args.cold)
        .with_noise(stated)
        .with_trust_prior(args.settings.trust_prior)
        .with_temporal(args.temporal)
        .with_filter(args.settings.filter())
        .with_outliers(args.settings.outliers(loaded.model.as_deref(), stated));
    if let Some(model) = &loaded.model {
        frame = fastrod::with_model_statistics(model, frame)
            .context("the model's estimation statistics are unusable")?;
    }
    let options = ReconstructOptions {
        frame,
        recording: RecordingOptions {
            chunk: args.chunk,
            parallel: true,
            smooth_beyond_prior: !args.frame_by_frame,
        },
    };
    let frames = recording.len() as u64;
    fastrod::progress::stage(
        true,
        format!(
            "reconstruct: {frames} frames of `{}` with {} …",
            args.recording.display(),
            solver
        ),
    );
    // a bar for the slow solvers (the FB baseline takes a fraction of a second per frame)
    let slow = matches!(solver, SolverKind::Fb | SolverKind::LmFull);
    let bar = fastrod::progress::frames_bar(slow, frames, solver.name());
    let progress = |k: u64| bar.inc(k);
    let out = reconstruct_with_progress(&loaded.inputs(), &recording, &options, &progress)
        .with_context(|| format!("cannot reconstruct `{}`", args.recording.display()))?;
    bar.finish_and_clear();
    out.reconstruction
        .write_npz(&args.out)
        .with_context(|| format!("cannot write `{}`", args.out.display()))?;
    eprintln!("{}", out.summary.report());
    eprintln!(
        "wrote {} frames reconstructed with {} on `{}` to {}",
        out.reconstruction.frames.len(),
        out.reconstruction.solver,
        loaded.arm.name(),
        args.out.display()
    );
    if let Some(path) = &args.covariance {
        let what = match (&out.covariance, &out.variance) {
            (Some(_), _) => "coefficients' posterior covariance",
            (None, Some(_)) => "strains' posterior variances",
            (None, None) => bail!("{}", covariance_needs(solver)),
        };
        let t = recording.time.len();
        let mut npz = NpzOut::create(path, false)?;
        npz.f64("time", &[t], recording.time.clone())?;
        if let Some(cov) = &out.covariance {
            let p = out
                .reconstruction
                .frames
                .first()
                .map_or(0, |f| f.coefficients.len());
            npz.f64("covariance", &[t, p, p], cov.concat())?;
        }
        if let Some(var) = &out.variance {
            let order = FullLm::variable_layout(&loaded.arm);
            let n = order.len();
            npz.f64("strain_variance", &[t, n], var.concat())?;
            let component = order.iter().map(|(c, _)| c.index() as i64).collect();
            let point = order.iter().map(|(_, g)| *g as i64).collect();
            npz.i64("strain_variance_component", &[n], component)?;
            npz.i64("strain_variance_point", &[n], point)?;
        }
        npz.finish()
            .with_context(|| format!("cannot write `{}`", path.display()))?;
        eprintln!("wrote the {what} to {}", path.display());
    }
    Ok(())
}

/// The message for `--covariance` with a solver that has none.
fn covariance_needs(solver: SolverKind) -> String {
    format!(
        "--covariance needs a Levenberg–Marquardt solver (lm, nn+lm or nn+map: the coefficients' covariance; lm-full: the strains' variances), not {solver}"
    )
}
