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
        assert_eq!(params.len(), self.m.len(), "parameter count");
        assert_eq!(g.len(), self.m.len(), "gradient length");
        self.t += 1;
        let (b1, b2) = (T::from_f64(self.beta1), T::from_f64(self.beta2));
        let c1 = T::from_f64(1.0 / (1.0 - self.beta1.powi(self.t as i32)));
        let c2 = T::from_f64(1.0 / (1.0 - self.beta2.powi(self.t as i32)));
        let lr = T::from_f64(self.lr);
        let eps = T::from_f64(self.eps);
        for (((p, gi), m), v) in params
            .iter_mut()
            .zip(g)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            *m = b1 * *m + (T::ONE - b1) * *gi;
            *v = b2 * *v + (T::ONE - b2) * *gi * *gi;
            *p -= lr * (*m * c1) / ((*v * c2).sqrt() + eps);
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
