//! Dense Cholesky factorisation of small symmetric positive definite systems, in place and
//! without allocation (the `p × p` normal equations of a basis, the `m × m` capacitance
//! matrix of the Woodbury solve).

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
        let d = a[j * n + j] - row_j.iter().map(|v| v * v).sum::<f64>();
        if !(d > 0.0 && d.is_finite()) {
            return Err(NotPositiveDefinite { pivot: j, value: d });
        }
        let l_jj = d.sqrt();
        a[j * n + j] = l_jj;
        let inv = 1.0 / l_jj;
        let (upper, lower) = a.split_at_mut((j + 1) * n);
        let lj = &upper[j * n..j * n + j];
        for row_i in lower.chunks_exact_mut(n) {
            let s = row_i[j] - row_i[..j].iter().zip(lj).map(|(x, y)| x * y).sum::<f64>();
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

/// `A⁻¹` (row-major, symmetric) from the factor of [`factor_in_place`], column by column
/// through `column` (scratch of length `n`).
pub fn inverse_into(l: &[f64], n: usize, column: &mut [f64], out: &mut [f64]) {
    debug_assert_eq!(out.len(), n * n);
    for j in 0..n {
        column.fill(0.0);
        column[j] = 1.0;
        solve_in_place(l, n, column);
        for i in 0..n {
            out[i * n + j] = column[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn refuses_an_indefinite_matrix() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        let e = factor_in_place(&mut a, 2).unwrap_err();
        assert_eq!(e.pivot, 1);
        assert!(e.value < 0.0);
    }
}
