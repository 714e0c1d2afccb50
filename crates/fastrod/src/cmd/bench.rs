//! `fastrod bench reconstruct`: the solvers compared on a recording (time per frame and
//! normalised loss; the reference publication's Fig. 3a).

use std::path::PathBuf;

use anyhow::Context;
use fastrod_io::MarkerRecording;
use fastrod_solve::{BenchOptions, BenchSolver, bench_reconstruct};

use super::reconstruct::{InputArgs, SolverArgs, load};

/// Benchmarks.
#[derive(clap::Subcommand)]
pub enum BenchCommand {
    /// Compare the solvers on a recording: time per frame (median, p99) and normalised
    /// loss (median, spread), and the centreline error when the recording has ground
    /// truth; prints a table, writes CSV and a figure (PNG, SVG).
    Reconstruct(ReconstructArgs),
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
    /// The solvers, comma-separated: nn, nn+lm, lm, lm-full, fb-cold, fb-warm (default:
    /// all the inputs allow).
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
    let BenchCommand::Reconstruct(args) = command;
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
