//! Lane vectors: one value per sample of a batch, operated on together.
//!
//! Two layers:
//! - storage, the public [`F32x8`] and [`F64x4`]: 32-byte arrays a caller fills lane by lane;
//! - arithmetic, the crate's [`Compute`] types the kernels are written over: [`Plain`]
//!   (lane-wise loops over the array, any CPU) and, on x86-64, [`Avx8`] / [`Avx4`] (one
//!   `ymm` register, AVX and FMA intrinsics), used only inside `avx2,fma` functions chosen
//!   at run time.
//!
//! Why not arrays alone: LLVM splits a `[f32; 8]` carried around a loop (the rod's frame,
//! the costates) into eight scalars and rebuilds vectors lane by lane with shuffles; a
//! register type keeps every loop-carried value in one register, which is what the
//! training-epoch target needs (the kernel ran 3× slower on arrays).

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// The scalar type of a lane vector: `f32` or `f64`.
pub trait LaneScalar:
    Copy
    + Default
    + Debug
    + PartialOrd
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Terms of the Taylor polynomials of the Rodrigues coefficients (`t^k/(2k+1)!` and
    /// the like) that reach this precision for `θ² ≤ 0.01` and for `θ² ≤ 0.25`.
    const SERIES_TERMS: [usize; 2];
    /// From `f64` (rounded to nearest).
    fn from_f64(v: f64) -> Self;
    /// To `f64` (exact).
    fn to_f64(self) -> f64;
}

impl LaneScalar for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    // below 2^-24 after 3 terms for t ≤ 0.01, after 5 for t ≤ 0.25
    const SERIES_TERMS: [usize; 2] = [3, 5];
    #[inline(always)]
    fn from_f64(v: f64) -> f32 {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

impl LaneScalar for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    // as in `so3::rodrigues_coefficients`
    const SERIES_TERMS: [usize; 2] = [6, 9];
    #[inline(always)]
    fn from_f64(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

pub(crate) mod sealed {
    /// Implemented by [`F32x8`](super::F32x8) and [`F64x4`](super::F64x4) only: the
    /// run-time choice of the kernel build for each storage type.
    pub trait Sealed {
        /// The batched evaluation (see `objective.rs`).
        fn evaluate<const GRAD: bool>(
            o: &crate::objective::batched::BatchedObjective<Self>,
            s: &mut crate::objective::batched::BatchedScratch<Self>,
            portable: bool,
        ) -> crate::objective::batched::BatchedTerms<Self>
        where
            Self: super::Lanes;
    }
}

/// A vector of [`LANES`](Lanes::LANES) scalars in memory, one per sample: the type the
/// batched objective's inputs and outputs are given in (`F32x8` or `F64x4`).
pub trait Lanes:
    sealed::Sealed + Copy + Default + Debug + PartialEq + Send + Sync + 'static
{
    /// The scalar of a lane.
    type Scalar: LaneScalar;
    /// Number of lanes.
    const LANES: usize;
    /// Every lane `v`.
    fn splat(v: Self::Scalar) -> Self;
    /// All zeros.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(Self::Scalar::ZERO)
    }
    /// Lane `i`.
    fn lane(&self, i: usize) -> Self::Scalar;
    /// Sets lane `i`.
    fn set_lane(&mut self, i: usize, v: Self::Scalar);
    /// Sum of the lanes in `f64`.
    #[inline]
    fn sum_f64(&self) -> f64 {
        (0..Self::LANES).map(|i| self.lane(i).to_f64()).sum()
    }
}

/// Arithmetic on lane vectors: what the kernels are written over.
pub trait Compute:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
{
    /// The storage type.
    type Store: Lanes;
    /// From memory.
    fn load(v: Self::Store) -> Self;
    /// To memory.
    fn store(self) -> Self::Store;
    /// Every lane `v`.
    fn splat(v: <Self::Store as Lanes>::Scalar) -> Self;
    /// Every lane `v`, rounded to the scalar.
    #[inline(always)]
    fn splat_f64(v: f64) -> Self {
        Self::splat(<<Self::Store as Lanes>::Scalar as LaneScalar>::from_f64(v))
    }
    /// All zeros.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat_f64(0.0)
    }
    /// `self·b + c` per lane (one rounding on the FMA build).
    fn madd(self, b: Self, c: Self) -> Self;
    /// The largest lane, in `f64`.
    fn max_lane(self) -> f64;
}

