//! The end-to-end pipeline over the fastrod libraries, and the figures of its report.
//!
//! The `fastrod` binary is a thin command line over this crate and the layer crates
//! (`fastrod-core`, `fastrod-io`, `fastrod-sim`, `fastrod-learn`, `fastrod-solve`).
#![deny(missing_docs)]

pub mod demo;
pub mod figures;
pub mod progress;
