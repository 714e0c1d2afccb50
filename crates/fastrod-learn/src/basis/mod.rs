//! The PCA strain basis and its file.

mod file;
mod pca;

pub use file::{BASIS_FORMAT, component_names};
pub use pca::{BasisOptions, ComponentBasis, ComponentCount, STD_TOLERANCE, StrainBasis};
