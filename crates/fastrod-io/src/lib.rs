//! fastrod's files: strain datasets, marker recordings and reconstructions as NumPy `.npz`
//! archives that a Python user opens with `numpy.load` (schemas in docs/conventions.md §6).
//!
//! # Brief overview
//!
//! A [`StrainDataset`] (output of `simulate`, input of `reduce`) holds frames of postures
//! and their exact strains on one [`Arm`](fastrod_core::Arm), which it embeds as JSON. A
//! [`MarkerRecording`] (input of `reconstruct`) holds marker poses per frame, with validity
//! masks and optional ground truth. A [`Reconstruction`] holds what a solver made of a
//! recording. Readers accept `savez` and `savez_compressed`, extra arrays, and `f32` where
//! `f64` is named; every schema violation is an [`IoError`] that names the array, the
//! expected shape, and the frame.
//!
//! # Layer
//! Above `fastrod-core` only: the algorithm crates (`fastrod-sim`, `fastrod-learn`,
//! `fastrod-solve`) read and write their files through it, and the figures are drawn with
//! its [`plot`] module by the `fastrod` crate, above them.
//!
//! ```no_run
//! use fastrod_core::Arm;
//! use fastrod_io::StrainDataset;
//!
//! let arm = Arm::preset("br2")?;
//! let mut ds = StrainDataset::new(arm.clone());
//! ds.push_strain(0.0, 0, arm.rest_strain().clone());
//! ds.write_npz(std::path::Path::new("dataset.npz"))?;
//! let back = StrainDataset::read_npz(std::path::Path::new("dataset.npz"), None)?;
//! assert_eq!(back.len(), 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod atomic;
mod dataset;
mod error;
pub mod import;
pub mod kind;
pub mod layout;
mod marker_map;
mod mocap;
pub mod npz;
pub mod plot;
mod reconstruction;
mod recording;
pub mod rigid;
pub mod tolerance;

pub use dataset::{StrainDataset, StrainFrame, write_rod};
pub use error::IoError;
pub use marker_map::{CalibrationInfo, MapMarker, MarkerMap, Registration};
pub use mocap::{MocapRecording, write_import};
pub use reconstruction::{ReconstructedFrame, Reconstruction};
pub use recording::{GroundTruth, MarkerRecording};
