//! `fastrod sample`: a strain basis → a training set of noisy marker poses.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use fastrod::progress::LearnBar;
use fastrod_core::MarkerNoise;
use fastrod_learn::{Covariance, SampleOptions, StrainBasis, sample_with_progress};

/// Draw coefficients from the dataset's coefficient distribution, integrate them and read
/// noisy marker poses.
#[derive(clap::Args)]
pub struct Args {
    /// The basis (.npz, from `fastrod reduce`).
    basis: PathBuf,
    /// Number of samples.
    #[arg(long, default_value_t = 100_000)]
    count: usize,
    /// Seed (the set does not depend on the number of threads).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Position noise σ_p as a fraction of the arm's length, per coordinate.
    #[arg(long, default_value_t = MarkerNoise::REFERENCE.position)]
    noise_position: f64,
    /// Orientation noise σ_a in radians per rotation-vector component.
    #[arg(long, default_value_t = MarkerNoise::REFERENCE.angle)]
    noise_angle: f64,
    /// Draw each coefficient independently, `N(μ_j, σ_j²)` (the reference publication),
    /// instead of from the full covariance of the dataset's coefficients (the default; it
    /// also becomes the model's prior for the MAP refinement).
    #[arg(long)]
    diagonal: bool,
    /// The full covariance (the default; kept for older scripts).
    #[arg(long, hide = true, conflicts_with = "diagonal")]
    full_covariance: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Output training set (.npz).
    #[arg(long)]
    out: PathBuf,
}

/// Runs `fastrod sample`.
pub fn run(args: Args) -> anyhow::Result<()> {
    super::distinct(&args.out, &[&args.basis])?;
    super::expect_kind(&args.basis, fastrod_io::kind::FileKind::Basis)?;
    let basis = StrainBasis::read_npz(&args.basis)
        .with_context(|| format!("cannot read the basis `{}`", args.basis.display()))?;
    let opts = SampleOptions {
        count: args.count,
        seed: args.seed,
        noise: MarkerNoise {
            position: args.noise_position,
            angle: args.noise_angle,
        },
        covariance: if args.diagonal && !args.full_covariance {
            Covariance::Diagonal
        } else {
            Covariance::Full
        },
    };
    fastrod::progress::stage(
        !args.quiet,
        format!(
            "sample: {} samples from `{}` …",
            args.count,
            args.basis.display()
        ),
    );
    let start = Instant::now();
    let bar = LearnBar::new(!args.quiet);
    let set = sample_with_progress(&basis, &opts, Some(&|e| bar.event(e)))
        .context("cannot sample the training set")?;
    let took = start.elapsed();
    set.write_npz(&args.out)
        .with_context(|| format!("cannot write the training set `{}`", args.out.display()))?;
    eprintln!(
        "wrote {} samples on `{}` ({} coefficients, {} covariance, noise σ_p = {} L, σ_a = {} rad) to {} in {:.2} s",
        set.len(),
        basis.arm().name(),
        basis.parameters(),
        opts.covariance.name(),
        opts.noise.position,
        opts.noise.angle,
        args.out.display(),
        took.as_secs_f64()
    );
    Ok(())
}
