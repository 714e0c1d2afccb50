//! Three-vectors and 3×3 matrices over `f64`, written by hand.
//!
//! The rod recursions touch one 3-vector and one 3×3 rotation per element, hundreds of
//! times per frame, so these are plain `Copy` arrays on the stack with `#[inline]`
//! operators: no allocation, no dispatch, and a layout the compiler can keep in registers.
//! (nalgebra's fixed-size types would do as well for speed; owning the type keeps the
//! core free of a large dependency and lets the batched kernels of the learning layer use
//! the same row-major layout.)

use core::ops::{Add, AddAssign, Index, IndexMut, Mul, MulAssign, Neg, Sub, SubAssign};

use serde::{Deserialize, Serialize};

/// A 3-vector, `[x, y, z]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Vec3(pub [f64; 3]);

/// A 3×3 matrix, row-major: `m.0[i][j]` is row `i`, column `j`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Mat3(pub [[f64; 3]; 3]);

impl Vec3 {
    /// The zero vector.
    pub const ZERO: Vec3 = Vec3([0.0; 3]);
    /// Unit vector `e1`.
    pub const X: Vec3 = Vec3([1.0, 0.0, 0.0]);
    /// Unit vector `e2`.
    pub const Y: Vec3 = Vec3([0.0, 1.0, 0.0]);
    /// Unit vector `e3`.
    pub const Z: Vec3 = Vec3([0.0, 0.0, 1.0]);

    /// `[x, y, z]`.
    #[inline(always)]
    #[must_use]
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Vec3([x, y, z])
    }

    /// Dot product `a·b`.
    #[inline(always)]
    #[must_use]
    pub fn dot(self, b: Vec3) -> f64 {
        self.0[0] * b.0[0] + self.0[1] * b.0[1] + self.0[2] * b.0[2]
    }

    /// Cross product `a × b`.
    #[inline(always)]
    #[must_use]
    pub fn cross(self, b: Vec3) -> Vec3 {
        let a = self.0;
        let b = b.0;
        Vec3([
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ])
    }

    /// Squared Euclidean norm `|a|²`.
    #[inline(always)]
    #[must_use]
    pub fn norm_squared(self) -> f64 {
        self.dot(self)
    }

    /// Euclidean norm `|a|`.
    #[inline(always)]
    #[must_use]
    pub fn norm(self) -> f64 {
        self.norm_squared().sqrt()
    }

    /// Largest absolute component.
    #[inline]
    #[must_use]
    pub fn max_abs(self) -> f64 {
        self.0[0].abs().max(self.0[1].abs()).max(self.0[2].abs())
    }

    /// `a / |a|`; the zero vector stays zero.
    #[inline]
    #[must_use]
    pub fn normalized(self) -> Vec3 {
        let n = self.norm();
        if n > 0.0 { self * (1.0 / n) } else { self }
    }

    /// Outer product `a bᵀ`.
    #[inline(always)]
    #[must_use]
    pub fn outer(self, b: Vec3) -> Mat3 {
        let a = self.0;
        let b = b.0;
        Mat3([
            [a[0] * b[0], a[0] * b[1], a[0] * b[2]],
            [a[1] * b[0], a[1] * b[1], a[1] * b[2]],
            [a[2] * b[0], a[2] * b[1], a[2] * b[2]],
        ])
    }

    /// Whether every component is finite.
    #[inline]
    #[must_use]
    pub fn is_finite(self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
}