macro_rules! storage {
    ($name:ident, $t:ty, $n:literal, $doc:literal) => {
        #[doc = $doc]
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        #[repr(C, align(32))]
        pub struct $name(pub [$t; $n]);

        impl Lanes for $name {
            type Scalar = $t;
            const LANES: usize = $n;
            #[inline(always)]
            fn splat(v: $t) -> $name {
                $name([v; $n])
            }
            #[inline(always)]
            fn lane(&self, i: usize) -> $t {
                self.0[i]
            }
            #[inline(always)]
            fn set_lane(&mut self, i: usize, v: $t) {
                self.0[i] = v;
            }
        }

        impl Add for Plain<$name> {
            type Output = Self;
            #[inline(always)]
            fn add(self, b: Self) -> Self {
                let mut o = self.0.0;
                for i in 0..$n {
                    o[i] += b.0.0[i];
                }
                Plain($name(o))
            }
        }
        impl Sub for Plain<$name> {
            type Output = Self;
            #[inline(always)]
            fn sub(self, b: Self) -> Self {
                let mut o = self.0.0;
                for i in 0..$n {
                    o[i] -= b.0.0[i];
                }
                Plain($name(o))
            }
        }
        impl Mul for Plain<$name> {
            type Output = Self;
            #[inline(always)]
            fn mul(self, b: Self) -> Self {
                let mut o = self.0.0;
                for i in 0..$n {
                    o[i] *= b.0.0[i];
                }
                Plain($name(o))
            }
        }
        impl Neg for Plain<$name> {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                let mut o = self.0.0;
                for v in &mut o {
                    *v = -*v;
                }
                Plain($name(o))
            }
        }
        impl AddAssign for Plain<$name> {
            #[inline(always)]
            fn add_assign(&mut self, b: Self) {
                *self = *self + b;
            }
        }
        impl SubAssign for Plain<$name> {
            #[inline(always)]
            fn sub_assign(&mut self, b: Self) {
                *self = *self - b;
            }
        }
        impl Compute for Plain<$name> {
            type Store = $name;
            #[inline(always)]
            fn load(v: $name) -> Self {
                Plain(v)
            }
            #[inline(always)]
            fn store(self) -> $name {
                self.0
            }
            #[inline(always)]
            fn splat(v: $t) -> Self {
                Plain($name([v; $n]))
            }
            #[inline(always)]
            fn madd(self, b: Self, c: Self) -> Self {
                let mut o = c.0.0;
                for i in 0..$n {
                    o[i] = self.0.0[i] * b.0.0[i] + c.0.0[i];
                }
                Plain($name(o))
            }
            #[inline(always)]
            fn max_lane(self) -> f64 {
                let mut m = self.0.0[0];
                for v in &self.0.0[1..] {
                    m = if *v > m { *v } else { m };
                }
                f64::from(m)
            }
        }
    };
}

/// Lane-wise loops over the storage array: the portable build (any CPU).
#[derive(Clone, Copy, Debug)]
pub struct Plain<V>(pub V);

storage!(F32x8, f32, 8, "Eight `f32` lanes (one AVX register).");
storage!(F64x4, f64, 4, "Four `f64` lanes (one AVX register).");

#[cfg(target_arch = "x86_64")]
pub use avx::{Avx4, Avx8};

/// The AVX register types. Their operations are AVX/FMA intrinsics: values of these types
/// are created and used only inside functions compiled with `avx2,fma` and entered after
/// the run-time check (see `objective.rs`), which is what makes the `unsafe` blocks sound.
#[cfg(target_arch = "x86_64")]
mod avx {
    use core::arch::x86_64::*;
    use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

    use super::{Compute, F32x8, F64x4};

