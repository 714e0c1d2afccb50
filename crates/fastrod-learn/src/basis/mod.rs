//! The PCA strain basis and its file.

mod file;
mod pca;
mod selection;
mod temporal;

pub use file::{BASIS_FORMAT, component_names};
pub use pca::{
    BasisOptions, ComponentBasis, ComponentCount, MAX_SELECTED_FUNCTIONS, STD_TOLERANCE,
    StrainBasis,
};
pub use selection::{CountSelection, select_counts};
pub use temporal::TemporalStatistics;
