//! One module per subcommand.

pub mod arm;
pub mod bench;
pub mod calibrate;
pub mod demo;
pub mod flags;
pub mod import;
pub mod live;
pub mod markers;
pub mod reconstruct;
pub mod reduce;
pub mod replay;
pub mod ros;
pub mod sample;
pub mod simulate;
pub mod train;
pub mod view;

use std::path::Path;

use anyhow::Context;
use fastrod_core::Arm;
use fastrod_io::StrainDataset;

/// The arm named by an `--arm <preset|file>` option, if given.
fn optional_arm(arm: Option<&str>) -> anyhow::Result<Option<Arm>> {
    arm.map(Arm::resolve)
        .transpose()
        .context("cannot load the arm")
}

/// A strain dataset, with the arm of `--arm` when given (then a dataset may carry strains
/// only; docs/conventions.md §6).
fn read_dataset(path: &Path, arm: Option<&str>) -> anyhow::Result<StrainDataset> {
    expect_kind(path, fastrod_io::kind::FileKind::StrainDataset)?;
    let arm = optional_arm(arm)?;
    StrainDataset::read_npz(path, arm.as_ref())
        .with_context(|| format!("cannot read the dataset `{}`", path.display()))
}

/// Refuses an output that would replace one of the inputs.
fn distinct(out: &Path, inputs: &[&Path]) -> anyhow::Result<()> {
    fastrod_io::atomic::check_distinct(out, inputs)?;
    Ok(())
}

/// Whether two paths name the same file (however spelled).
fn same_file(a: &Path, b: &Path) -> bool {
    fastrod_io::atomic::check_distinct(a, &[b]).is_err()
}

/// Refuses `path` when it is another kind of fastrod file than `expected` (a command
/// given the wrong file says which file it got); unknown files are left to the reader.
fn expect_kind(path: &Path, expected: fastrod_io::kind::FileKind) -> anyhow::Result<()> {
    use fastrod_io::kind::FileKind;
    match fastrod_io::kind::detect(path) {
        Some(k) if k != expected => {
            // a recording with raw poses is a recording too
            if expected == FileKind::MarkerRecording && k == FileKind::MocapRecording {
                return Ok(());
            }
            anyhow::bail!(
                "`{}` is {}, not {}",
                path.display(),
                k.describe(),
                expected.describe()
            )
        }
        _ => Ok(()),
    }
}