impl Mat3 {
    /// The identity.
    pub const IDENTITY: Mat3 = Mat3([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    /// The zero matrix.
    pub const ZERO: Mat3 = Mat3([[0.0; 3]; 3]);

    /// The matrix with columns `c0, c1, c2`.
    #[inline(always)]
    #[must_use]
    pub fn from_columns(c0: Vec3, c1: Vec3, c2: Vec3) -> Mat3 {
        Mat3([
            [c0.0[0], c1.0[0], c2.0[0]],
            [c0.0[1], c1.0[1], c2.0[1]],
            [c0.0[2], c1.0[2], c2.0[2]],
        ])
    }

    /// The matrix with rows `r0, r1, r2`.
    #[inline(always)]
    #[must_use]
    pub fn from_rows(r0: Vec3, r1: Vec3, r2: Vec3) -> Mat3 {
        Mat3([r0.0, r1.0, r2.0])
    }

    /// `diag(d)`.
    #[inline(always)]
    #[must_use]
    pub fn from_diagonal(d: Vec3) -> Mat3 {
        Mat3([[d.0[0], 0.0, 0.0], [0.0, d.0[1], 0.0], [0.0, 0.0, d.0[2]]])
    }

    /// Column `j`.
    #[inline(always)]
    #[must_use]
    pub fn column(&self, j: usize) -> Vec3 {
        Vec3([self.0[0][j], self.0[1][j], self.0[2][j]])
    }

    /// Row `i`.
    #[inline(always)]
    #[must_use]
    pub fn row(&self, i: usize) -> Vec3 {
        Vec3(self.0[i])
    }

    /// The diagonal.
    #[inline(always)]
    #[must_use]
    pub fn diagonal(&self) -> Vec3 {
        Vec3([self.0[0][0], self.0[1][1], self.0[2][2]])
    }

    /// `Mᵀ`.
    #[inline(always)]
    #[must_use]
    pub fn transpose(&self) -> Mat3 {
        let m = &self.0;
        Mat3([
            [m[0][0], m[1][0], m[2][0]],
            [m[0][1], m[1][1], m[2][1]],
            [m[0][2], m[1][2], m[2][2]],
        ])
    }

    /// `tr M`.
    #[inline(always)]
    #[must_use]
    pub fn trace(&self) -> f64 {
        self.0[0][0] + self.0[1][1] + self.0[2][2]
    }

    /// `Mᵀ v`, without forming the transpose.
    #[inline(always)]
    #[must_use]
    pub fn transpose_mul_vec(&self, v: Vec3) -> Vec3 {
        let m = &self.0;
        let v = v.0;
        Vec3([
            m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
            m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
            m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
        ])
    }

    /// `Aᵀ B`, without forming the transpose.
    #[inline(always)]
    #[must_use]
    pub fn transpose_mul(&self, b: &Mat3) -> Mat3 {
        let a = &self.0;
        let b = &b.0;
        let mut out = [[0.0; 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = a[0][i] * b[0][j] + a[1][i] * b[1][j] + a[2][i] * b[2][j];
            }
        }
        Mat3(out)
    }

    /// Frobenius inner product `⟨A, B⟩ = Σ A_ij B_ij`.
    #[inline(always)]
    #[must_use]
    pub fn frobenius_dot(&self, b: &Mat3) -> f64 {
        let mut s = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                s += self.0[i][j] * b.0[i][j];
            }
        }
        s
    }

    /// Squared Frobenius norm `‖M‖²_F`.
    #[inline(always)]
    #[must_use]
    pub fn frobenius_norm_squared(&self) -> f64 {
        self.frobenius_dot(self)
    }

    /// Determinant.
    #[inline]
    #[must_use]
    pub fn determinant(&self) -> f64 {
        self.row(0).dot(self.row(1).cross(self.row(2)))
    }

    /// Largest absolute entry.
    #[inline]
    #[must_use]
    pub fn max_abs(&self) -> f64 {
        self.0.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()))
    }

    /// Whether every entry is finite.
    #[inline]
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.0.iter().flatten().all(|v| v.is_finite())
    }

    /// `max_ij |(MᵀM − I)_ij|` together with `|det M − 1|`: how far `M` is from a rotation.
    #[must_use]
    pub fn orthonormality_error(&self) -> f64 {
        let g = self.transpose_mul(self);
        let mut e = 0.0_f64;
        for i in 0..3 {
            for j in 0..3 {
                let target = if i == j { 1.0 } else { 0.0 };
                e = e.max((g.0[i][j] - target).abs());
            }
        }
        e.max((self.determinant() - 1.0).abs())
    }
}

impl Index<usize> for Vec3 {
    type Output = f64;
    #[inline(always)]
    fn index(&self, i: usize) -> &f64 {
        &self.0[i]
    }
}

impl IndexMut<usize> for Vec3 {
    #[inline(always)]
    fn index_mut(&mut self, i: usize) -> &mut f64 {
        &mut self.0[i]
    }
}

