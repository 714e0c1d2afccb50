//! Training without labels: the network is fitted by minimising the reconstruction
//! objective `J` of its own output, with the exact physics gradient as the upstream
//! gradient of the backward pass.
//!
//! Per batch `B` of samples (marker features `f_b`, noisy frames `m_b`):
//! ```text
//! α_b = output_mean + output_std ⊙ MLP_θ((f_b − input_mean)/input_std)
//! ℒ   = 1/|B| Σ_b J(ε̄ + A·α_b; m_b) / (η·N_m)                  (conventions §4)
//! ∂ℒ/∂y_b = output_std ⊙ ∂J/∂α_b / (|B|·η·N_m),   ∂J/∂α = Aᵀ ∂J/∂ε   (one reverse sweep)
//! θ ← Adam(θ, ∂ℒ/∂θ)                                              (backward pass)
//! ```
//! as in the reference publication (physics-informed, no labels; `reference/adjoint`
//! §2 for the chain rule through the basis).
//!
//! How it meets the epoch target (80 000 samples, batch 128, BR2 ≤ 0.2 s on one core):
//! - the physics runs on 8 samples at once, one per `f32` lane
//!   ([`BatchedObjective`], AVX2+FMA when the CPU has it); validation and the noise floor
//!   use the same kernel in `f64` (4 lanes), so reported losses are `f64`;
//! - the network works sample-major with four-row axpys (no reduction across samples);
//! - inputs and marker poses are packed once per run (scaled inputs in `f32`, poses as
//!   12-number records);
//! - the samples of a batch are split over threads kept in lock step for the whole epoch
//!   (one gradient buffer per thread, added in thread order in Adam's pass);
//!   `TrainOptions::seeds = K` trains K networks in parallel instead and keeps the best by
//!   validation loss.

use std::sync::{Mutex, RwLock};

use fastrod_core::Objective;
use fastrod_core::objective::batched::{BatchedObjective, BatchedScratch, F32x8, F64x4, Lanes};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::LearnError;
use crate::lockstep::{Claims, Lockstep};
use crate::model::{Model, TrainingSummary};
use crate::network::{Adam, BatchScratch, InferenceNet, Mlp, Real};
use crate::progress::{Progress, ProgressEvent, Stage, report};
use crate::sample::TrainingSet;

/// Options of [`train`].
#[derive(Clone, Debug, PartialEq)]
pub struct TrainOptions {
    /// Hidden layer widths. (default: the arm's `reconstruction.hidden_layers`)
    pub hidden: Option<Vec<usize>>,
    /// Passes over the training split. (default: `100`)
    pub epochs: usize,
    /// Samples per Adam step. (default: `128`)
    pub batch_size: usize,
    /// Adam learning rate (the peak rate under a decaying schedule). (default: `1e-3`)
    pub learning_rate: f64,
    /// How the learning rate changes over the epochs. (default: constant)
    pub lr_schedule: LrSchedule,
    /// Fraction of the samples held out for validation. (default: `0.2`)
    pub validation_fraction: f64,
    /// `η` of `J = U + η/2·Φ`. (default: the arm's `reconstruction.eta`, `1e4`)
    pub eta: Option<f64>,
    /// Seed of the split and of the first network; network `k` uses `seed + k`.
    /// (default: `0`)
    pub seed: u64,
    /// Networks to train (in parallel); the best by validation loss is kept. (default: `1`)
    pub seeds: usize,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            hidden: None,
            epochs: 100,
            batch_size: 128,
            learning_rate: 1e-3,
            lr_schedule: LrSchedule::Constant,
            validation_fraction: 0.2,
            eta: None,
            seed: 0,
            seeds: 1,
        }
    }
}

/// The learning rate over the epochs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// The same rate for every epoch (the reference publication's protocol).
    #[default]
    Constant,
    /// Cosine annealing (Loshchilov & Hutter, "SGDR", ICLR 2017, without restarts) from the
    /// peak rate to 1 % of it:
    /// `lr_e = lr·(f + (1 − f)·½(1 + cos(π·(e − 1)/E)))`, `f = 0.01`, epoch `e = 1…E`.
    Cosine,
}

