//! The network: a hand-written MLP (forward, backward, batched across samples) and Adam.

mod adam;
mod inference;
mod mlp;
mod real;

pub use adam::Adam;
pub use inference::InferenceNet;
pub use mlp::{BatchScratch, Mlp};
pub use real::Real;
