//! `fastrod bench reconstruct`: the solvers compared on a recording (time per frame and
//! normalised loss; the reference publication's Fig. 3a).

use std::path::PathBuf;

use anyhow::{Context, bail};
use fastrod::accuracy::{AccuracyOptions, Estimator, bench_accuracy, simulate_heldout_br2};
use fastrod_io::MarkerRecording;
use fastrod_io::StrainDataset;
use fastrod_learn::Model;
use fastrod_solve::{BenchOptions, BenchSolver, bench_reconstruct};
use fastrod_solve::{FilterOptions, LmOptions, MotionModel};

use super::reconstruct::{InputArgs, SolverArgs, load};

/// Benchmarks.
#[derive(clap::Subcommand)]
pub enum BenchCommand {
    /// Compare the solvers on a recording: time per frame (median, p99) and normalised
    /// loss (median, spread), and the centreline error when the recording has ground
    /// truth; prints a table, writes CSV and a figure (PNG, SVG).
    Reconstruct(ReconstructArgs),
    /// The estimators' accuracy against ground truth over marker noise levels: mean
    /// centreline, tip and strain error of nn, nn+lm, map, filter and smoother; prints a
    /// table, writes CSV and a figure (error against noise, one line per estimator).
    Accuracy(AccuracyArgs),
}

/// Arguments of `fastrod bench accuracy`.
#[derive(clap::Args)]
pub struct AccuracyArgs {
    /// The model (from `fastrod train`).
    #[arg(long)]
    model: PathBuf,
    /// Held-out ground truth: a strain dataset (from `fastrod simulate`) or a recording
    /// with `true_*` arrays. Default for a BR2 model: the built-in held-out schedules,
    /// simulated (six 4-s runs at 30 Hz, none in the training protocol).
    truth: Option<PathBuf>,
    /// Noise levels σ in % of L (positions σ·L per coordinate; orientations σ rad alike,
    /// e.g. 2 = 0.02 L and 0.02 rad).
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.1, 0.25, 0.5, 1.0, 2.0])]
    noise: Vec<f64>,
    /// Estimators, comma-separated: nn, nn+lm, map, filter, smoother.
    #[arg(long, value_delimiter = ',', value_parser = Estimator::parse)]
    estimators: Option<Vec<Estimator>>,
    /// Noisy draws per level.
    #[arg(long, default_value_t = 3)]
    seeds: usize,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The noise the MAP estimators are told at level 0, in % of L.
    #[arg(long, default_value_t = 0.05)]
    stated_floor: f64,
    /// The filter's motion model: random-walk or constant-velocity (default: random-walk
    /// for the filter, constant-velocity for the smoother).
    #[arg(long)]
    motion: Option<MotionModel>,
    /// A factor on the filter's process noise.
    #[arg(long, default_value_t = 1.0)]
    process_scale: f64,
    /// Refinement steps (nn+lm and the MAP refinement).
    #[arg(long, default_value_t = LmOptions::refinement().max_iterations)]
    refine_iterations: u32,
    /// Output stem: writes `<stem>.csv`, `<stem>.png` and `<stem>.svg`.
    #[arg(long, default_value = "bench-accuracy")]
    out: PathBuf,
}

/// Arguments of `fastrod bench reconstruct`.
#[derive(clap::Args)]
pub struct ReconstructArgs {
    /// The marker recording (.npz).
    recording: PathBuf,
    #[command(flatten)]
    inputs: InputArgs,
    #[command(flatten)]
    settings: SolverArgs,
    /// Output stem: writes `<stem>.csv`, `<stem>.png` and `<stem>.svg`.
    #[arg(long, default_value = "bench-reconstruct")]
    out: PathBuf,
    /// The solvers, comma-separated: nn, nn+lm, nn+map, nn+map+filter, lm, lm-full,
    /// fb-cold, fb-warm (default: all the inputs allow; nn+map and the filter with a model
    /// that stores its prior and process noise). The solvers of every frame take turns
    /// frame by frame, and the table gives what nn+map and the filter cost over nn+lm
    /// frame by frame.
    #[arg(long, value_delimiter = ',', value_parser = BenchSolver::parse)]
    solvers: Option<Vec<BenchSolver>>,
    /// Use only the first N frames.
    #[arg(long)]
    frames: Option<usize>,
    /// Frames for `fb-cold`, spread over the recording.
    #[arg(long, default_value_t = BenchOptions::default().fb_cold_frames)]
    fb_cold_frames: usize,
    /// Frames for `fb-warm`, the first ones in order.
    #[arg(long, default_value_t = BenchOptions::default().fb_warm_frames)]
    fb_warm_frames: usize,
    /// Frames solved and discarded before timing each solver.
    #[arg(long, default_value_t = BenchOptions::default().warmup)]
    warmup: usize,
}