    macro_rules! avx {
        ($name:ident, $reg:ty, $store:ident, $t:ty,
         $add:ident, $sub:ident, $mul:ident, $xor:ident, $set1:ident, $fmadd:ident,
         $load:ident, $storeu:ident, $doc:literal) => {
            #[doc = $doc]
            #[derive(Clone, Copy, Debug)]
            pub struct $name(pub $reg);

            impl Add for $name {
                type Output = Self;
                #[inline(always)]
                fn add(self, b: Self) -> Self {
                    // SAFETY: only reached inside `avx2,fma` code (module documentation).
                    $name(unsafe { $add(self.0, b.0) })
                }
            }
            impl Sub for $name {
                type Output = Self;
                #[inline(always)]
                fn sub(self, b: Self) -> Self {
                    // SAFETY: as above.
                    $name(unsafe { $sub(self.0, b.0) })
                }
            }
            impl Mul for $name {
                type Output = Self;
                #[inline(always)]
                fn mul(self, b: Self) -> Self {
                    // SAFETY: as above.
                    $name(unsafe { $mul(self.0, b.0) })
                }
            }
            impl Neg for $name {
                type Output = Self;
                #[inline(always)]
                fn neg(self) -> Self {
                    // SAFETY: as above.
                    $name(unsafe { $xor(self.0, $set1(-0.0)) })
                }
            }
            impl AddAssign for $name {
                #[inline(always)]
                fn add_assign(&mut self, b: Self) {
                    *self = *self + b;
                }
            }
            impl SubAssign for $name {
                #[inline(always)]
                fn sub_assign(&mut self, b: Self) {
                    *self = *self - b;
                }
            }
            impl Compute for $name {
                type Store = $store;
                #[inline(always)]
                fn load(v: $store) -> Self {
                    // SAFETY: as above; `v.0` holds exactly one register of lanes.
                    $name(unsafe { $load(v.0.as_ptr()) })
                }
                #[inline(always)]
                fn store(self) -> $store {
                    let mut o = $store::default();
                    // SAFETY: as above; `o.0` holds exactly one register of lanes.
                    unsafe { $storeu(o.0.as_mut_ptr(), self.0) };
                    o
                }
                #[inline(always)]
                fn splat(v: $t) -> Self {
                    // SAFETY: as above.
                    $name(unsafe { $set1(v) })
                }
                #[inline(always)]
                fn madd(self, b: Self, c: Self) -> Self {
                    // SAFETY: as above.
                    $name(unsafe { $fmadd(self.0, b.0, c.0) })
                }
                #[inline(always)]
                fn max_lane(self) -> f64 {
                    let s = self.store();
                    let mut m = s.0[0];
                    for v in &s.0[1..] {
                        m = if *v > m { *v } else { m };
                    }
                    f64::from(m)
                }
            }
        };
    }

    avx!(
        Avx8,
        __m256,
        F32x8,
        f32,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_xor_ps,
        _mm256_set1_ps,
        _mm256_fmadd_ps,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        "Eight `f32` lanes in a `ymm` register."
    );
    avx!(
        Avx4,
        __m256d,
        F64x4,
        f64,
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_xor_pd,
        _mm256_set1_pd,
        _mm256_fmadd_pd,
        _mm256_loadu_pd,
        _mm256_storeu_pd,
        "Four `f64` lanes in a `ymm` register."
    );
}

/// `[e(0), e(1), e(2)]` written out: closures passed to `core::array::from_fn` are not
/// always inlined, and a call that is not inlined loses the `avx2,fma` features of its
/// caller.
macro_rules! arr3 {
    ($i:ident => $e:expr) => {
        [
            {
                let $i = 0;
                $e
            },
            {
                let $i = 1;
                $e
            },
            {
                let $i = 2;
                $e
            },
        ]
    };
}
pub(crate) use arr3;

/// A 3-vector of lane vectors.
pub type V3<V> = [V; 3];
/// A 3×3 matrix of lane vectors, row-major.
pub type M3<V> = [[V; 3]; 3];

/// A stored 3-vector into registers.
#[inline(always)]
pub(crate) fn load3<C: Compute>(v: &V3<C::Store>) -> V3<C> {
    arr3!(i => C::load(v[i]))
}

