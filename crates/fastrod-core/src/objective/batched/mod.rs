//! The objective and its gradient for several samples at once, one sample per SIMD lane
//! (the training loop of `fastrod-learn`).

mod kernel;
mod lanes;
mod objective;

pub use lanes::{F32x8, F64x4, LaneScalar, Lanes, M3, V3};
pub use objective::{BatchedObjective, BatchedScratch, BatchedTerms};