/// Runs `fastrod bench`.
pub fn run(command: BenchCommand) -> anyhow::Result<()> {
    let args = match command {
        BenchCommand::Reconstruct(args) => args,
        BenchCommand::Accuracy(args) => return accuracy(args),
    };
    super::expect_kind(&args.recording, fastrod_io::kind::FileKind::MarkerRecording)?;
    let recording = MarkerRecording::read_npz(&args.recording)
        .with_context(|| format!("cannot read the recording `{}`", args.recording.display()))?;
    let loaded = load(&args.inputs, &recording)?;
    let (lm, refine, fb) = args.settings.options();
    let options = BenchOptions {
        solvers: args.solvers,
        max_frames: args.frames,
        fb_cold_frames: args.fb_cold_frames,
        fb_warm_frames: args.fb_warm_frames,
        warmup: args.warmup,
        lm,
        refine,
        fb,
        map: fastrod_solve::MapOptions {
            noise: args.settings.noise(loaded.model.as_deref())?,
            prior: None,
            trust_prior: args.settings.trust_prior,
        },
        filter: args.settings.filter(),
    };
    let options = match &loaded.model {
        Some(model) => fastrod::bench_with_model_statistics(model, options)
            .context("the model's estimation statistics are unusable")?,
        None => options,
    };
    let report = bench_reconstruct(&loaded.inputs(), &recording, &options)
        .with_context(|| format!("cannot benchmark on `{}`", args.recording.display()))?;
    print!("{}", report.table());
    let csv = args.out.with_extension("csv");
    fastrod::tables::write_bench_csv(&report, &csv)
        .with_context(|| format!("cannot write `{}`", csv.display()))?;
    let [png, svg] = fastrod::figures::write_bench_figure(&report, &args.out)
        .context("cannot draw the comparison")?;
    eprintln!(
        "wrote {}, {} and {}",
        csv.display(),
        png.display(),
        svg.display()
    );
    Ok(())
}

/// Runs `fastrod bench accuracy`.
fn accuracy(args: AccuracyArgs) -> anyhow::Result<()> {
    let model = Model::load(&args.model)
        .with_context(|| format!("cannot load the model `{}`", args.model.display()))?;
    let truth = match &args.truth {
        None => {
            eprintln!("simulating the built-in held-out BR2 schedules …");
            simulate_heldout_br2(&model, 30.0)?
        }
        Some(path) => read_truth(path, &model)?,
    };
    let options = AccuracyOptions {
        noise_levels: args.noise.iter().map(|v| v / 100.0).collect(),
        estimators: args.estimators.unwrap_or_else(|| Estimator::ALL.to_vec()),
        seeds: args.seeds,
        seed: args.seed,
        stated_floor: args.stated_floor / 100.0,
        refine: LmOptions {
            max_iterations: args.refine_iterations,
            ..LmOptions::refinement()
        },
        filter: FilterOptions {
            motion: args.motion,
            process_scale: args.process_scale,
            ..FilterOptions::default()
        },
    };
    let report = bench_accuracy(&model, &truth, &options).context("the accuracy bench stopped")?;
    print!("{}", report.table());
    let csv = args.out.with_extension("csv");
    report.write_csv(&csv)?;
    let [png, svg] = report.write_figure(&args.out)?;
    eprintln!(
        "wrote {}, {} and {}",
        csv.display(),
        png.display(),
        svg.display()
    );
    Ok(())
}

/// Ground truth from a strain dataset, or from a recording's `true_*` arrays.
fn read_truth(path: &std::path::Path, model: &Model) -> anyhow::Result<StrainDataset> {
    if let Ok(dataset) = StrainDataset::read_npz(path, Some(model.arm())) {
        return Ok(dataset);
    }
    let recording = MarkerRecording::read_npz(path).with_context(|| {
        format!(
            "`{}` is neither a strain dataset nor a recording",
            path.display()
        )
    })?;
    let Some(truth) = recording.truth else {
        bail!(
            "the recording `{}` has no ground truth (`true_*` arrays); give a simulated one or a strain dataset",
            path.display()
        );
    };
    let mut data = StrainDataset::new(model.arm().clone());
    for (t, g) in recording.time.iter().zip(truth) {
        data.frames.push(fastrod_io::StrainFrame {
            time: *t,
            run: 0,
            strain: g.strain,
            posture: g.posture,
        });
    }
    Ok(data)
}
