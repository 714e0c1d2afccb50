//! One training step's work on a chunk of samples (one thread's buffers): the network's
//! forward pass, the physics `J` and `∂J/∂α` in SIMD lanes, and the backward pass; and
//! the per-sample validation losses in `f64`.

use fastrod_core::objective::batched::{BatchedObjective, BatchedScratch, F32x8, F64x4, Lanes};

use super::data::Context;
use crate::network::{BatchScratch, InferenceNet, Mlp, Real};

/// A network float type with the lanes its training steps evaluate the physics in: `f32`
/// networks train on `f32` physics, 8 samples per lane vector (docs/conventions.md: a network may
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;
    use crate::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};
    use crate::train::data::{Context, feature_scaling};
    use crate::{BasisOptions, SampleOptions, StrainBasis, sample};
    use fastrod_core::Objective;
    use rand::RngExt;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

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
