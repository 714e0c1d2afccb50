//! Small dense linear algebra on slices, in place and without allocation: the dot product
//! (in two summation orders, see [`dot`] and [`dot4`]), `axpy`, the Euclidean norm, and the
//! Cholesky factorisation of symmetric positive definite
//! systems (the `p × p` normal equations of a basis, the `m × m` capacitance matrix of a
//! Woodbury solve). Matrices are row-major `n × n` slices.
//!
//! Written by hand (not `nalgebra`) because these run inside per-frame solver loops on
//! borrowed sub-slices of preallocated buffers, where a matrix type would copy or allocate.

/// `Σ_i a_i·b_i` over the common length, summed left to right: the reference order, which
/// the fixed-width kernels of the map application reproduce bit for bit (use it for short
/// vectors: spans of a basis, the `p` coefficients).
#[inline(always)]
#[must_use]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `Σ_i a_i·b_i` over the common length with four partial sums, `(s₀ + s₁) + (s₂ + s₃)`,
/// then the remainder: a fixed order the compiler vectorises, for long vectors (the rows of
/// the full-strain Jacobian, hundreds of entries), where the left-to-right sum is bound by
/// the latency of one addition after another. (For fewer than four terms it is [`dot`].)
#[inline(always)]
#[must_use]
pub fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `y ← y + a·x` over the common length.
#[inline(always)]
pub fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// The Euclidean norm `|a| = √(a·a)`.
#[inline]
#[must_use]
pub fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// The matrix is not (numerically) positive definite: pivot `pivot` was `value`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotPositiveDefinite {
    /// Row of the failing pivot.
    pub pivot: usize,
    /// The pivot before its square root.
    pub value: f64,
}

/// Factors the row-major `n × n` SPD matrix `a` in place into its lower Cholesky factor
/// `L` (`A = L·Lᵀ`; the strict upper triangle is left as it was):
/// ```text
/// L_jj = √(A_jj − Σ_{k<j} L_jk²),   L_ij = (A_ij − Σ_{k<j} L_ik L_jk) / L_jj   (i > j)
/// ```
///
/// # Errors
/// [`NotPositiveDefinite`] when a pivot is not positive and finite.
pub fn factor_in_place(a: &mut [f64], n: usize) -> Result<(), NotPositiveDefinite> {
    debug_assert_eq!(a.len(), n * n);
    for j in 0..n {
        let row_j = &a[j * n..j * n + j];
        let d = a[j * n + j] - dot(row_j, row_j);
        if !(d > 0.0 && d.is_finite()) {
            return Err(NotPositiveDefinite { pivot: j, value: d });
        }
        let l_jj = d.sqrt();
        a[j * n + j] = l_jj;
        let inv = 1.0 / l_jj;
        let (upper, lower) = a.split_at_mut((j + 1) * n);
        let lj = &upper[j * n..j * n + j];
        for row_i in lower.chunks_exact_mut(n) {
            let s = row_i[j] - dot(&row_i[..j], lj);
            row_i[j] = s * inv;
        }
    }
    Ok(())
}