/// A 3-vector into memory.
#[inline(always)]
pub(crate) fn store3<C: Compute>(v: V3<C>) -> V3<C::Store> {
    arr3!(i => v[i].store())
}

/// A stored matrix into registers.
#[inline(always)]
pub(crate) fn load33<C: Compute>(m: &M3<C::Store>) -> M3<C> {
    arr3!(i => load3::<C>(&m[i]))
}

/// A matrix into memory.
#[inline(always)]
pub(crate) fn store33<C: Compute>(m: M3<C>) -> M3<C::Store> {
    arr3!(i => store3::<C>(m[i]))
}

/// `a·b`.
#[inline(always)]
pub(crate) fn dot<C: Compute>(a: V3<C>, b: V3<C>) -> C {
    a[2].madd(b[2], a[1].madd(b[1], a[0] * b[0]))
}

/// `a × b`.
#[inline(always)]
pub(crate) fn cross<C: Compute>(a: V3<C>, b: V3<C>) -> V3<C> {
    [
        a[1].madd(b[2], -(a[2] * b[1])),
        a[2].madd(b[0], -(a[0] * b[2])),
        a[0].madd(b[1], -(a[1] * b[0])),
    ]
}

/// `A·v`.
#[inline(always)]
pub(crate) fn mat_vec<C: Compute>(a: &M3<C>, v: V3<C>) -> V3<C> {
    arr3!(i => dot(a[i], v))
}

/// `Aᵀ·v`.
#[inline(always)]
pub(crate) fn mat_t_vec<C: Compute>(a: &M3<C>, v: V3<C>) -> V3<C> {
    arr3!(i => a[2][i].madd(v[2], a[1][i].madd(v[1], a[0][i] * v[0])))
}

/// `A·B`.
#[inline(always)]
pub(crate) fn mat_mul<C: Compute>(a: &M3<C>, b: &M3<C>) -> M3<C> {
    arr3!(i => arr3!(j => a[i][2].madd(b[2][j], a[i][1].madd(b[1][j], a[i][0] * b[0][j]))))
}

/// `v·s` per component.
#[inline(always)]
pub(crate) fn scale<C: Compute>(v: V3<C>, s: C) -> V3<C> {
    [v[0] * s, v[1] * s, v[2] * s]
}

/// `a + b` per component.
#[inline(always)]
pub(crate) fn add<C: Compute>(a: V3<C>, b: V3<C>) -> V3<C> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a − b` per component.
#[inline(always)]
pub(crate) fn sub<C: Compute>(a: V3<C>, b: V3<C>) -> V3<C> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Every component of `v` in every lane.
#[inline(always)]
pub(crate) fn sp3<C: Compute>(v: &[<C::Store as Lanes>::Scalar; 3]) -> V3<C> {
    [C::splat(v[0]), C::splat(v[1]), C::splat(v[2])]
}

/// Every component of `v` in every lane, rounded to the scalar.
#[inline(always)]
pub(crate) fn splat3<C: Compute>(v: [f64; 3]) -> V3<C> {
    [C::splat_f64(v[0]), C::splat_f64(v[1]), C::splat_f64(v[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_arithmetic_is_lane_wise() {
        let a = Plain(F32x8(core::array::from_fn(|i| i as f32)));
        let b = Plain::<F32x8>::splat(2.0);
        let c = Plain(F32x8(core::array::from_fn(|i| -(i as f32))));
        let r = a.madd(b, c).store();
        for i in 0..8 {
            assert_eq!(r.lane(i), i as f32);
            assert_eq!((a - b).store().lane(i), i as f32 - 2.0);
        }
        assert_eq!(a.max_lane(), 7.0);
        let d = F64x4([1.0, -3.0, 2.5, 0.0]);
        assert_eq!(Plain(d).max_lane(), 2.5);
        assert_eq!(d.sum_f64(), 0.5);
        assert_eq!((-Plain(d)).store(), F64x4([-1.0, 3.0, -2.5, -0.0]));
    }
}
