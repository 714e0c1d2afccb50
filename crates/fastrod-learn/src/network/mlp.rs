//! A multilayer perceptron with SiLU hidden layers, its batched forward and backward pass.
//!
//! ```text
//! a_0 = x,   z_l = W_l a_{l−1} + b_l,   a_l = silu(z_l) = z_l·σ(z_l)   (hidden layers)
//! y   = W_L a_{L−1} + b_L                                              (linear output)
//! ```
//! Backward, for an upstream gradient `δ_L = ∂ℒ/∂y` (Rumelhart, Hinton & Williams 1986):
//! ```text
//! ∂ℒ/∂W_l = δ_l a_{l−1}ᵀ,   ∂ℒ/∂b_l = δ_l,   δ_{l−1} = (W_lᵀ δ_l) ⊙ silu'(z_{l−1})
//! silu'(z) = σ(z)·(1 + z·(1 − σ(z))) = σ + a·(1 − σ)
//! ```
//! Weights are PyTorch's `nn.Linear` layout (`W_l` is `out × in`, row-major), so the
//! parameters load into `nn.Sequential(Linear, SiLU, Linear, SiLU, Linear)` unchanged.
//! The batched passes hold activations transposed, `[feature][sample]`, so every inner
//! loop runs over the samples of a batch and vectorises.

use rand::Rng;
use rand_distr::{Distribution, Uniform};

use crate::network::Real;

/// The network: layer widths and one flat parameter vector
/// `[W_0, b_0, W_1, b_1, …]` (the order of PyTorch's `state_dict`).
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp<T> {
    sizes: Vec<usize>,
    params: Vec<T>,
}

/// `σ(z) = 1/(1 + e^{−z})`.
#[inline(always)]
pub(crate) fn sigmoid<T: Real>(z: T) -> T {
    T::ONE / (T::ONE + (-z).exp_fast())
}

impl<T: Real> Mlp<T> {
    /// A network with all parameters zero; `sizes = [inputs, hidden…, outputs]`.
    ///
    /// # Panics
    /// If there are fewer than two sizes or a size is zero.
    #[must_use]
    pub fn zeros(sizes: &[usize]) -> Mlp<T> {
        assert!(
            sizes.len() >= 2,
            "a network has an input and an output size"
        );
        assert!(sizes.iter().all(|s| *s > 0), "layer sizes must be positive");
        let count = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
        Mlp {
            sizes: sizes.to_vec(),
            params: vec![T::ZERO; count],
        }
    }

    /// PyTorch's default initialisation of `nn.Linear` (Kaiming uniform with `a = √5`):
    /// every weight and bias of a layer with `fan_in` inputs drawn from
    /// `U(−1/√fan_in, 1/√fan_in)`.
    #[must_use]
    pub fn pytorch_default<R: Rng + ?Sized>(sizes: &[usize], rng: &mut R) -> Mlp<T> {
        let mut m = Mlp::zeros(sizes);
        for l in 0..m.layers() {
            let bound = 1.0 / (m.sizes[l] as f64).sqrt();
            let u = Uniform::new_inclusive(-bound, bound).expect("finite bound");
            let (w, b) = m.layer_mut(l);
            for v in w.iter_mut().chain(b.iter_mut()) {
                *v = T::from_f64(u.sample(rng));
            }
        }
        m
    }

