//! The network laid out for the forward pass: one sample (inference) or a batch (training).

use crate::network::mlp::{BatchScratch, axpy_rows, sigmoid};
use crate::network::{Mlp, Real};

/// An [`Mlp`] with each weight matrix stored input-major (`Wᵀ`, `in × out`), so that one
/// sample's layer `z = b + Σ_i x_i·W[:, i]` is a sequence of axpys over the outputs, four
/// inputs per pass, which vectorise (a dot product per output would be a floating-point
/// reduction, which the compiler must keep in order). Compiled for AVX2+FMA when the CPU
/// has it. Hand-written because the per-frame latency target (network + posture ≤ 6 µs for
/// the octopus' 72 → 128 → 64 → 24 network) leaves no room for a general matrix library's
/// dispatch, and the training epoch runs the same pass on every sample.
#[derive(Clone, Debug, PartialEq)]
pub struct InferenceNet<T> {
    sizes: Vec<usize>,
    /// Per layer, `Wᵀ` row-major (`in × out`) and `b`.
    layers: Vec<(Vec<T>, Vec<T>)>,
}

impl<T: Real> InferenceNet<T> {
    /// The layout of `net`.
    #[must_use]
    pub fn new(net: &Mlp<T>) -> InferenceNet<T> {
        let mut n = InferenceNet {
            sizes: net.sizes().to_vec(),
            layers: net
                .sizes()
                .windows(2)
                .map(|w| (vec![T::ZERO; w[0] * w[1]], vec![T::ZERO; w[1]]))
                .collect(),
        };
        n.refresh(net);
        n
    }

    /// Copies the weights of `net` (same architecture) in place, e.g. after an optimiser
    /// step. Allocation-free.
    ///
    /// # Panics
    /// If `net` has another architecture.
    pub fn refresh(&mut self, net: &Mlp<T>) {
        assert_eq!(net.sizes(), self.sizes, "another architecture");
        for (l, (wt, bias)) in self.layers.iter_mut().enumerate() {
            let (w, b) = net.layer(l);
            let (ni, no) = (self.sizes[l], self.sizes[l + 1]);
            // contiguous stores, strided loads
            for (i, row) in wt.chunks_exact_mut(no).enumerate() {
                for (o, v) in row.iter_mut().enumerate() {
                    *v = w[o * ni + i];
                }
            }
            bias.copy_from_slice(b);
        }
    }

