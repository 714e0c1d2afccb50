//! The end-to-end pipeline over the fastrod libraries, and the figures of its report.
//!
//! The `fastrod` binary is a thin command line over this crate and the layer crates
//! (`fastrod-core`, `fastrod-io`, `fastrod-sim`, `fastrod-learn`, `fastrod-solve`).
#![deny(missing_docs)]

pub mod demo;
pub mod figures;
pub mod live_demo;
pub mod progress;

use fastrod_io::{StrainDataset, StrainFrame};

/// The strain dataset (conventions §6) of a simulated protocol: the frames of every finished
/// run in protocol order, each tagged with its run's index, on the simulated `arm`.
#[must_use]
pub fn dataset_of_protocol(
    arm: &fastrod_core::Arm,
    outcome: &fastrod_sim::ProtocolOutcome,
) -> StrainDataset {
    let frames = outcome
        .runs
        .iter()
        .flat_map(|r| {
            r.frames.iter().map(move |f| StrainFrame {
                time: f.time,
                run: r.index as i64,
                strain: f.strain.clone(),
                posture: f.posture.clone(),
            })
        })
        .collect();
    StrainDataset {
        arm: arm.clone(),
        frames,
    }
}
