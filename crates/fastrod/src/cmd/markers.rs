//! `fastrod markers`: a strain dataset → a marker recording with ground truth.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fastrod_core::MarkerNoise;
use fastrod_io::MarkerRecording;

/// Integrate each frame's strains and write its marker poses, with ground truth.
#[derive(clap::Args)]
pub struct Args {
    /// A preset name or an arm file; needed when the dataset does not embed its arm.
    #[arg(long)]
    arm: Option<String>,
    /// The strain dataset (.npz).
    #[arg(long)]
    dataset: PathBuf,
    /// Output marker recording (.npz).
    #[arg(long)]
    out: PathBuf,
    /// Position noise σ_p as a fraction of the arm's length, per coordinate (0 = exact).
    #[arg(long, default_value_t = 0.0)]
    noise_position: f64,
    /// Orientation noise σ_a in radians per rotation-vector component (0 = exact).
    #[arg(long, default_value_t = 0.0)]
    noise_angle: f64,
    /// Seed of the noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Runs `fastrod markers`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let noise = MarkerNoise {
        position: args.noise_position,
        angle: args.noise_angle,
    };
    if !noise.is_valid() {
        bail!("--noise-position and --noise-angle must be finite and non-negative");
    }
    super::distinct(&args.out, &[&args.dataset])?;
    let dataset = super::read_dataset(&args.dataset, args.arm.as_deref())?;
    let recording = MarkerRecording::from_dataset(&dataset, &noise, args.seed);
    recording
        .write_npz(&args.out)
        .with_context(|| format!("cannot write the recording `{}`", args.out.display()))?;
    eprintln!(
        "wrote {} frames of {} markers on `{}` to {} (noise σ_p = {} L, σ_a = {} rad)",
        recording.len(),
        recording.marker_s.len(),
        dataset.arm.name(),
        args.out.display(),
        noise.position,
        noise.angle
    );
    Ok(())
}
