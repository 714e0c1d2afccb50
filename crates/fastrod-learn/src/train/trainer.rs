//! One network in training: its weights, Adam state and per-thread buffers; epochs on
//! one thread (or on [lock-step threads](super::threads)), the validation loss after
//! each, the best epoch's weights kept.

use std::sync::Mutex;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::data::Setup;
use super::options::{LrSchedule, TrainOptions};
use super::stats::{TrainHistory, validation_loss};
use super::step::Chunk;
use super::threads::PIECES_PER_THREAD;
use crate::LearnError;
use crate::model::Model;
use crate::network::{Adam, InferenceNet, Mlp};
use crate::progress::{Progress, ProgressEvent, report};

/// One network in training: its weights, Adam state and per-thread buffers.
pub struct Trainer<'s, 'a> {
    pub(super) setup: &'s Setup<'a>,
    pub(super) net: Mlp<f32>,
    /// `net` laid out for the forward pass, refreshed after every step.
    pub(super) fast: InferenceNet<f32>,
    /// Per validation sample, its loss (summed in order: the same total on any number of
    /// threads).
    pub(super) val_losses: Vec<f64>,
    /// With several threads, the pieces of a batch: gradient and loss of each.
    pub(super) pieces: Vec<Mutex<(Vec<f32>, f64)>>,
    pub(super) adam: Adam<f32>,
    /// The peak learning rate and its schedule over the epochs.
    pub(super) peak_lr: f64,
    pub(super) lr_schedule: LrSchedule,
    pub(super) chunks: Vec<Chunk<f32>>,
    pub(super) order: Vec<usize>,
    pub(super) rng: ChaCha8Rng,
    pub(super) threads: usize,
    pub(super) batch_size: usize,
    pub(super) seed: u64,
}

impl<'s, 'a> Trainer<'s, 'a> {
    /// Network `k` (seed `opts.seed + k`), splitting each batch over `threads` threads of
    /// the current rayon pool.
    ///
    /// # Errors
    /// [`LearnError::Option`] for a zero hidden width.
    pub fn with_setup(
        setup: &'s Setup<'a>,
        opts: &TrainOptions,
        k: usize,
        threads: usize,
    ) -> Result<Trainer<'s, 'a>, LearnError> {
        let seed = opts.seed.wrapping_add(k as u64);
        let net = Model::new(setup.ctx.set.basis.clone(), opts.hidden.as_deref(), seed)?
            .network()
            .clone();
        let threads = threads.max(1);
        let per = opts.batch_size.div_ceil(threads);
        let chunks = (0..threads)
            .map(|_| Chunk::new(&net, &setup.ctx, per))
            .collect();
        Ok(Trainer {
            setup,
            adam: Adam::new(net.params().len(), opts.learning_rate),
            peak_lr: opts.learning_rate,
            lr_schedule: opts.lr_schedule,
            fast: InferenceNet::new(&net),
            val_losses: vec![0.0; setup.val_idx.len()],
            pieces: if threads > 1 {
                (0..threads * PIECES_PER_THREAD)
                    .map(|_| Mutex::new((vec![0.0; net.params().len()], 0.0)))
                    .collect()
            } else {
                Vec::new()
            },
            net,
            chunks,
            order: setup.train_idx.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15),
            threads,
            batch_size: opts.batch_size,
            seed,
        })
    }

    /// The network as trained so far.
    #[must_use]
    pub fn network(&self) -> &Mlp<f32> {
        &self.net
    }

    /// One pass over the (reshuffled) training split: one Adam step per batch. Appends
    /// each step's mean loss to `losses`, and reports each step to `progress`
    /// ([`ProgressEvent::Advance`]).
    ///
    /// # Errors
    /// [`LearnError::Diverged`] when a loss is not finite.
    pub fn epoch(
        &mut self,
        epoch: usize,
        losses: &mut Vec<f64>,
        progress: Option<Progress<'_>>,
    ) -> Result<(), LearnError> {
        self.order.shuffle(&mut self.rng);
        if self.threads > 1 {
            return self.epoch_in_lockstep(epoch, losses, progress);
        }
        let ctx = &self.setup.ctx;
        for batch in self.order.chunks(self.batch_size) {
            let weight = 1.0 / batch.len() as f64;
            let loss = self.chunks[0].loss_and_gradient(&self.net, &self.fast, ctx, batch, weight);
            let loss = loss / batch.len() as f64;
            if !loss.is_finite() {
                return Err(LearnError::Diverged { epoch, loss });
            }
            self.adam.step(self.net.params_mut(), &self.chunks[0].grad);
            self.fast.refresh(&self.net);
            losses.push(loss);
            report(progress, ProgressEvent::Advance(1));
        }
        Ok(())
    }

    /// Mean loss over the validation split.
    pub fn validation_loss(&mut self) -> f64 {
        validation_loss(
            &self.fast,
            &self.setup.ctx,
            &mut self.chunks,
            &self.setup.val_idx,
            &mut self.val_losses,
        )
    }

    pub(super) fn run(
        &mut self,
        epochs: usize,
        noise_floor: f64,
        progress: Option<Progress<'_>>,
    ) -> Result<(Mlp<f32>, TrainHistory), LearnError> {
        let steps_per_epoch = self.setup.train_idx.len().div_ceil(self.batch_size);
        let mut history = TrainHistory {
            seed: self.seed,
            train_loss: Vec::with_capacity(epochs * steps_per_epoch),
            validation_loss: vec![self.validation_loss()],
            best_epoch: 0,
            steps_per_epoch,
        };
        let mut best = self.net.clone();
        for epoch in 1..=epochs {
            self.adam.lr = self.lr_schedule.rate(self.peak_lr, epoch, epochs);
            let before = history.train_loss.len();
            self.epoch(epoch, &mut history.train_loss, progress)?;
            let val = self.validation_loss();
            if !val.is_finite() {
                return Err(LearnError::Diverged { epoch, loss: val });
            }
            history.validation_loss.push(val);
            if val < history.validation_loss[history.best_epoch] {
                history.best_epoch = epoch;
                best.params_mut().copy_from_slice(self.net.params());
            }
            let steps = &history.train_loss[before..];
            report(
                progress,
                ProgressEvent::Epoch {
                    seed: self.seed,
                    epoch,
                    train_loss: steps.iter().sum::<f64>() / steps.len().max(1) as f64,
                    validation_loss: val,
                    noise_floor,
                },
            );
        }
        Ok((best, history))
    }
}