/// Solves `L·Lᵀ·x = b` in place (`b` becomes `x`) with the factor of [`factor_in_place`].
pub fn solve_in_place(l: &[f64], n: usize, b: &mut [f64]) {
    debug_assert_eq!(b.len(), n);
    // L y = b
    for i in 0..n {
        let row = &l[i * n..i * n + i];
        let mut s = b[i];
        for (x, y) in row.iter().zip(&b[..i]) {
            s -= x * y;
        }
        b[i] = s / l[i * n + i];
    }
    // Lᵀ x = y
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// `A⁻¹` (row-major, symmetric) from the factor `L` of [`factor_in_place`] (`A = L·Lᵀ`), as
/// `A⁻¹ = L⁻ᵀ·L⁻¹ = WᵀW` with `W = L⁻¹` (Golub & Van Loan, *Matrix Computations*, 4th ed.,
/// §4.2.9 and §3.1): `W` by forward substitution into the lower triangle of `out`, then the
/// upper triangle of `WᵀW` over it row by row — `(WᵀW)_ij = Σ_{k ≥ j} W_ki·W_kj` for `i ≤ j`
/// only reads rows `k ≥ j` of `W`, and the diagonal entry of row `i` is written last, after
/// the rest of row `i` no longer needs `W_ii` — and the lower triangle by symmetry: about
/// `n³/3` multiply–adds and `n` divisions, where `n` triangular solve pairs take about `n³`
/// and `2n²` divisions (the filter inverts two `p × p` matrices per frame). The result is
/// exactly symmetric. `column` (length `n`) holds the reciprocal diagonal of `L`.
pub fn inverse_into(l: &[f64], n: usize, column: &mut [f64], out: &mut [f64]) {
    debug_assert_eq!(out.len(), n * n);
    debug_assert!(column.len() >= n);
    let inv_diag = &mut column[..n];
    for (i, d) in inv_diag.iter_mut().enumerate() {
        *d = 1.0 / l[i * n + i];
    }
    // W = L⁻¹: W_ii = 1/L_ii, W_ij = −(Σ_{j ≤ k < i} L_ik·W_kj)/L_ii for j < i
    for i in 0..n {
        for j in 0..i {
            let mut s = 0.0;
            for k in j..i {
                s += l[i * n + k] * out[k * n + j];
            }
            out[i * n + j] = -s * inv_diag[i];
        }
        out[i * n + i] = inv_diag[i];
    }
    // the upper triangle of WᵀW, row by row, the diagonal last
    for i in 0..n {
        for j in i + 1..n {
            let mut s = 0.0;
            for k in j..n {
                s += out[k * n + i] * out[k * n + j];
            }
            out[i * n + j] = s;
        }
        let mut s = 0.0;
        for k in i..n {
            let w = out[k * n + i];
            s += w * w;
        }
        out[i * n + i] = s;
    }
    for i in 0..n {
        for j in 0..i {
            out[i * n + j] = out[j * n + i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_axpy_norm() {
        let a: Vec<f64> = (0..11).map(|i| f64::from(i) - 3.5).collect();
        let b: Vec<f64> = (0..11).map(|i| 0.25 * f64::from(i * i) - 1.0).collect();
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - plain).abs() < 1e-12 * plain.abs());
        // fewer than four terms: the plain sum, bit for bit
        assert_eq!(
            dot(&a[..3], &b[..3]),
            a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        );
        assert_eq!(dot(&a, &b[..2]), a[0] * b[0] + a[1] * b[1]);
        let mut y = b.clone();
        axpy(&mut y, 2.0, &a);
        assert!(
            y.iter()
                .zip(&a)
                .zip(&b)
                .all(|((y, a), b)| *y == b + 2.0 * a)
        );
        assert_eq!(norm(&[3.0, 4.0]), 5.0);
    }

    #[test]
    fn solves_and_inverts_a_spd_system() {
        let n = 7;
        // A = BᵀB + I
        let b: Vec<f64> = (0..n * n)
            .map(|k| ((k * 37 % 11) as f64 - 5.0) / 3.0)
            .collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let rhs: Vec<f64> = (0..n).map(|i| i as f64 - 2.5).collect();
        let mut l = a.clone();
        factor_in_place(&mut l, n).unwrap();
        let mut x = rhs.clone();
        solve_in_place(&l, n, &mut x);
        for i in 0..n {
            let ax: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum();
            assert!((ax - rhs[i]).abs() < 1e-12, "row {i}: {ax} vs {}", rhs[i]);
        }
        let mut inv = vec![0.0; n * n];
        let mut col = vec![0.0; n];
        inverse_into(&l, n, &mut col, &mut inv);
        for i in 0..n {
            for j in 0..n {
                let e: f64 = (0..n).map(|k| a[i * n + k] * inv[k * n + j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((e - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_inverse_is_symmetric_and_inverts_at_every_size() {
        for n in [1usize, 2, 3, 5, 13, 24] {
            // A = BᵀB + n·I, well conditioned, with a pseudo-random B
            let b: Vec<f64> = (0..n * n)
                .map(|k| (((k * 7919 + 13) % 101) as f64 - 50.0) / 25.0)
                .collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>()
                        + if i == j { n as f64 } else { 0.0 };
                }
            }
            let mut l = a.clone();
            factor_in_place(&mut l, n).unwrap();
            let mut inv = vec![f64::NAN; n * n];
            let mut col = vec![f64::NAN; n];
            inverse_into(&l, n, &mut col, &mut inv);
            // against the column-by-column solves
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                solve_in_place(&l, n, &mut e);
                for i in 0..n {
                    assert!(
                        (inv[i * n + j] - e[i]).abs() <= 1e-12 * e[i].abs().max(1e-3),
                        "n = {n}: ({i}, {j}) {} vs {}",
                        inv[i * n + j],
                        e[i]
                    );
                    assert_eq!(inv[i * n + j], inv[j * n + i], "n = {n}: symmetric");
                }
            }
            for i in 0..n {
                for j in 0..n {
                    let e: f64 = (0..n).map(|k| a[i * n + k] * inv[k * n + j]).sum();
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((e - want).abs() < 1e-12, "n = {n}: (A·A⁻¹)_{i}{j} = {e}");
                }
            }
        }
    }

    #[test]
    fn refuses_an_indefinite_matrix() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        let e = factor_in_place(&mut a, 2).unwrap_err();
        assert_eq!(e.pivot, 1);
        assert!(e.value < 0.0);
    }
}
