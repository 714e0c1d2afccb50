//! One module per subcommand.

pub mod arm;
pub mod bench;
pub mod demo;
pub mod flags;
pub mod markers;
pub mod reconstruct;
pub mod reduce;
pub mod sample;
pub mod simulate;
pub mod train;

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
/// only; conventions §6).
fn read_dataset(path: &Path, arm: Option<&str>) -> anyhow::Result<StrainDataset> {
    let arm = optional_arm(arm)?;
    StrainDataset::read_npz(path, arm.as_ref())
        .with_context(|| format!("cannot read the dataset `{}`", path.display()))
}
