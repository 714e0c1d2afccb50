//! The data a training run packs once: each sample's scaled network input (`f32`) and its
//! marker poses as 12-number records, the split, the input scaling and the objective.

use fastrod_core::Objective;
use fastrod_core::objective::batched::{BatchedObjective, BatchedScratch, F32x8, F64x4, Lanes};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::options::{TrainOptions, check_options};
use crate::LearnError;
use crate::model::Model;
use crate::sample::TrainingSet;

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

/// What all networks of a run share: the split, the scaling, the objective.
pub struct Setup<'a> {
    pub(super) ctx: Context<'a>,
    pub(super) train_idx: Vec<usize>,
    pub(super) val_idx: Vec<usize>,
    pub(super) template: Model,
    pub(super) eta: f64,
}

impl<'a> Setup<'a> {
    /// Checks the options, draws the split (from `opts.seed`) and fits the input scaling
    /// on the training split.
    ///
    /// # Errors
    /// As [`train`](super::train).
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

/// Mean and standard deviation of each feature over the training split (a feature that
/// does not vary gets std 1).
pub(super) fn feature_scaling(set: &TrainingSet, idx: &[usize]) -> (Vec<f64>, Vec<f64>) {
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