    /// From layer widths and a flat parameter vector.
    ///
    /// # Errors
    /// A message when the parameter count does not fit the sizes.
    pub fn from_params(sizes: &[usize], params: Vec<T>) -> Result<Mlp<T>, String> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(format!("invalid layer sizes {sizes:?}"));
        }
        let m = Mlp::<T>::zeros(sizes);
        if m.params.len() != params.len() {
            return Err(format!(
                "layer sizes {sizes:?} need {} parameters, got {}",
                m.params.len(),
                params.len()
            ));
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            params,
        })
    }

    /// Layer widths `[inputs, hidden…, outputs]`.
    #[must_use]
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Number of linear layers.
    #[must_use]
    pub fn layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Inputs.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    /// Outputs.
    #[must_use]
    pub fn outputs(&self) -> usize {
        *self.sizes.last().expect("≥ 2 sizes")
    }

    /// Widest layer.
    #[must_use]
    pub fn widest(&self) -> usize {
        *self.sizes.iter().max().expect("≥ 2 sizes")
    }

    /// All parameters, flat.
    #[must_use]
    pub fn params(&self) -> &[T] {
        &self.params
    }

    /// All parameters, flat, mutable.
    pub fn params_mut(&mut self) -> &mut [T] {
        &mut self.params
    }

    fn offset(&self, l: usize) -> usize {
        self.sizes[..=l]
            .windows(2)
            .take(l)
            .map(|w| w[0] * w[1] + w[1])
            .sum()
    }

    /// `(W_l, b_l)`: weight `out × in` row-major, bias `out`.
    #[must_use]
    pub fn layer(&self, l: usize) -> (&[T], &[T]) {
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        let off = self.offset(l);
        let (w, rest) = self.params[off..].split_at(i * o);
        (w, &rest[..o])
    }

    /// `(W_l, b_l)`, mutable.
    pub fn layer_mut(&mut self, l: usize) -> (&mut [T], &mut [T]) {
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        let off = self.offset(l);
        let (w, rest) = self.params[off..].split_at_mut(i * o);
        (w, &mut rest[..o])
    }

    /// The same network in another float type.
    #[must_use]
    pub fn cast<U: Real>(&self) -> Mlp<U> {
        Mlp {
            sizes: self.sizes.clone(),
            params: self
                .params
                .iter()
                .map(|v| U::from_f64(v.to_f64()))
                .collect(),
        }
    }

    /// Forward pass of one sample into `out`, using `buffers` (two vectors of at least
    /// [`widest`](Self::widest) entries). Allocation-free.
    ///
    /// # Panics
    /// If `x`, `out` or the buffers have the wrong length.
    pub fn forward_one(&self, x: &[T], buffers: &mut [Vec<T>; 2], out: &mut [T]) {
        assert_eq!(x.len(), self.inputs(), "network input size");
        assert_eq!(out.len(), self.outputs(), "network output size");
        let [a, b] = buffers;
        a[..x.len()].copy_from_slice(x);
        let last = self.layers() - 1;
        for l in 0..=last {
            let (w, bias) = self.layer(l);
            let (ni, no) = (self.sizes[l], self.sizes[l + 1]);
            let input = &a[..ni];
            let dst = if l == last { &mut *out } else { &mut b[..no] };
            for (o, d) in dst.iter_mut().enumerate() {
                let row = &w[o * ni..(o + 1) * ni];
                let mut s = bias[o];
                for (wi, xi) in row.iter().zip(input) {
                    s += *wi * *xi;
                }
                *d = if l == last { s } else { s * sigmoid(s) };
            }
            if l != last {
                std::mem::swap(a, b);
            }
        }
    }
}

/// Buffers of the batched passes for batches of up to `capacity` samples, sample-major
/// (`[sample][feature]`, row stride = the layer's width), so that every inner loop of the
/// forward pass, of `δ` and of `∂ℒ/∂W` is an axpy along a layer (no reduction across
/// samples, which the compiler could not vectorise).
#[derive(Clone, Debug)]
pub struct BatchScratch<T> {
    capacity: usize,
    /// Layer widths.
    pub(crate) sizes: Vec<usize>,
    /// Per layer `l = 0..=L`, the activations `a_l` (`a_0` is the input, `a_L` the output `y`).
    pub(crate) act: Vec<Vec<T>>,
    /// Per hidden layer, `σ(z_l)`.
    pub(crate) sig: Vec<Vec<T>>,
    /// Two `δ` buffers of the widest layer.
    delta: [Vec<T>; 2],
}