impl LrSchedule {
    /// Floor of the cosine schedule, as a fraction of the peak rate.
    const COSINE_FLOOR: f64 = 0.01;

    /// The learning rate of epoch `epoch` (1-based) of `epochs`, for peak rate `lr`.
    #[must_use]
    pub fn rate(self, lr: f64, epoch: usize, epochs: usize) -> f64 {
        match self {
            LrSchedule::Constant => lr,
            LrSchedule::Cosine => {
                let f = Self::COSINE_FLOOR;
                let phase = (epoch.saturating_sub(1)) as f64 / epochs.max(1) as f64;
                lr * (f + (1.0 - f) * 0.5 * (1.0 + (std::f64::consts::PI * phase).cos()))
            }
        }
    }
}

impl std::str::FromStr for LrSchedule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "constant" => Ok(LrSchedule::Constant),
            "cosine" => Ok(LrSchedule::Cosine),
            other => Err(format!(
                "unknown learning-rate schedule `{other}`; use `constant` or `cosine`"
            )),
        }
    }
}

impl std::fmt::Display for LrSchedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LrSchedule::Constant => "constant",
            LrSchedule::Cosine => "cosine",
        })
    }
}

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

/// What [`train`] returns.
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

/// What every chunk of work reads.
pub(crate) struct Context<'a> {
    pub set: &'a TrainingSet,
    /// `J` and `∂J/∂α` of 8 samples at once in `f32` (training steps of an `f32` network).
    pub physics32: BatchedObjective<F32x8>,
    /// The same in `f64`, 4 samples at once (validation, noise floor, `f64` networks).
    pub physics64: BatchedObjective<F64x4>,
    pub input_mean: Vec<f64>,
    pub input_std: Vec<f64>,
    pub output_mean: Vec<f64>,
    pub output_std: Vec<f64>,
    /// `1/(η·N_m)`.
    pub scale: f64,
    /// Per sample, the network input `(f − input_mean)/input_std` (rounded to `f32`, the
    /// training network's precision), `[sample][feature]`.
    pub inputs: Vec<f32>,
    /// Per sample and marker, the measured pose: position, then `R` row by row (zeros for
    /// an invalid marker). Packed once so that a training step reads one contiguous record
    /// per sample instead of three heap blocks of its `MarkerFrame`.
    pub poses: Vec<[f64; 12]>,
    /// Per sample and marker, whether it is valid.
    pub valid: Vec<bool>,
}

impl<'a> Context<'a> {
    pub fn new(
        set: &'a TrainingSet,
        objective: Objective,
        input: (Vec<f64>, Vec<f64>),
        output: (Vec<f64>, Vec<f64>),
    ) -> Context<'a> {
        let arm = set.basis.arm();
        let map = set.basis.map();
        let (d, nm) = (input.0.len(), arm.marker_count());
        let mut inputs = vec![0.0; set.len() * d];
        inputs.par_chunks_mut(d).enumerate().for_each(|(i, row)| {
            let f = set.features_of(i);
            for (((u, v), m), sd) in row.iter_mut().zip(f).zip(&input.0).zip(&input.1) {
                *u = ((v - m) / sd) as f32;
            }
        });
        let mut poses = vec![[0.0; 12]; set.len() * nm];
        let mut valid = vec![false; set.len() * nm];
        poses
            .par_chunks_mut(nm)
            .zip(valid.par_chunks_mut(nm))
            .zip(&set.frames)
            .for_each(|((p, v), frame)| {
                for (m, (p, v)) in p.iter_mut().zip(v.iter_mut()).enumerate() {
                    *v = frame.valid[m];
                    if *v {
                        let (x, r) = (frame.position[m].0, frame.lab_from_material[m].0);
                        *p = [
                            x[0], x[1], x[2], r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2],
                            r[2][0], r[2][1], r[2][2],
                        ];
                    }
                }
            });
        Context {
            set,
            physics32: BatchedObjective::new(&objective, arm, map),
            physics64: BatchedObjective::new(&objective, arm, map),
            scale: 1.0 / (objective.eta() * arm.marker_count() as f64),
            input_mean: input.0,
            input_std: input.1,
            output_mean: output.0,
            output_std: output.1,
            inputs,
            poses,
            valid,
        }
    }

    /// The measured markers of sample `s` into `lane` of `scratch`.
    #[inline]
    pub fn load_markers<V: Lanes>(&self, scratch: &mut BatchedScratch<V>, lane: usize, s: usize) {
        let nm = self.set.basis.arm().marker_count();
        let (p, v) = (
            &self.poses[s * nm..(s + 1) * nm],
            &self.valid[s * nm..(s + 1) * nm],
        );
        for (m, (p, v)) in p.iter().zip(v).enumerate() {
            scratch.set_pose(lane, m, p, *v);
        }
    }
}

