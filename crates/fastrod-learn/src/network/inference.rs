//! The network laid out for batch-1 inference.

use crate::network::{Mlp, Real};

/// An [`Mlp`] with each weight matrix stored input-major (`Wᵀ`, `in × out`), so that one
/// sample's layer `z = b + Σ_i x_i·W[:, i]` is a sequence of axpys over the outputs, which
/// vectorise (a dot product per output would be a floating-point reduction, which the
/// compiler must keep in order). Compiled for AVX2+FMA when the CPU has it.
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
        let layers = (0..net.layers())
            .map(|l| {
                let (w, b) = net.layer(l);
                let (ni, no) = (net.sizes()[l], net.sizes()[l + 1]);
                let mut wt = vec![T::ZERO; ni * no];
                for o in 0..no {
                    for i in 0..ni {
                        wt[i * no + o] = w[o * ni + i];
                    }
                }
                (wt, b.to_vec())
            })
            .collect();
        InferenceNet {
            sizes: net.sizes().to_vec(),
            layers,
        }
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
        if std::is_x86_feature_detected!("fma") && std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the features the function is compiled for.
            unsafe { forward_fma(self, x, buffers, out) };
            return;
        }
        forward_body::<T, false>(self, x, buffers, out);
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
        z.copy_from_slice(bias);
        for (i, xi) in a[..ni].iter().enumerate() {
            let row = &wt[i * no..(i + 1) * no];
            for (zo, w) in z.iter_mut().zip(row) {
                *zo = w.madd::<F>(*xi, *zo);
            }
        }
        if l != last {
            for v in z.iter_mut() {
                *v = *v / (T::ONE + (-*v).exp_fast());
            }
            std::mem::swap(a, b);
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
    }
}