impl<T: Real> BatchScratch<T> {
    /// Buffers for `net` and batches of up to `capacity` samples.
    #[must_use]
    pub fn new(net: &Mlp<T>, capacity: usize) -> BatchScratch<T> {
        let s = net.sizes();
        BatchScratch {
            capacity,
            sizes: s.to_vec(),
            act: s.iter().map(|w| vec![T::ZERO; w * capacity]).collect(),
            sig: s[1..s.len() - 1]
                .iter()
                .map(|w| vec![T::ZERO; w * capacity])
                .collect(),
            delta: [
                vec![T::ZERO; net.widest() * capacity],
                vec![T::ZERO; net.widest() * capacity],
            ],
        }
    }

    /// Largest batch.
    #[must_use]
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The input `[sample][feature]` (row stride = inputs): fill before the forward pass.
    pub fn input_mut(&mut self) -> &mut [T] {
        &mut self.act[0]
    }

    /// The output `y` `[sample][output]` (row stride = outputs) after the forward pass.
    #[must_use]
    pub fn output(&self) -> &[T] {
        self.act.last().expect("layers")
    }

    /// The upstream gradient buffer `δ_L` `[sample][output]` (row stride = outputs): fill
    /// before the backward pass.
    pub fn output_gradient_mut(&mut self) -> &mut [T] {
        let p = *self.sizes.last().expect("layers");
        &mut self.delta[0][..p * self.capacity]
    }
}

impl<T: Real> Mlp<T> {
    /// Backward pass after [`InferenceNet::forward_batch`](crate::network::InferenceNet::forward_batch)
    /// of this network: adds `∂ℒ/∂θ` to `grad` (one entry per parameter) for the upstream
    /// gradient in [`BatchScratch::output_gradient_mut`]. Overwrites the `δ` buffers.
    ///
    /// # Panics
    /// If `grad` has the wrong length, `batch` exceeds the capacity or the scratch was made
    /// for another architecture.
    pub fn backward_batch(&self, s: &mut BatchScratch<T>, batch: usize, grad: &mut [T]) {
        assert!(batch <= s.capacity, "batch larger than the scratch");
        assert_eq!(s.sizes, self.sizes, "scratch made for another network");
        assert_eq!(grad.len(), self.params.len(), "one gradient per parameter");
        #[cfg(target_arch = "x86_64")]
        if fastrod_core::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for.
            unsafe { backward_batch_fma(self, s, batch, grad) };
            return;
        }
        backward_batch_body::<T, false>(self, s, batch, grad);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn backward_batch_fma<T: Real>(
    m: &Mlp<T>,
    s: &mut BatchScratch<T>,
    batch: usize,
    grad: &mut [T],
) {
    backward_batch_body::<T, true>(m, s, batch, grad);
}

/// `y += a₀x₀ + a₁x₁ + a₂x₂ + a₃x₃` (in that order), elementwise: four rows per pass over
/// `y`, so that each element is loaded and stored once per four products.
#[inline(always)]
pub(crate) fn axpy4<T: Real, const F: bool>(y: &mut [T], a: [T; 4], x: [&[T]; 4]) {
    let n = y.len();
    let (x0, x1, x2, x3) = (&x[0][..n], &x[1][..n], &x[2][..n], &x[3][..n]);
    for ((((yo, v0), v1), v2), v3) in y.iter_mut().zip(x0).zip(x1).zip(x2).zip(x3) {
        *yo = v3.madd::<F>(
            a[3],
            v2.madd::<F>(a[2], v1.madd::<F>(a[1], v0.madd::<F>(a[0], *yo))),
        );
    }
}

/// `y += a·x`, elementwise.
#[inline(always)]
pub(crate) fn axpy<T: Real, const F: bool>(y: &mut [T], a: T, x: &[T]) {
    let n = y.len();
    for (yo, v) in y.iter_mut().zip(&x[..n]) {
        *yo = v.madd::<F>(a, *yo);
    }
}

/// `y += Σ_k a_k·rows(k)` for `k = 0..a.len()`, in order, four at a time.
#[inline(always)]
pub(crate) fn axpy_rows<'r, T: Real, const F: bool>(
    y: &mut [T],
    a: &[T],
    rows: impl Fn(usize) -> &'r [T],
) {
    let mut k = 0;
    while k + 4 <= a.len() {
        axpy4::<T, F>(
            y,
            [a[k], a[k + 1], a[k + 2], a[k + 3]],
            [rows(k), rows(k + 1), rows(k + 2), rows(k + 3)],
        );
        k += 4;
    }
    while k < a.len() {
        axpy::<T, F>(y, a[k], rows(k));
        k += 1;
    }
}

