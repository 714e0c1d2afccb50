//! The objective and its gradient for several samples at once, one sample per SIMD lane
//! (the training loop of `fastrod-learn`), and the posture of a linear strain map with its
//! element-independent arithmetic done four elements at a time (per-frame reconstruction).

mod kernel;
mod lanes;
mod objective;
mod posture;

pub use lanes::{F32x8, F64x4, LaneScalar, Lanes, M3, V3};
pub use objective::{BatchedObjective, BatchedScratch, BatchedTerms};
pub use posture::{LinearPosture, LinearPostureScratch};
