//! `fastrod reduce`: a strain dataset → a PCA strain basis.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fastrod_learn::{BasisOptions, ComponentCount, StrainBasis};

/// Fit a PCA basis per free strain component and print the explained variance table.
#[derive(clap::Args)]
pub struct Args {
    /// The strain dataset (.npz).
    dataset: PathBuf,
    /// A preset name or an arm file; needed when the dataset does not embed its arm.
    #[arg(long)]
    arm: Option<String>,
    /// Basis functions per free component: one count for all (`3`) or one per free
    /// component (`3,3,2`). Default: the arm's `reconstruction.basis_functions`.
    #[arg(long, conflicts_with = "variance")]
    components: Option<String>,
    /// Instead of a count, keep per component the functions reaching this explained
    /// variance (e.g. `0.999`).
    #[arg(long)]
    variance: Option<f64>,
    /// Use every N-th frame (the published BR2 pipeline uses 2).
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Output basis (.npz).
    #[arg(long)]
    out: PathBuf,
}

/// Runs `fastrod reduce`.
pub fn run(args: Args) -> anyhow::Result<()> {
    super::distinct(&args.out, &[&args.dataset])?;
    let dataset = super::read_dataset(&args.dataset, args.arm.as_deref())?;
    let components = match (&args.components, args.variance) {
        (_, Some(v)) => ComponentCount::ExplainedVariance(v),
        (Some(c), None) => {
            let counts: Vec<usize> = c
                .split(',')
                .map(|v| v.trim().parse::<usize>())
                .collect::<Result<_, _>>()
                .with_context(|| {
                    format!("--components `{c}`: give a count (3) or counts per component (3,3,2)")
                })?;
            match counts.as_slice() {
                [one] => ComponentCount::Each(*one),
                _ => ComponentCount::PerComponent(counts),
            }
        }
        (None, None) => BasisOptions::for_arm(&dataset.arm).components,
    };
    if args.every == 0 {
        bail!("--every must be at least 1");
    }
    let opts = BasisOptions {
        components,
        frame_stride: args.every,
    };
    let basis = StrainBasis::fit_dataset(&dataset, &opts).context("cannot reduce the dataset")?;
    basis
        .write_npz(&args.out)
        .with_context(|| format!("cannot write the basis `{}`", args.out.display()))?;
    print!("{}", basis.variance_table());
    eprintln!(
        "wrote a basis of {} coefficients on `{}` ({} frames) to {}",
        basis.parameters(),
        basis.arm().name(),
        basis.frames(),
        args.out.display()
    );
    Ok(())
}