#[inline(always)]
fn backward_batch_body<T: Real, const F: bool>(
    m: &Mlp<T>,
    s: &mut BatchScratch<T>,
    batch: usize,
    grad: &mut [T],
) {
    let [d_cur, d_prev] = &mut s.delta;
    let mut coeff = [T::ZERO; 4];
    for l in (0..m.layers()).rev() {
        let (ni, no) = (m.sizes[l], m.sizes[l + 1]);
        let off = m.offset(l);
        let (w, _) = m.layer(l);
        let (gw, gb) = grad[off..off + ni * no + no].split_at_mut(ni * no);
        let input = &s.act[l];
        // ∂ℒ/∂b_l = Σ_b δ_b
        for d in d_cur[..batch * no].chunks_exact(no) {
            for (g, v) in gb.iter_mut().zip(d) {
                *g += *v;
            }
        }
        // ∂ℒ/∂W_l = Σ_b δ_b a_bᵀ: row o gains Σ_b δ_b[o]·a_b, four samples per pass
        let mut b = 0;
        while b + 4 <= batch {
            let rows = [
                &input[b * ni..(b + 1) * ni],
                &input[(b + 1) * ni..(b + 2) * ni],
                &input[(b + 2) * ni..(b + 3) * ni],
                &input[(b + 3) * ni..(b + 4) * ni],
            ];
            for (o, g) in gw.chunks_exact_mut(ni).enumerate() {
                for (k, c) in coeff.iter_mut().enumerate() {
                    *c = d_cur[(b + k) * no + o];
                }
                axpy4::<T, F>(g, coeff, rows);
            }
            b += 4;
        }
        while b < batch {
            let row = &input[b * ni..(b + 1) * ni];
            for (o, g) in gw.chunks_exact_mut(ni).enumerate() {
                axpy::<T, F>(g, d_cur[b * no + o], row);
            }
            b += 1;
        }
        if l == 0 {
            break;
        }
        // δ_{l−1} = (W_lᵀ δ_l) ⊙ silu'(z_{l−1}): per sample, the rows of W_l weighted by δ
        let sig = &s.sig[l - 1];
        for b in 0..batch {
            let dp = &mut d_prev[b * ni..(b + 1) * ni];
            dp.fill(T::ZERO);
            let d = &d_cur[b * no..(b + 1) * no];
            axpy_rows::<T, F>(dp, d, |o| &w[o * ni..(o + 1) * ni]);
            let sg = &sig[b * ni..(b + 1) * ni];
            let a = &input[b * ni..(b + 1) * ni];
            for ((pb, sv), av) in dp.iter_mut().zip(sg).zip(a) {
                *pb *= *sv + *av * (T::ONE - *sv);
            }
        }
        std::mem::swap(d_cur, d_prev);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::InferenceNet;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// An independent forward pass: plain nested loops over explicit matrices.
    fn naive(m: &Mlp<f64>, x: &[f64]) -> Vec<f64> {
        let mut a = x.to_vec();
        for l in 0..m.layers() {
            let (w, b) = m.layer(l);
            let (ni, no) = (m.sizes()[l], m.sizes()[l + 1]);
            let mut z: Vec<f64> = (0..no)
                .map(|o| b[o] + (0..ni).map(|i| w[o * ni + i] * a[i]).sum::<f64>())
                .collect();
            if l + 1 < m.layers() {
                z = z.iter().map(|v| v / (1.0 + (-v).exp())).collect();
            }
            a = z;
        }
        a
    }

    fn net(rng: &mut ChaCha8Rng) -> Mlp<f64> {
        Mlp::pytorch_default(&[7, 5, 4, 3], rng)
    }

    #[test]
    fn init_is_bounded_by_one_over_sqrt_fan_in() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let m = Mlp::<f32>::pytorch_default(&[27, 32, 16, 9], &mut rng);
        assert_eq!(m.params().len(), 27 * 32 + 32 + 32 * 16 + 16 + 16 * 9 + 9);
        for l in 0..3 {
            let bound = 1.0 / (m.sizes()[l] as f32).sqrt();
            let (w, b) = m.layer(l);
            let max = w.iter().chain(b).fold(0.0f32, |a, v| a.max(v.abs()));
            assert!(
                max <= bound && max > 0.8 * bound,
                "layer {l}: {max} vs {bound}"
            );
        }
    }

    #[test]
    fn forward_one_and_batch_match_the_naive_pass() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let m = net(&mut rng);
        let mut s = BatchScratch::new(&m, 6);
        let xs: Vec<Vec<f64>> = (0..5)
            .map(|_| (0..7).map(|_| rng.random_range(-2.0..2.0)).collect())
            .collect();
        for (b, x) in xs.iter().enumerate() {
            s.input_mut()[b * 7..(b + 1) * 7].copy_from_slice(x);
        }
        InferenceNet::new(&m).forward_batch(&mut s, 5);
        let mut buffers = [vec![0.0; m.widest()], vec![0.0; m.widest()]];
        let mut out = vec![0.0; 3];
        for (b, x) in xs.iter().enumerate() {
            let want = naive(&m, x);
            m.forward_one(x, &mut buffers, &mut out);
            for o in 0..3 {
                assert!((out[o] - want[o]).abs() < 1e-14);
                assert!((s.output()[b * 3 + o] - want[o]).abs() < 1e-14);
            }
        }
    }

    use rand::RngExt;

    #[test]
    fn backward_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let m = net(&mut rng);
        let batch = 6;
        let xs: Vec<Vec<f64>> = (0..batch)
            .map(|_| (0..7).map(|_| rng.random_range(-2.0..2.0)).collect())
            .collect();
        let c: Vec<Vec<f64>> = (0..batch)
            .map(|_| (0..3).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        // ℒ = Σ_b c_b · y_b + ½|y_b|²  ⇒  δ = c + y
        let loss = |m: &Mlp<f64>| -> f64 {
            xs.iter()
                .zip(&c)
                .map(|(x, cb)| {
                    let y = naive(m, x);
                    y.iter()
                        .zip(cb)
                        .map(|(yv, cv)| cv * yv + 0.5 * yv * yv)
                        .sum::<f64>()
                })
                .sum()
        };
        let mut s = BatchScratch::new(&m, batch);
        for (b, x) in xs.iter().enumerate() {
            s.input_mut()[b * 7..(b + 1) * 7].copy_from_slice(x);
        }
        InferenceNet::new(&m).forward_batch(&mut s, batch);
        let y = s.output().to_vec();
        for b in 0..batch {
            for o in 0..3 {
                s.output_gradient_mut()[b * 3 + o] = c[b][o] + y[b * 3 + o];
            }
        }
        let mut g = vec![0.0; m.params().len()];
        m.backward_batch(&mut s, batch, &mut g);
        let h = 1e-6;
        let mut worst: f64 = 0.0;
        for (k, gk) in g.iter().enumerate() {
            let mut mp = m.clone();
            mp.params_mut()[k] += h;
            let mut mm = m.clone();
            mm.params_mut()[k] -= h;
            let fd = (loss(&mp) - loss(&mm)) / (2.0 * h);
            worst = worst.max((fd - gk).abs() / (1.0 + fd.abs()));
        }
        assert!(worst < 1e-7, "worst relative error {worst}");
    }
}
