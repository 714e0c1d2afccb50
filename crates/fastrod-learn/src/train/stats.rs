//! The statistics of a run: each network's losses, the outcome, the noise floor (the loss
//! at the true coefficients) and the validation loss.

use fastrod_core::objective::batched::{F64x4, Lanes};
use rayon::prelude::*;

use super::data::Context;
use super::step::Chunk;
use crate::model::Model;
use crate::network::InferenceNet;

/// The losses of one network's training (normalised loss `J/(η·N_m)`).
#[derive(Clone, Debug, PartialEq)]
pub struct TrainHistory {
    /// The network's seed.
    pub seed: u64,
    /// Mean loss of every training step (batch), in order.
    pub train_loss: Vec<f64>,
    /// Mean validation loss before training (index 0) and after each epoch.
    pub validation_loss: Vec<f64>,
    /// The epoch with the lowest validation loss (0 = the untrained network).
    pub best_epoch: usize,
    /// Steps per epoch.
    pub steps_per_epoch: usize,
}

impl TrainHistory {
    /// The lowest validation loss.
    #[must_use]
    pub fn best_validation_loss(&self) -> f64 {
        self.validation_loss[self.best_epoch]
    }
}

/// What [`train`](super::train) returns.
#[derive(Clone, Debug)]
pub struct TrainOutcome {
    /// The kept network, ready to save.
    pub model: Model,
    /// Per trained network, its losses; `kept` indexes the model's.
    pub runs: Vec<TrainHistory>,
    /// Index of the kept network in `runs`.
    pub kept: usize,
    /// Mean loss at the true coefficients of the validation samples (the noise floor).
    pub noise_floor: f64,
}

impl TrainOutcome {
    /// The kept network's history.
    #[must_use]
    pub fn history(&self) -> &TrainHistory {
        &self.runs[self.kept]
    }
}

/// Mean `J/(η·N_m)` at the true coefficients (`f64` physics, 4 samples per lane vector).
pub(super) fn noise_floor(ctx: &Context<'_>, idx: &[usize]) -> f64 {
    let lanes = F64x4::LANES;
    let total: f64 = idx
        .par_chunks(1024)
        .map(|c| {
            let mut scratch = ctx.physics64.scratch();
            let mut sum = 0.0;
            for group in c.chunks(lanes) {
                let last = group.len() - 1;
                for l in 0..lanes {
                    let i = group[l.min(last)];
                    scratch.set_coefficients(l, ctx.set.coefficients_of(i));
                    ctx.load_markers(&mut scratch, l, i);
                }
                let terms = ctx.physics64.value(&mut scratch);
                for l in 0..group.len() {
                    sum += terms.value.lane(l) * ctx.scale;
                }
            }
            sum
        })
        .sum();
    total / idx.len() as f64
}

/// Mean validation loss, the samples split over `chunks`; the per-sample losses are
/// summed in sample order, so the mean does not depend on the number of threads.
pub(super) fn validation_loss(
    fast: &InferenceNet<f32>,
    ctx: &Context<'_>,
    chunks: &mut [Chunk<f32>],
    idx: &[usize],
    out: &mut [f64],
) -> f64 {
    let per = idx.len().div_ceil(chunks.len());
    if chunks.len() == 1 {
        chunks[0].losses(fast, ctx, idx, out);
    } else {
        chunks
            .par_iter_mut()
            .zip(idx.par_chunks(per).zip(out.par_chunks_mut(per)))
            .for_each(|(c, (part, out))| c.losses(fast, ctx, part, out));
    }
    out.iter().sum::<f64>() / idx.len() as f64
}