impl Add for Vec3 {
    type Output = Vec3;
    #[inline(always)]
    fn add(self, b: Vec3) -> Vec3 {
        Vec3([self.0[0] + b.0[0], self.0[1] + b.0[1], self.0[2] + b.0[2]])
    }
}

impl AddAssign for Vec3 {
    #[inline(always)]
    fn add_assign(&mut self, b: Vec3) {
        *self = *self + b;
    }
}

impl Sub for Vec3 {
    type Output = Vec3;
    #[inline(always)]
    fn sub(self, b: Vec3) -> Vec3 {
        Vec3([self.0[0] - b.0[0], self.0[1] - b.0[1], self.0[2] - b.0[2]])
    }
}

impl SubAssign for Vec3 {
    #[inline(always)]
    fn sub_assign(&mut self, b: Vec3) {
        *self = *self - b;
    }
}

impl Neg for Vec3 {
    type Output = Vec3;
    #[inline(always)]
    fn neg(self) -> Vec3 {
        Vec3([-self.0[0], -self.0[1], -self.0[2]])
    }
}

impl Mul<f64> for Vec3 {
    type Output = Vec3;
    #[inline(always)]
    fn mul(self, s: f64) -> Vec3 {
        Vec3([self.0[0] * s, self.0[1] * s, self.0[2] * s])
    }
}

impl Mul<Vec3> for f64 {
    type Output = Vec3;
    #[inline(always)]
    fn mul(self, v: Vec3) -> Vec3 {
        v * self
    }
}

impl MulAssign<f64> for Vec3 {
    #[inline(always)]
    fn mul_assign(&mut self, s: f64) {
        *self = *self * s;
    }
}

impl Index<(usize, usize)> for Mat3 {
    type Output = f64;
    #[inline(always)]
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        &self.0[i][j]
    }
}

impl IndexMut<(usize, usize)> for Mat3 {
    #[inline(always)]
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        &mut self.0[i][j]
    }
}

impl Mul<Vec3> for Mat3 {
    type Output = Vec3;
    #[inline(always)]
    fn mul(self, v: Vec3) -> Vec3 {
        let m = &self.0;
        let v = v.0;
        Vec3([
            m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
        ])
    }
}

impl Mul<Vec3> for &Mat3 {
    type Output = Vec3;
    #[inline(always)]
    fn mul(self, v: Vec3) -> Vec3 {
        *self * v
    }
}

impl Mul for Mat3 {
    type Output = Mat3;
    #[inline(always)]
    fn mul(self, b: Mat3) -> Mat3 {
        let a = &self.0;
        let b = &b.0;
        let mut out = [[0.0; 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
            }
        }
        Mat3(out)
    }
}

impl Mul<&Mat3> for &Mat3 {
    type Output = Mat3;
    #[inline(always)]
    fn mul(self, b: &Mat3) -> Mat3 {
        *self * *b
    }
}

impl Mul<f64> for Mat3 {
    type Output = Mat3;
    #[inline(always)]
    fn mul(self, s: f64) -> Mat3 {
        let mut out = self;
        for row in out.0.iter_mut() {
            for v in row.iter_mut() {
                *v *= s;
            }
        }
        out
    }
}

impl Add for Mat3 {
    type Output = Mat3;
    #[inline(always)]
    fn add(self, b: Mat3) -> Mat3 {
        let mut out = self;
        for i in 0..3 {
            for j in 0..3 {
                out.0[i][j] += b.0[i][j];
            }
        }
        out
    }
}

impl AddAssign for Mat3 {
    #[inline(always)]
    fn add_assign(&mut self, b: Mat3) {
        *self = *self + b;
    }
}

