//! `fastrod reduce`: a strain dataset → a PCA strain basis.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fastrod_core::{StrainComponent, StrainMask};
use fastrod_learn::{BasisOptions, ComponentCount, MAX_SELECTED_FUNCTIONS, StrainBasis};

/// Fit a PCA basis per reconstructed strain component and print the explained variance
/// table. By default the arm's recommended basis (BR2: bend, twist and the stretch ν3, the
/// number of functions per component chosen from the dataset by the posture error they
/// leave on held-out runs); `--publication` for the reference publication's.
#[derive(clap::Args)]
pub struct Args {
    /// The strain dataset (.npz).
    dataset: PathBuf,
    /// A preset name or an arm file; needed when the dataset does not embed its arm.
    #[arg(long)]
    arm: Option<String>,
    /// Basis functions per component: one count for all (`3`) or one per component
    /// (`5,4,3,1`).
    #[arg(long, conflicts_with_all = ["variance", "posture_tolerance"])]
    components: Option<String>,
    /// Instead of a count, keep per component the functions reaching this explained
    /// variance (e.g. `0.999`).
    #[arg(long, conflicts_with = "posture_tolerance")]
    variance: Option<f64>,
    /// Instead of a count, keep per component the fewest functions whose posture error on
    /// runs held out of the fit (4-fold cross-validation over the dataset's runs; that
    /// component projected, the others exact) is at most this many % of L (e.g. `0.02`;
    /// the default for an arm with `reconstruction.basis_tolerance`).
    #[arg(long)]
    posture_tolerance: Option<f64>,
    /// With --posture-tolerance: the most functions per component.
    #[arg(long, default_value_t = MAX_SELECTED_FUNCTIONS)]
    max_functions: usize,
    /// The strain components to reconstruct, e.g. `kappa1,kappa2,kappa3,nu3` (the stretch
    /// on an arm whose description holds it at rest; its stiffness EA enters U). Default:
    /// the arm's `reconstruction.basis_strains`, else its `free_strains`.
    #[arg(long, value_delimiter = ',')]
    free_strains: Option<Vec<String>>,
    /// The reference publication's basis: the arm's `free_strains` (BR2: bend and twist)
    /// with `reconstruction.basis_functions` (3) functions each.
    #[arg(long, conflicts_with_all = ["free_strains", "posture_tolerance", "variance"])]
    publication: bool,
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
    if args.every == 0 {
        bail!("--every must be at least 1");
    }
    let mut opts = if args.publication {
        BasisOptions::for_arm(&dataset.arm)
    } else {
        BasisOptions::recommended(&dataset.arm)
    };
    opts.frame_stride = args.every;
    if let Some(names) = &args.free_strains {
        let mut mask = [false; 6];
        for n in names {
            let c = StrainComponent::from_name(n.trim()).with_context(|| {
                format!(
                    "--free-strains: unknown component `{n}`; use kappa1, kappa2, kappa3, nu1, nu2, nu3"
                )
            })?;
            mask[c.index()] = true;
        }
        opts.free_strains = Some(StrainMask(mask));
    }
    if let Some(c) = &args.components {
        let counts: Vec<usize> = c
            .split(',')
            .map(|v| v.trim().parse::<usize>())
            .collect::<Result<_, _>>()
            .with_context(|| {
                format!("--components `{c}`: give a count (3) or counts per component (5,4,3,1)")
            })?;
        opts.components = match counts.as_slice() {
            [one] => ComponentCount::Each(*one),
            _ => ComponentCount::PerComponent(counts),
        };
    } else if let Some(v) = args.variance {
        opts.components = ComponentCount::ExplainedVariance(v);
    } else if let Some(t) = args.posture_tolerance {
        opts.components = ComponentCount::PostureError {
            tolerance: t / 100.0,
            max: args.max_functions,
        };
    }
    if let ComponentCount::PostureError { tolerance, max } = opts.components {
        let table = fastrod_learn::select_counts(
            &dataset,
            opts.free_strains,
            opts.frame_stride,
            tolerance,
            max,
        )
        .context("cannot choose the basis sizes")?;
        println!(
            "held-out posture error of each component's projection [% of L] by functions kept (cross-validated over runs; tolerance {} % of L):",
            100.0 * tolerance
        );
        for c in &table {
            let row: Vec<String> = c
                .errors
                .iter()
                .map(|e| format!("{:.4}", 100.0 * e / dataset.arm.length()))
                .collect();
            println!(
                "  {:<7} {}  → {}",
                c.component.name(),
                row.join(" "),
                c.chosen
            );
        }
        opts.components = ComponentCount::PerComponent(table.iter().map(|c| c.chosen).collect());
    }
    let basis = StrainBasis::fit_dataset(&dataset, &opts).context("cannot reduce the dataset")?;
    basis
        .write_npz(&args.out)
        .with_context(|| format!("cannot write the basis `{}`", args.out.display()))?;
    print!("{}", basis.variance_table());
    eprintln!(
        "wrote a basis of {} coefficients on `{}` ({} frames{}) to {}",
        basis.parameters(),
        basis.arm().name(),
        basis.frames(),
        if basis.temporal().is_some() {
            ", with its frame-to-frame statistics"
        } else {
            ""
        },
        args.out.display()
    );
    Ok(())
}