/// A network float type with the lanes its training steps evaluate the physics in: `f32`
/// networks train on `f32` physics, 8 samples per lane vector (conventions: a network may
/// compute in `f32` internally; the validation loss stays `f64`), `f64` networks (gradient
/// checks) on `f64` physics.
pub(crate) trait Physics: Real {
    /// Lane vectors of this float type.
    type Lanes: Lanes<Scalar = Self>;
    /// The batched objective in these lanes.
    fn objective<'c>(ctx: &'c Context<'_>) -> &'c BatchedObjective<Self::Lanes>;
}

impl Physics for f32 {
    type Lanes = F32x8;
    fn objective<'c>(ctx: &'c Context<'_>) -> &'c BatchedObjective<F32x8> {
        &ctx.physics32
    }
}

impl Physics for f64 {
    type Lanes = F64x4;
    fn objective<'c>(ctx: &'c Context<'_>) -> &'c BatchedObjective<F64x4> {
        &ctx.physics64
    }
}

/// Per-thread buffers of a training step or a validation pass.
pub(crate) struct Chunk<T: Physics> {
    pub net: BatchScratch<T>,
    /// Physics of a training step, in the network's precision.
    physics: BatchedScratch<T::Lanes>,
    /// Physics of a validation pass, in `f64`.
    validation: BatchedScratch<F64x4>,
    pub grad: Vec<T>,
}

impl<T: Physics> Chunk<T> {
    pub fn new(net: &Mlp<T>, ctx: &Context<'_>, capacity: usize) -> Chunk<T> {
        Chunk {
            net: BatchScratch::new(net, capacity),
            physics: T::objective(ctx).scratch(),
            validation: ctx.physics64.scratch(),
            grad: vec![T::ZERO; net.params().len()],
        }
    }

    /// The network input of `samples`, `[sample][feature]`:
    /// `u = (f − input_mean)/input_std`.
    fn load_inputs(&mut self, ctx: &Context<'_>, samples: &[usize]) {
        let d = ctx.input_mean.len();
        let input = self.net.input_mut();
        for (row, &s) in input.chunks_exact_mut(d).zip(samples) {
            for (u, v) in row.iter_mut().zip(&ctx.inputs[s * d..(s + 1) * d]) {
                *u = T::from_f64(f64::from(*v));
            }
        }
    }

    /// Forward, physics and backward of `samples`; sets `self.grad` to the gradient of
    /// `weight · Σ_b J_b/(η·N_m)` and returns `Σ_b J_b/(η·N_m)`. `fast` is `net` laid out
    /// for the forward pass.
    ///
    /// The physics runs on lane groups of `T::Lanes::LANES` samples (a partial last group
    /// repeats its last sample in the spare lanes, whose results are dropped):
    /// ```text
    /// α_b = output_mean + output_std ⊙ y_b,   (J_b, ∂J/∂α_b)  by BatchedObjective
    /// ∂ℒ/∂y_b = weight · output_std ⊙ ∂J/∂α_b / (η·N_m)
    /// ```
    pub fn loss_and_gradient(
        &mut self,
        net: &Mlp<T>,
        fast: &InferenceNet<T>,
        ctx: &Context<'_>,
        samples: &[usize],
        weight: f64,
    ) -> f64 {
        let mut grad = std::mem::take(&mut self.grad);
        let loss = self.loss_and_gradient_into(net, fast, ctx, samples, weight, &mut grad);
        self.grad = grad;
        loss
    }

