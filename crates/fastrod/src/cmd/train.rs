//! `fastrod train`: a training set → a model file and its loss curves.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use fastrod::demo::DemoOptions;
use fastrod::progress::LearnBar;
use fastrod_learn::{LrSchedule, TrainOptions, TrainingSet, train_with_progress};

/// Train the network on the objective J itself (no labels) and write the model.
#[derive(clap::Args)]
pub struct Args {
    /// The training set (.npz, from `fastrod sample`).
    training: PathBuf,
    /// Output model file (safetensors).
    #[arg(long, default_value = "model.fastrod")]
    out: PathBuf,
    /// Epochs (the defaults of every setting are the demo's, `fastrod demo`).
    #[arg(long, default_value_t = DemoOptions::default().epochs)]
    epochs: usize,
    /// Samples per Adam step.
    #[arg(long, default_value_t = 128)]
    batch_size: usize,
    /// Adam learning rate (the reference publication's protocol: 1e-3 with `--lr-schedule
    /// constant`).
    #[arg(long, default_value_t = DemoOptions::default().learning_rate)]
    lr: f64,
    /// Learning-rate schedule over the epochs: `constant`, or `cosine` (from --lr down to 1 %
    /// of it).
    #[arg(long, default_value_t = DemoOptions::default().lr_schedule)]
    lr_schedule: LrSchedule,
    /// Fraction of the samples held out for validation.
    #[arg(long, default_value_t = 0.2)]
    validation: f64,
    /// Hidden layer widths, e.g. `32,16` (default: the arm's).
    #[arg(long, value_delimiter = ',')]
    hidden: Option<Vec<usize>>,
    /// η of J = U + η/2·Φ (default: the arm's, 1e4).
    #[arg(long)]
    eta: Option<f64>,
    /// Seed of the split and the first network.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Networks to train in parallel; the best by validation J is kept.
    #[arg(long, default_value_t = DemoOptions::default().seeds)]
    seeds: usize,
    /// Loss-curve figure stem (writes .png and .svg); default: next to the model.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Runs `fastrod train`.
pub fn run(args: Args) -> anyhow::Result<()> {
    super::distinct(&args.out, &[&args.training])?;
    super::expect_kind(&args.training, fastrod_io::kind::FileKind::TrainingSet)?;
    let set = TrainingSet::read_npz(&args.training)
        .with_context(|| format!("cannot read the training set `{}`", args.training.display()))?;
    let opts = TrainOptions {
        hidden: args.hidden,
        epochs: args.epochs,
        batch_size: args.batch_size,
        learning_rate: args.lr,
        lr_schedule: args.lr_schedule,
        validation_fraction: args.validation,
        eta: args.eta,
        seed: args.seed,
        seeds: args.seeds,
    };
    fastrod::progress::stage(
        !args.quiet,
        format!(
            "train: {} seed(s) × {} epochs on `{}` …",
            opts.seeds,
            opts.epochs,
            args.training.display()
        ),
    );
    let start = Instant::now();
    let bar = LearnBar::new(!args.quiet);
    let outcome =
        train_with_progress(&set, &opts, Some(&|e| bar.event(e))).context("training failed")?;
    let took = start.elapsed();
    outcome
        .model
        .save(&args.out)
        .with_context(|| format!("cannot write the model `{}`", args.out.display()))?;
    let stem = args.plot.unwrap_or_else(|| {
        let name = args
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        args.out.with_file_name(format!("{name}-losses"))
    });
    let [png, svg] = fastrod::figures::training_losses(&outcome, &stem)
        .context("cannot draw the loss curves")?;
    let t = outcome.model.training();
    println!(
        "validation J/(η·N_m) = {:.4e} at epoch {} (noise floor {:.4e}, ratio {:.3}); last epoch's training loss {:.4e}",
        t.validation_loss,
        t.best_epoch,
        t.noise_floor,
        t.validation_loss / t.noise_floor,
        t.train_loss
    );
    eprintln!(
        "trained {} network(s) of {:?} on {} samples for {} epochs in {:.1} s; wrote {}, {} and {}",
        opts.seeds,
        outcome.model.network().sizes(),
        t.train_samples,
        opts.epochs,
        took.as_secs_f64(),
        args.out.display(),
        png.display(),
        svg.display()
    );
    Ok(())
}
