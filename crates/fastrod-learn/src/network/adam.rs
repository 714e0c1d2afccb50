//! Adam (Kingma & Ba 2015, Algorithm 1), with PyTorch's defaults.

use crate::network::Real;

/// The Adam optimiser over a flat parameter vector:
/// ```text
/// m ← β1·m + (1 − β1)·g,        v ← β2·v + (1 − β2)·g²
/// θ ← θ − lr · (m / (1 − β1ᵗ)) / (√(v / (1 − β2ᵗ)) + ε)
/// ```
/// (`torch.optim.Adam`: `lr = 1e-3`, `β = (0.9, 0.999)`, `ε = 1e-8`).
#[derive(Clone, Debug)]
pub struct Adam<T> {
    /// Learning rate. (default: `1e-3`)
    pub lr: f64,
    /// `β1`. (default: `0.9`)
    pub beta1: f64,
    /// `β2`. (default: `0.999`)
    pub beta2: f64,
    /// `ε`. (default: `1e-8`)
    pub eps: f64,
    m: Vec<T>,
    v: Vec<T>,
    t: u32,
}

impl<T: Real> Adam<T> {
    /// State for `parameters` parameters with learning rate `lr` and PyTorch's other defaults.
    #[must_use]
    pub fn new(parameters: usize, lr: f64) -> Adam<T> {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            m: vec![T::ZERO; parameters],
            v: vec![T::ZERO; parameters],
            t: 0,
        }
    }

    /// Steps taken.
    #[must_use]
    pub fn steps(&self) -> u32 {
        self.t
    }

    /// One step along the gradient `g`.
    ///
    /// # Panics
    /// If `params` and `g` do not have the optimiser's length.
    pub fn step(&mut self, params: &mut [T], g: &[T]) {
        self.step_parts(params, &[g]);
    }

    /// One step along the gradient `Σ_k parts[k]` (added in order, element by element):
    /// the per-thread gradients of a batch, reduced in the same pass as the update.
    ///
    /// # Panics
    /// If `params` or a part does not have the optimiser's length, or there is no part.
    pub fn step_parts(&mut self, params: &mut [T], parts: &[&[T]]) {
        assert_eq!(params.len(), self.m.len(), "parameter count");
        assert!(!parts.is_empty(), "at least one gradient");
        for g in parts {
            assert_eq!(g.len(), self.m.len(), "gradient length");
        }
        self.t += 1;
        let k = Coefficients {
            b1: T::from_f64(self.beta1),
            b2: T::from_f64(self.beta2),
            c1: T::from_f64(1.0 / (1.0 - self.beta1.powi(self.t as i32))),
            c2: T::from_f64(1.0 / (1.0 - self.beta2.powi(self.t as i32))),
            lr: T::from_f64(self.lr),
            eps: T::from_f64(self.eps),
        };
        #[cfg(target_arch = "x86_64")]
        if fastrod_core::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for.
            unsafe { step_avx(&k, params, parts, &mut self.m, &mut self.v) };
            return;
        }
        step_body(&k, params, parts, &mut self.m, &mut self.v);
    }
}

struct Coefficients<T> {
    b1: T,
    b2: T,
    c1: T,
    c2: T,
    lr: T,
    eps: T,
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn step_avx<T: Real>(
    k: &Coefficients<T>,
    params: &mut [T],
    parts: &[&[T]],
    m: &mut [T],
    v: &mut [T],
) {
    step_body(k, params, parts, m, v);
}

/// The update, in blocks of 256 parameters so that the gradient parts are summed into a
/// small buffer that stays in L1 (and every loop vectorises: no FMA contraction, the same
/// roundings on every build).
#[inline(always)]
fn step_body<T: Real>(
    k: &Coefficients<T>,
    params: &mut [T],
    parts: &[&[T]],
    m: &mut [T],
    v: &mut [T],
) {
    const BLOCK: usize = 256;
    let mut g = [T::ZERO; BLOCK];
    for (start, ((p, m), v)) in (0..params.len()).step_by(BLOCK).zip(
        params
            .chunks_mut(BLOCK)
            .zip(m.chunks_mut(BLOCK))
            .zip(v.chunks_mut(BLOCK)),
    ) {
        let g = &mut g[..p.len()];
        g.copy_from_slice(&parts[0][start..start + p.len()]);
        for part in &parts[1..] {
            for (gi, x) in g.iter_mut().zip(&part[start..start + p.len()]) {
                *gi += *x;
            }
        }
        for (((p, gi), m), v) in p
            .iter_mut()
            .zip(g.iter())
            .zip(m.iter_mut())
            .zip(v.iter_mut())
        {
            *m = k.b1 * *m + (T::ONE - k.b1) * *gi;
            *v = k.b2 * *v + (T::ONE - k.b2) * *gi * *gi;
            *p -= k.lr * (*m * k.c1) / ((*v * k.c2).sqrt() + k.eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_lr() {
        // m̂ = g, v̂ = g² on the first step: Δθ = −lr·g/(|g| + ε) ≈ −lr·sign(g)
        let mut adam = Adam::<f64>::new(3, 1e-3);
        let mut p = vec![1.0, -2.0, 0.5];
        adam.step(&mut p, &[4.0, -0.1, 1e-3]);
        assert!((p[0] - (1.0 - 1e-3)).abs() < 1e-10);
        assert!((p[1] - (-2.0 + 1e-3)).abs() < 1e-9);
        assert!((p[2] - (0.5 - 1e-3 * 1e-3 / (1e-3 + 1e-8))).abs() < 1e-12);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut adam = Adam::<f64>::new(2, 0.05);
        let mut p = vec![3.0, -2.0];
        for _ in 0..2000 {
            let g = [2.0 * (p[0] - 1.0), 20.0 * (p[1] + 0.5)];
            adam.step(&mut p, &g);
        }
        assert!(
            (p[0] - 1.0).abs() < 1e-3 && (p[1] + 0.5).abs() < 1e-3,
            "{p:?}"
        );
    }
}