    /// [`loss_and_gradient`](Self::loss_and_gradient) into another gradient buffer.
    pub fn loss_and_gradient_into(
        &mut self,
        net: &Mlp<T>,
        fast: &InferenceNet<T>,
        ctx: &Context<'_>,
        samples: &[usize],
        weight: f64,
        grad: &mut [T],
    ) -> f64 {
        self.load_inputs(ctx, samples);
        fast.forward_batch(&mut self.net, samples.len());
        let physics = T::objective(ctx);
        let lanes = T::Lanes::LANES;
        let (om, os) = (&ctx.output_mean, &ctx.output_std);
        let p = om.len();
        let mut total = 0.0;
        for (g, group) in samples.chunks(lanes).enumerate() {
            let b0 = g * lanes;
            let last = group.len() - 1;
            let y = self.net.output();
            for (j, a) in self.physics.coefficients.iter_mut().enumerate() {
                let (m, sd) = (T::from_f64(om[j]), T::from_f64(os[j]));
                for l in 0..lanes {
                    a.set_lane(l, m + sd * y[(b0 + l.min(last)) * p + j]);
                }
            }
            for l in 0..lanes {
                ctx.load_markers(&mut self.physics, l, group[l.min(last)]);
            }
            let terms = physics.value_and_gradient(&mut self.physics);
            for l in 0..group.len() {
                total += terms.value.lane(l).to_f64() * ctx.scale;
            }
            let up = self.net.output_gradient_mut();
            for (j, dj) in self.physics.gradient.iter().enumerate() {
                let f = T::from_f64(os[j] * ctx.scale * weight);
                for l in 0..group.len() {
                    up[(b0 + l) * p + j] = dj.lane(l) * f;
                }
            }
        }
        grad.fill(T::ZERO);
        net.backward_batch(&mut self.net, samples.len(), grad);
        total
    }

    /// `J_b/(η·N_m)` of each of `samples` into `out`, in batches of the capacity, the
    /// physics in `f64` (`α = output_mean + output_std ⊙ y` widened from the network's
    /// output).
    pub fn losses(
        &mut self,
        fast: &InferenceNet<T>,
        ctx: &Context<'_>,
        samples: &[usize],
        out: &mut [f64],
    ) {
        let cap = self.net.capacity();
        let (om, os) = (&ctx.output_mean, &ctx.output_std);
        let p = om.len();
        let lanes = F64x4::LANES;
        for (batch, out) in samples.chunks(cap).zip(out.chunks_mut(cap)) {
            self.load_inputs(ctx, batch);
            fast.forward_batch(&mut self.net, batch.len());
            let y = self.net.output();
            for (g, (group, out)) in batch.chunks(lanes).zip(out.chunks_mut(lanes)).enumerate() {
                let b0 = g * lanes;
                let last = group.len() - 1;
                for (j, a) in self.validation.coefficients.iter_mut().enumerate() {
                    for l in 0..lanes {
                        let yv = y[(b0 + l.min(last)) * p + j].to_f64();
                        a.set_lane(l, om[j] + os[j] * yv);
                    }
                }
                for l in 0..lanes {
                    ctx.load_markers(&mut self.validation, l, group[l.min(last)]);
                }
                let terms = ctx.physics64.value(&mut self.validation);
                for (l, o) in out.iter_mut().enumerate() {
                    *o = terms.value.lane(l) * ctx.scale;
                }
            }
        }
    }

    /// `Σ_b J_b/(η·N_m)` of `samples` (see [`losses`](Self::losses)), summed in order.
    #[cfg(test)]
    pub fn loss(&mut self, fast: &InferenceNet<T>, ctx: &Context<'_>, samples: &[usize]) -> f64 {
        let mut out = vec![0.0; samples.len()];
        self.losses(fast, ctx, samples, &mut out);
        out.iter().sum()
    }
}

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
    Ok(TrainOutcome {
        model,
        runs,
        kept,
        noise_floor,
    })
}

