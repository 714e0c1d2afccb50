//! The network: a hand-written MLP (forward, backward, batched across samples) and Adam.

mod adam;
mod mlp;
mod real;

pub use adam::Adam;
pub use mlp::{BatchScratch, Mlp};
pub use real::Real;