impl Sub for Mat3 {
    type Output = Mat3;
    #[inline(always)]
    fn sub(self, b: Mat3) -> Mat3 {
        let mut out = self;
        for i in 0..3 {
            for j in 0..3 {
                out.0[i][j] -= b.0[i][j];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_match_index_definitions() {
        let a = Mat3([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 10.0]]);
        let b = Mat3([[0.5, -1.0, 2.0], [3.0, 0.0, 1.0], [-2.0, 1.0, 4.0]]);
        let v = Vec3::new(1.0, -2.0, 0.5);
        let ab = a * b;
        for i in 0..3 {
            for j in 0..3 {
                let want: f64 = (0..3).map(|k| a.0[i][k] * b.0[k][j]).sum();
                assert_eq!(ab.0[i][j], want);
            }
            assert_eq!((a * v)[i], a.row(i).dot(v));
            assert_eq!(a.transpose_mul_vec(v)[i], a.column(i).dot(v));
        }
        assert_eq!(a.transpose_mul(&b), a.transpose() * b);
        assert!((a.determinant() - (-3.0)).abs() < 1e-12);
        assert_eq!(Vec3::X.cross(Vec3::Y), Vec3::Z);
        assert_eq!(Mat3::from_columns(a.column(0), a.column(1), a.column(2)), a);
    }
}

/// Kernels generic over fused multiply–add.
///
/// Rust never contracts `a·b + c` into an FMA on its own, and `f64::mul_add` without the
/// `fma` target feature is a slow library call. The hot loops are therefore written once
/// over `madd::<F>` and compiled twice: `F = true` inside `#[target_feature(enable =
/// "avx2,fma")]` functions chosen at run time, `F = false` for any x86-64 or other CPU. The
/// two agree to round-off.
pub mod fused {
    use super::{Mat3, Vec3};

    /// `a·b + c`, fused when `F`.
    #[inline(always)]
    #[must_use]
    pub fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
        if F { a.mul_add(b, c) } else { a * b + c }
    }

    /// `A·B`.
    #[inline(always)]
    #[must_use]
    pub fn mat_mul<const F: bool>(a: &Mat3, b: &Mat3) -> Mat3 {
        let (a, b) = (&a.0, &b.0);
        let mut out = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                out[i][j] = madd::<F>(
                    a[i][2],
                    b[2][j],
                    madd::<F>(a[i][1], b[1][j], a[i][0] * b[0][j]),
                );
            }
        }
        Mat3(out)
    }

    /// `A·v`.
    #[inline(always)]
    #[must_use]
    pub fn mat_vec<const F: bool>(a: &Mat3, v: Vec3) -> Vec3 {
        let (a, v) = (&a.0, v.0);
        Vec3(core::array::from_fn(|i| {
            madd::<F>(a[i][2], v[2], madd::<F>(a[i][1], v[1], a[i][0] * v[0]))
        }))
    }

    /// `Aᵀ·v`.
    #[inline(always)]
    #[must_use]
    pub fn mat_t_vec<const F: bool>(a: &Mat3, v: Vec3) -> Vec3 {
        let (a, v) = (&a.0, v.0);
        Vec3(core::array::from_fn(|i| {
            madd::<F>(a[2][i], v[2], madd::<F>(a[1][i], v[1], a[0][i] * v[0]))
        }))
    }

    /// `a × b`.
    #[inline(always)]
    #[must_use]
    pub fn cross<const F: bool>(a: Vec3, b: Vec3) -> Vec3 {
        let (a, b) = (a.0, b.0);
        Vec3([
            madd::<F>(a[1], b[2], -(a[2] * b[1])),
            madd::<F>(a[2], b[0], -(a[0] * b[2])),
            madd::<F>(a[0], b[1], -(a[1] * b[0])),
        ])
    }
}

/// Runs `$body::<true>(args)` inside an `avx2,fma` function when the CPU has them
/// ([`cpu::has_avx2_fma`](crate::cpu::has_avx2_fma)), else `$body::<false>(args)`.
#[macro_export]
#[doc(hidden)]
macro_rules! dispatch_fma {
    ($name:ident, $body:ident, ($($arg:ident : $ty:ty),*) -> $ret:ty) => {
        #[inline]
        fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                unsafe fn fused($($arg: $ty),*) -> $ret {
                    $body::<true>($($arg),*)
                }
                if $crate::cpu::has_avx2_fma() {
                    // SAFETY: the CPU has the features `fused` is compiled for.
                    return unsafe { fused($($arg),*) };
                }
            }
            $body::<false>($($arg),*)
        }
    };
}