/// What all networks of a run share: the split, the scaling, the objective.
pub struct Setup<'a> {
    ctx: Context<'a>,
    train_idx: Vec<usize>,
    val_idx: Vec<usize>,
    template: Model,
    eta: f64,
}

impl<'a> Setup<'a> {
    /// Checks the options, draws the split (from `opts.seed`) and fits the input scaling
    /// on the training split.
    ///
    /// # Errors
    /// As [`train`].
    pub fn new(set: &'a TrainingSet, opts: &TrainOptions) -> Result<Setup<'a>, LearnError> {
        check_options(set, opts)?;
        let arm = set.basis.arm();
        let eta = opts.eta.unwrap_or_else(|| arm.eta());
        let n = set.len();
        let n_val = ((n as f64 * opts.validation_fraction).round() as usize).clamp(1, n - 1);
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(opts.seed));
        let val_idx = order.split_off(n - n_val);
        let (input_mean, input_std) = feature_scaling(set, &order);
        let template = Model::new(set.basis.clone(), opts.hidden.as_deref(), opts.seed)?;
        let (m, s) = template.output_scaling();
        let ctx = Context::new(
            set,
            Objective::with_eta(arm, eta),
            (input_mean, input_std),
            (m.to_vec(), s.to_vec()),
        );
        Ok(Setup {
            ctx,
            train_idx: order,
            val_idx,
            template,
            eta,
        })
    }

    /// Training samples.
    #[must_use]
    pub fn train_samples(&self) -> usize {
        self.train_idx.len()
    }
}

/// Pieces a batch is cut into per thread when several threads train one network.
const PIECES_PER_THREAD: usize = 2;

/// One network in training: its weights, Adam state and per-thread buffers.
pub struct Trainer<'s, 'a> {
    setup: &'s Setup<'a>,
    net: Mlp<f32>,
    /// `net` laid out for the forward pass, refreshed after every step.
    fast: InferenceNet<f32>,
    /// Per validation sample, its loss (summed in order: the same total on any number of
    /// threads).
    val_losses: Vec<f64>,
    /// With several threads, the pieces of a batch: gradient and loss of each.
    pieces: Vec<Mutex<(Vec<f32>, f64)>>,
    adam: Adam<f32>,
    /// The peak learning rate and its schedule over the epochs.
    peak_lr: f64,
    lr_schedule: LrSchedule,
    chunks: Vec<Chunk<f32>>,
    order: Vec<usize>,
    rng: ChaCha8Rng,
    threads: usize,
    batch_size: usize,
    seed: u64,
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

