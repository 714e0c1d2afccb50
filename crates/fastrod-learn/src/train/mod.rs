//! Training without labels: the network is fitted by minimising the reconstruction
//! objective `J` of its own output, with the exact physics gradient as the upstream
//! gradient of the backward pass.
//!
//! Per batch `B` of samples (marker features `f_b`, noisy frames `m_b`):
//! ```text
//! α_b = output_mean + output_std ⊙ MLP_θ((f_b − input_mean)/input_std)
//! ℒ   = 1/|B| Σ_b J(ε̄ + A·α_b; m_b) / (η·N_m)                  (docs/conventions.md §4)
//! ∂ℒ/∂y_b = output_std ⊙ ∂J/∂α_b / (|B|·η·N_m),   ∂J/∂α = Aᵀ ∂J/∂ε   (one reverse sweep)
//! θ ← Adam(θ, ∂ℒ/∂θ)                                              (backward pass)
//! ```
//! as in the reference publication (physics-informed, no labels; `reference/adjoint`
//! §2 for the chain rule through the basis).
//!
//! How it meets the epoch target (80 000 samples, batch 128, BR2 ≤ 0.2 s on one core):
//! - the physics runs on 8 samples at once, one per `f32` lane
//!   ([`BatchedObjective`](fastrod_core::objective::batched::BatchedObjective), AVX2+FMA
//!   when the CPU has it); validation and the noise floor use the same kernel in `f64`
//!   (4 lanes), so reported losses are `f64`;
//! - the network works sample-major with four-row axpys (no reduction across samples);
//! - inputs and marker poses are packed once per run (scaled inputs in `f32`, poses as
//!   12-number records);
//! - the samples of a batch are split over threads kept in lock step for the whole epoch
//!   (one gradient buffer per thread, added in thread order in Adam's pass);
//!   `TrainOptions::seeds = K` trains K networks in parallel instead and keeps the best by
//!   validation loss.
//!
//! The module, by job:
//! - `options`: [`TrainOptions`], [`LrSchedule`] and their checks;
//! - `data`: the packing of a training set for the steps (scaled inputs, pose records,
//!   the split and the scaling, [`Setup`]);
//! - `step`: forward, physics and backward of a chunk of samples (one thread's buffers);
//! - `trainer`: one network in training ([`Trainer`]: epochs, validation, the best epoch);
//! - `threads`: the lock-step threads that share one network's batches;
//! - `stats`: the losses ([`TrainHistory`], [`TrainOutcome`]), the noise floor and the
//!   validation loss;
//! - here: [`train`], the seeds run side by side and the best kept.

mod data;
mod options;
mod stats;
mod step;
mod threads;
mod trainer;

pub use data::Setup;
pub use options::{LrSchedule, TrainOptions};
pub use stats::{TrainHistory, TrainOutcome};
pub use trainer::Trainer;

use rayon::prelude::*;

use crate::LearnError;
use crate::model::TrainingSummary;
use crate::network::Mlp;
use crate::progress::{Progress, ProgressEvent, Stage, report};
use crate::sample::TrainingSet;
use stats::noise_floor;

/// Trains a model on `set` (see the [module documentation](self)).
///
/// The split is drawn from `opts.seed`; each network's initialisation and batch order
/// from its own seed. With one seed the samples of each batch are split over the rayon
/// threads; with several, the networks train in parallel, one thread each.
///
/// # Errors
/// [`LearnError::Option`] for out-of-range options or a set too small to split,
/// [`LearnError::Diverged`] when a loss becomes NaN or infinite.
pub fn train(set: &TrainingSet, opts: &TrainOptions) -> Result<TrainOutcome, LearnError> {
    train_with_progress(set, opts, None)
}

/// [`train`], reporting its progress to `progress` ([`Stage::Training`]: one unit per Adam
/// step of any network, and each network's losses after every epoch).
///
/// # Errors
/// As [`train`].
pub fn train_with_progress(
    set: &TrainingSet,
    opts: &TrainOptions,
    progress: Option<Progress<'_>>,
) -> Result<TrainOutcome, LearnError> {
    let setup = Setup::new(set, opts)?;
    let noise_floor = noise_floor(&setup.ctx, &setup.val_idx);
    let steps_per_epoch = setup.train_idx.len().div_ceil(opts.batch_size);
    let total_steps = (opts.seeds * opts.epochs * steps_per_epoch) as u64;
    report(
        progress,
        ProgressEvent::Start {
            stage: Stage::Training,
            total: total_steps,
        },
    );
    let run = |k: usize, threads: usize| -> Result<(Mlp<f32>, TrainHistory), LearnError> {
        let mut t = Trainer::with_setup(&setup, opts, k, threads)?;
        t.run(opts.epochs, noise_floor, progress)
    };
    let results: Vec<Result<(Mlp<f32>, TrainHistory), LearnError>> = if opts.seeds == 1 {
        vec![run(0, rayon::current_num_threads().max(1))]
    } else {
        (0..opts.seeds).into_par_iter().map(|k| run(k, 1)).collect()
    };
    report(progress, ProgressEvent::Finish);
    let mut nets = Vec::new();
    let mut runs = Vec::new();
    for r in results {
        let (net, h) = r?;
        nets.push(net);
        runs.push(h);
    }
    let kept = (0..runs.len())
        .min_by(|&a, &b| {
            runs[a]
                .best_validation_loss()
                .total_cmp(&runs[b].best_validation_loss())
        })
        .expect("at least one network");
    let h = &runs[kept];
    let mut model = setup.template.clone();
    model.set_network(nets.swap_remove(kept));
    model.set_input_scaling(setup.ctx.input_mean.clone(), setup.ctx.input_std.clone());
    let last_epoch = h.train_loss.len().saturating_sub(steps_per_epoch);
    let last = &h.train_loss[last_epoch..];
    model.set_training(TrainingSummary {
        epochs: opts.epochs,
        batch_size: opts.batch_size,
        learning_rate: opts.learning_rate,
        lr_schedule: opts.lr_schedule,
        eta: setup.eta,
        seed: h.seed,
        seeds: opts.seeds,
        train_samples: setup.train_idx.len(),
        validation_samples: setup.val_idx.len(),
        best_epoch: h.best_epoch,
        validation_loss: h.best_validation_loss(),
        train_loss: last.iter().sum::<f64>() / last.len().max(1) as f64,
        noise_floor,
        noise: [set.noise.position, set.noise.angle],
    });
    model.set_prior(Some(set.prior()));
    Ok(TrainOutcome {
        model,
        runs,
        kept,
        noise_floor,
    })
}