    /// Layer widths.
    #[must_use]
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Forward pass of one sample; `buffers` are two vectors of at least the widest layer.
    /// Agrees with [`Mlp::forward_one`] to round-off. Allocation-free.
    ///
    /// # Panics
    /// If `x`, `out` or the buffers have the wrong length.
    pub fn forward(&self, x: &[T], buffers: &mut [Vec<T>; 2], out: &mut [T]) {
        assert_eq!(x.len(), self.sizes[0], "network input size");
        assert_eq!(out.len(), *self.sizes.last().expect("sizes"), "output size");
        #[cfg(target_arch = "x86_64")]
        if fastrod_core::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for.
            unsafe { forward_fma(self, x, buffers, out) };
            return;
        }
        forward_body::<T, false>(self, x, buffers, out);
    }

    /// Forward pass of the first `batch` samples of `s`'s input (`[sample][feature]`),
    /// keeping what [`Mlp::backward_batch`] needs. Agrees with [`forward`](Self::forward)
    /// sample by sample (the same operations in the same order). Allocation-free.
    ///
    /// # Panics
    /// If `batch` exceeds the capacity of `s` or `s` was made for another architecture.
    pub fn forward_batch(&self, s: &mut BatchScratch<T>, batch: usize) {
        assert!(batch <= s.capacity(), "batch larger than the scratch");
        #[cfg(target_arch = "x86_64")]
        if fastrod_core::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for.
            unsafe { forward_batch_fma(self, s, batch) };
            return;
        }
        forward_batch_body::<T, false>(self, s, batch);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_fma<T: Real>(
    n: &InferenceNet<T>,
    x: &[T],
    buffers: &mut [Vec<T>; 2],
    out: &mut [T],
) {
    forward_body::<T, true>(n, x, buffers, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_batch_fma<T: Real>(n: &InferenceNet<T>, s: &mut BatchScratch<T>, batch: usize) {
    forward_batch_body::<T, true>(n, s, batch);
}

/// `z = b + Wᵀx` of one layer and one sample:
/// ```text
/// z_o = b_o + Σ_i x_i·Wᵀ[i][o]      (i in order, four rows of Wᵀ per pass over z)
/// ```
#[inline(always)]
fn layer<T: Real, const F: bool>(wt: &[T], bias: &[T], x: &[T], z: &mut [T]) {
    let no = z.len();
    z.copy_from_slice(bias);
    axpy_rows::<T, F>(z, x, |i| &wt[i * no..(i + 1) * no]);
}

#[inline(always)]
fn forward_body<T: Real, const F: bool>(
    n: &InferenceNet<T>,
    x: &[T],
    buffers: &mut [Vec<T>; 2],
    out: &mut [T],
) {
    let [a, b] = buffers;
    a[..x.len()].copy_from_slice(x);
    let last = n.layers.len() - 1;
    for (l, (wt, bias)) in n.layers.iter().enumerate() {
        let (ni, no) = (n.sizes[l], n.sizes[l + 1]);
        let z = if l == last { &mut *out } else { &mut b[..no] };
        layer::<T, F>(wt, bias, &a[..ni], z);
        if l != last {
            for v in z.iter_mut() {
                *v = *v * sigmoid(*v);
            }
            std::mem::swap(a, b);
        }
    }
}

#[inline(always)]
fn forward_batch_body<T: Real, const F: bool>(
    n: &InferenceNet<T>,
    s: &mut BatchScratch<T>,
    batch: usize,
) {
    assert_eq!(s.sizes, n.sizes, "scratch made for another network");
    let last = n.layers.len() - 1;
    for (l, (wt, bias)) in n.layers.iter().enumerate() {
        let (ni, no) = (n.sizes[l], n.sizes[l + 1]);
        let (before, after) = s.act.split_at_mut(l + 1);
        let input = &before[l][..batch * ni];
        let out = &mut after[0][..batch * no];
        for (x, z) in input.chunks_exact(ni).zip(out.chunks_exact_mut(no)) {
            layer::<T, F>(wt, bias, x, z);
        }
        if l != last {
            let sg = &mut s.sig[l][..batch * no];
            for (zb, sb) in out.iter_mut().zip(sg.iter_mut()) {
                let sv = sigmoid(*zb);
                *sb = sv;
                *zb *= sv;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn agrees_with_the_row_major_pass() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let m = Mlp::<f32>::pytorch_default(&[72, 128, 64, 24], &mut rng);
        let fast = InferenceNet::new(&m);
        let x: Vec<f32> = (0..72).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut buf = [vec![0.0; 128], vec![0.0; 128]];
        let (mut a, mut b) = (vec![0.0; 24], vec![0.0; 24]);
        m.forward_one(&x, &mut buf, &mut a);
        fast.forward(&x, &mut buf, &mut b);
        for (u, v) in a.iter().zip(&b) {
            assert!((u - v).abs() < 1e-5 * (1.0 + u.abs()), "{u} vs {v}");
        }
        // the batched pass is the same pass, sample by sample
        let mut s = BatchScratch::new(&m, 3);
        for b in 0..3 {
            for (u, v) in s.input_mut()[b * 72..(b + 1) * 72].iter_mut().zip(&x) {
                *u = v * (1.0 + b as f32);
            }
        }
        fast.forward_batch(&mut s, 3);
        for b in 0..3 {
            let xb: Vec<f32> = x.iter().map(|v| v * (1.0 + b as f32)).collect();
            fast.forward(&xb, &mut buf, &mut a);
            assert_eq!(&s.output()[b * 24..(b + 1) * 24], &a[..]);
        }
    }
}