    /// [`epoch`](Self::epoch) on `threads` threads kept for the whole epoch. Every step
    /// cuts its batch into [`PIECES_PER_THREAD`] contiguous pieces per thread; the threads
    /// claim pieces one at a time (an atomic counter tagged with the step) and run forward,
    /// physics and backward of each into that piece's gradient buffer, so that a thread
    /// that is slowed down (a loaded machine) leaves its pieces to the others. The calling
    /// thread then adds the pieces' gradients in piece order (the result does not depend
    /// on which thread ran which piece) within Adam's pass and starts the next step. The
    /// threads wait for each other by spinning before they park ([`Lockstep`]), because a
    /// step takes only ~0.1–0.3 ms and waking a sleeping thread (what a thread pool's join
    /// costs once its workers have gone idle) took 20–80 µs per step on a 2-core VM.
    fn epoch_in_lockstep(
        &mut self,
        epoch: usize,
        losses: &mut Vec<f64>,
        progress: Option<Progress<'_>>,
    ) -> Result<(), LearnError> {
        let Trainer {
            setup,
            net,
            fast,
            adam,
            chunks,
            order,
            batch_size,
            pieces,
            ..
        } = self;
        let ctx = &setup.ctx;
        let (order, batch_size, pieces) = (&order[..], *batch_size, &pieces[..]);
        let steps = order.len().div_ceil(batch_size);
        let batch_of =
            |step: usize| &order[step * batch_size..((step + 1) * batch_size).min(order.len())];
        let piece_of = |len: usize, p: usize| {
            let part = len.div_ceil(pieces.len());
            (p * part).min(len)..((p + 1) * part).min(len)
        };
        let claims = Claims::new();
        // run the pieces of `step` that are still free on `chunk`
        let work = |chunk: &mut Chunk<f32>,
                    step: usize,
                    shared: &RwLock<(&mut Mlp<f32>, &mut InferenceNet<f32>)>,
                    sync: &Lockstep| {
            let batch = batch_of(step);
            while let Some(p) = claims.claim(step, pieces.len()) {
                {
                    let guard = shared.read().expect("no panic while held");
                    let mut piece = pieces[p].lock().expect("no panic while held");
                    let (grad, loss) = &mut *piece;
                    *loss = chunk.loss_and_gradient_into(
                        guard.0,
                        guard.1,
                        ctx,
                        &batch[piece_of(batch.len(), p)],
                        1.0 / batch.len() as f64,
                        grad,
                    );
                }
                sync.finish();
            }
        };
        let (first, rest) = chunks.split_first_mut().expect("one chunk per thread");
        let shared = RwLock::new((&mut *net, &mut *fast));
        let sync = Lockstep::new();
        std::thread::scope(|scope| {
            let handles: Vec<_> = rest
                .iter_mut()
                .map(|chunk| {
                    let (sync, shared, work) = (&sync, &shared, &work);
                    scope.spawn(move || {
                        let mut seen = 0;
                        while let Some(step) = sync.next_step(&mut seen) {
                            work(chunk, step, shared, sync);
                        }
                    })
                })
                .collect();
            let _stop = sync.stop_on_drop(&handles);
            for step in 0..steps {
                claims.open(step);
                sync.start(step, &handles);
                work(first, step, &shared, &sync);
                sync.wait_for(pieces.len(), &handles);
                let slots: Vec<_> = pieces
                    .iter()
                    .map(|p| p.lock().expect("no panic while held"))
                    .collect();
                let batch = batch_of(step);
                let loss = slots.iter().map(|s| s.1).sum::<f64>() / batch.len() as f64;
                if !loss.is_finite() {
                    return Err(LearnError::Diverged { epoch, loss });
                }
                let parts: Vec<&[f32]> = slots.iter().map(|s| &s.0[..]).collect();
                let mut guard = shared.write().expect("no panic while held");
                let (net, fast) = &mut *guard;
                adam.step_parts(net.params_mut(), &parts);
                fast.refresh(net);
                drop(guard);
                drop(parts);
                drop(slots);
                losses.push(loss);
                report(progress, ProgressEvent::Advance(1));
            }
            Ok(())
        })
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

    fn run(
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

fn check_options(set: &TrainingSet, opts: &TrainOptions) -> Result<(), LearnError> {
    let opt = |option: &'static str, problem: String| Err(LearnError::Option { option, problem });
    if set.len() < 2 {
        return opt(
            "SampleOptions::count",
            format!(
                "gave {} samples; training needs at least 2 (a training and a validation sample)",
                set.len()
            ),
        );
    }
    if opts.epochs == 0 {
        return opt(
            "TrainOptions::epochs",
            "is 0; train for at least one epoch".into(),
        );
    }
    if opts.batch_size == 0 {
        return opt("TrainOptions::batch_size", "is 0; use e.g. 128".into());
    }
    if opts.seeds == 0 {
        return opt(
            "TrainOptions::seeds",
            "is 0; train at least one network".into(),
        );
    }
    if !(opts.learning_rate.is_finite() && opts.learning_rate > 0.0) {
        return opt(
            "TrainOptions::learning_rate",
            format!(
                "is {}; give a positive learning rate, e.g. 1e-3",
                opts.learning_rate
            ),
        );
    }
    if !(opts.validation_fraction > 0.0 && opts.validation_fraction < 1.0) {
        return opt(
            "TrainOptions::validation_fraction",
            format!(
                "is {}; give a fraction in (0, 1), e.g. 0.2",
                opts.validation_fraction
            ),
        );
    }
    if let Some(eta) = opts.eta
        && !(eta.is_finite() && eta > 0.0)
    {
        return opt(
            "TrainOptions::eta",
            format!("is {eta}; give a positive weight, e.g. 1e4"),
        );
    }
    Ok(())
}

/// Mean and standard deviation of each feature over the training split (a feature that
/// does not vary gets std 1).
fn feature_scaling(set: &TrainingSet, idx: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let d = set.feature_count();
    let mut mean = vec![0.0; d];
    for &i in idx {
        for (m, v) in mean.iter_mut().zip(set.features_of(i)) {
            *m += v;
        }
    }
    mean.iter_mut().for_each(|m| *m /= idx.len() as f64);
    let mut var = vec![0.0; d];
    for &i in idx {
        for ((s, v), m) in var.iter_mut().zip(set.features_of(i)).zip(&mean) {
            *s += (v - m) * (v - m);
        }
    }
    let std = var
        .iter()
        .map(|v| {
            let s = (v / idx.len() as f64).sqrt();
            if s > 1e-9 { s } else { 1.0 }
        })
        .collect();
    (mean, std)
}

/// Mean `J/(η·N_m)` at the true coefficients (`f64` physics, 4 samples per lane vector).
fn noise_floor(ctx: &Context<'_>, idx: &[usize]) -> f64 {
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
fn validation_loss(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};
    use crate::{BasisOptions, SampleOptions, StrainBasis, sample};
    use rand::RngExt;

    /// The basis of a small synthetic dataset of preset `arm_name` (BR2-like modes for
    /// `br2`, random modes otherwise).
    fn small_basis(arm_name: &str) -> StrainBasis {
        let arm = fastrod_core::Arm::preset(arm_name).unwrap();
        let ds = if arm_name == "br2" {
            br2_like(&arm, 8, 10, 1)
        } else {
            random_modes(&arm, 40, 4, OCTOPUS_SCALE, 1)
        };
        StrainBasis::fit_dataset(&ds, &BasisOptions::for_arm(&arm)).unwrap()
    }

    /// `Σ_b J_b/(η·N_m)/B` of a small batch through an `f64` network, its gradient by
    /// the backward pass with the physics gradient upstream, against central differences.
    fn check(arm_name: &str) {
        let basis = small_basis(arm_name);
        let set = sample(
            &basis,
            &SampleOptions {
                count: 6,
                ..SampleOptions::default()
            },
        )
        .unwrap();
        let idx: Vec<usize> = (0..6).collect();
        let (im, is) = feature_scaling(&set, &idx);
        let model = Model::new(basis.clone(), Some(&[12, 8]), 3).unwrap();
        let (om, os) = model.output_scaling();
        let ctx = Context::new(
            &set,
            Objective::new(basis.arm()),
            (im, is),
            (om.to_vec(), os.to_vec()),
        );
        let mut net: Mlp<f64> = model.network().cast();
        // move away from the initialisation so that every layer matters
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for v in net.params_mut() {
            *v += rng.random_range(-0.2..0.2);
        }
        let mut chunk = Chunk::new(&net, &ctx, 6);
        let w = 1.0 / 6.0;
        let loss = |n: &Mlp<f64>, c: &mut Chunk<f64>| c.loss(&InferenceNet::new(n), &ctx, &idx) * w;
        let l0 = chunk.loss_and_gradient(&net, &InferenceNet::new(&net), &ctx, &idx, w) * w;
        assert!((l0 - loss(&net, &mut chunk)).abs() < 1e-12 * l0.abs());
        let g = chunk.grad.clone();
        let count = net.params().len();
        let mut worst: f64 = 0.0;
        let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for _ in 0..40 {
            let k = rng.random_range(0..count);
            let h = 1e-5;
            let mut p = net.clone();
            p.params_mut()[k] += h;
            let mut m = net.clone();
            m.params_mut()[k] -= h;
            let fd = (loss(&p, &mut chunk) - loss(&m, &mut chunk)) / (2.0 * h);
            worst = worst.max((fd - g[k]).abs() / gmax);
        }
        assert!(
            worst < 1e-6,
            "{arm_name}: worst error {worst:e} of max |g| {gmax:e}"
        );
    }

    /// The `f32` physics of a training step against the `f64` physics of validation, for
    /// the same `f32` network: the summed loss to single precision, and the parameter
    /// gradient against the same step of the network in `f64` with `f64` physics.
    fn f32_agrees_with_f64(arm_name: &str) {
        let basis = small_basis(arm_name);
        let count = 100; // twelve full lane groups of eight and a partial one
        let set = sample(
            &basis,
            &SampleOptions {
                count,
                ..SampleOptions::default()
            },
        )
        .unwrap();
        let idx: Vec<usize> = (0..count).collect();
        let (im, is) = feature_scaling(&set, &idx);
        let model = Model::new(basis.clone(), None, 3).unwrap();
        let (om, os) = model.output_scaling();
        let ctx = Context::new(
            &set,
            Objective::new(basis.arm()),
            (im, is),
            (om.to_vec(), os.to_vec()),
        );
        let net = model.network().clone();
        let fast = InferenceNet::new(&net);
        let mut c32 = Chunk::new(&net, &ctx, count);
        let l32 = c32.loss_and_gradient(&net, &fast, &ctx, &idx, 1.0);
        let mut per = vec![0.0; count];
        c32.losses(&fast, &ctx, &idx, &mut per);
        let l64: f64 = per.iter().sum();
        let net64: Mlp<f64> = net.cast();
        let mut c64 = Chunk::new(&net64, &ctx, count);
        let l64b = c64.loss_and_gradient(&net64, &InferenceNet::new(&net64), &ctx, &idx, 1.0);
        let gmax = c64.grad.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let gerr = c32
            .grad
            .iter()
            .zip(&c64.grad)
            .map(|(a, b)| (f64::from(*a) - b).abs())
            .fold(0.0, f64::max)
            / gmax;
        let jerr = (l32 - l64).abs() / l64;
        eprintln!(
            "{arm_name}: f32 physics J {jerr:.1e} from f64 (f64 network: {:.1e}), gradient {gerr:.1e}",
            (l64b - l64).abs() / l64
        );
        assert!(jerr < 1e-5, "{arm_name}: J {jerr:e}");
        assert!(gerr < 1e-3, "{arm_name}: gradient {gerr:e}");
    }

    #[test]
    fn cosine_schedule_runs_from_the_peak_to_one_percent() {
        let (lr, e) = (3e-3, 100);
        assert_eq!(LrSchedule::Constant.rate(lr, 57, e), lr);
        assert!((LrSchedule::Cosine.rate(lr, 1, e) - lr).abs() < 1e-18);
        let mid = LrSchedule::Cosine.rate(lr, e / 2 + 1, e);
        assert!((mid - lr * 0.505).abs() < 1e-15, "{mid}");
        let last = LrSchedule::Cosine.rate(lr, e, e);
        assert!(last > 0.01 * lr && last < 0.011 * lr, "{last}");
        let mut prev = f64::INFINITY;
        for epoch in 1..=e {
            let r = LrSchedule::Cosine.rate(lr, epoch, e);
            assert!(r < prev);
            prev = r;
        }
        assert_eq!("cosine".parse::<LrSchedule>(), Ok(LrSchedule::Cosine));
        assert!(
            "linear"
                .parse::<LrSchedule>()
                .unwrap_err()
                .contains("constant")
        );
    }

    #[test]
    fn f32_training_physics_agrees_with_f64_br2() {
        f32_agrees_with_f64("br2");
    }

    #[test]
    fn f32_training_physics_agrees_with_f64_octopus() {
        f32_agrees_with_f64("octopus");
    }

    #[test]
    fn network_gradient_through_the_physics_matches_finite_differences_br2() {
        check("br2");
    }

    #[test]
    fn network_gradient_through_the_physics_matches_finite_differences_octopus() {
        check("octopus");
    }
}
