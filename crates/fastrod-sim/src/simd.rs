//! Four `f64` lanes for the [`Fidelity::Fast`](crate::Fidelity) kernels of [`fast`](crate::fast):
//! one type per instruction set, chosen at run time as `fastrod-core`'s `dispatch_fma!` does.
//!
//! The kernels are written once, generic over [`Lanes`], and vectorise *across elements*: lane
//! `i` of a value holds element `k + i`. [`Avx`] (x86-64 with AVX2 and FMA) maps every
//! operation to one instruction and fuses `a·b + c`; [`Portable`] is plain `[f64; 4]`
//! arithmetic (no fusion, any CPU), which the compiler vectorises with SSE2 where it can.
//!
//! Besides arithmetic, a lane type converts four consecutive [`Vec3`]s or [`Mat3`]s of the
//! rod's array-of-structures storage to structure-of-arrays registers and back
//! ([`Lanes::load_vec3`], [`Lanes::load_mat3`]), which on AVX2 are in-register transposes.

use core::ops::{Add, Div, Mul, Neg, Sub};

use fastrod_core::{Mat3, Vec3};

/// The most lanes of any lane type (the padding of the structure-of-arrays storage).
pub(crate) const MAX_LANES: usize = 8;

// The AVX transposes read `[Vec3; 4]` as 12 and `[Mat3; 4]` as 36 consecutive `f64`: a
// single-field struct of the field's size and alignment has the field's layout.
const _: () = {
    assert!(size_of::<Vec3>() == 3 * size_of::<f64>());
    assert!(align_of::<Vec3>() == align_of::<f64>());
    assert!(core::mem::offset_of!(Vec3, 0) == 0);
    assert!(size_of::<Mat3>() == 9 * size_of::<f64>());
    assert!(align_of::<Mat3>() == align_of::<f64>());
    assert!(core::mem::offset_of!(Mat3, 0) == 0);
};

/// `N` `f64` lanes with the operations the fast kernels need. All methods are
/// `#[inline(always)]`, so that a kernel instantiated for [`Avx`] inside a
/// `#[target_feature(enable = "avx2,fma")]` function is compiled for those features entirely.
pub(crate) trait Lanes<const N: usize>:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// The lanes `a`.
    fn from_array(a: [f64; N]) -> Self;
    /// The lanes as an array.
    fn to_array(self) -> [f64; N];
    /// Loads `N` consecutive values.
    fn load(a: &[f64; N]) -> Self;
    /// Stores the lanes.
    fn store(self, a: &mut [f64; N]);
    /// `self·b + c`, fused (one rounding) where the instruction set has FMA.
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// `self·b − c`, fused where the instruction set has FMA.
    fn mul_sub(self, b: Self, c: Self) -> Self;
    /// Square root (correctly rounded).
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Whether every lane is `< bound` (false if any lane is NaN).
    fn all_lt(self, bound: f64) -> bool;
    /// `N` consecutive vectors as three lanes `(x, y, z)`.
    fn load_vec3(a: &[Vec3; N]) -> [Self; 3];
    /// Stores three lanes `(x, y, z)` as `N` consecutive vectors.
    fn store_vec3(v: [Self; 3], a: &mut [Vec3; N]);
    /// `N` consecutive matrices as nine lanes, row-major (`m.0[i][j]` is lane `3i + j`).
    fn load_mat3(a: &[Mat3; N]) -> [Self; 9];
    /// Stores nine row-major lanes as `N` consecutive matrices.
    fn store_mat3(m: &[Self; 9], a: &mut [Mat3; N]);
}

/// Portable lanes: `[f64; N]` arithmetic without fusion, for any CPU.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable<const N: usize>([f64; N]);

macro_rules! portable_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for Portable<N> {
            type Output = Portable<N>;
            #[inline(always)]
            fn $f(self, o: Portable<N>) -> Portable<N> {
                Portable(core::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}
portable_binop!(Add, add, +);
portable_binop!(Sub, sub, -);
portable_binop!(Mul, mul, *);
portable_binop!(Div, div, /);

impl<const N: usize> Neg for Portable<N> {
    type Output = Portable<N>;
    #[inline(always)]
    fn neg(self) -> Portable<N> {
        Portable(self.0.map(|x| -x))
    }
}

impl<const N: usize> Lanes<N> for Portable<N> {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Portable([x; N])
    }
    #[inline(always)]
    fn from_array(a: [f64; N]) -> Self {
        Portable(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; N] {
        self.0
    }
    #[inline(always)]
    fn load(a: &[f64; N]) -> Self {
        Portable(*a)
    }
    #[inline(always)]
    fn store(self, a: &mut [f64; N]) {
        *a = self.0;
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        Portable(core::array::from_fn(|i| self.0[i] * b.0[i] + c.0[i]))
    }
    #[inline(always)]
    fn mul_sub(self, b: Self, c: Self) -> Self {
        Portable(core::array::from_fn(|i| self.0[i] * b.0[i] - c.0[i]))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Portable(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Portable(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn all_lt(self, bound: f64) -> bool {
        self.0.iter().all(|&x| x < bound)
    }
    #[inline(always)]
    fn load_vec3(a: &[Vec3; N]) -> [Self; 3] {
        core::array::from_fn(|c| Portable(core::array::from_fn(|i| a[i].0[c])))
    }
    #[inline(always)]
    fn store_vec3(v: [Self; 3], a: &mut [Vec3; N]) {
        for (i, out) in a.iter_mut().enumerate() {
            *out = Vec3([v[0].0[i], v[1].0[i], v[2].0[i]]);
        }
    }
    #[inline(always)]
    fn load_mat3(a: &[Mat3; N]) -> [Self; 9] {
        core::array::from_fn(|e| Portable(core::array::from_fn(|i| a[i].0[e / 3][e % 3])))
    }
    #[inline(always)]
    fn store_mat3(m: &[Self; 9], a: &mut [Mat3; N]) {
        for (i, out) in a.iter_mut().enumerate() {
            *out = Mat3(core::array::from_fn(|r| {
                core::array::from_fn(|c| m[3 * r + c].0[i])
            }));
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::Avx;

#[cfg(target_arch = "x86_64")]
mod avx {
    use core::arch::x86_64::*;
    use core::ops::{Add, Div, Mul, Neg, Sub};

    use fastrod_core::{Mat3, Vec3};

    use super::Lanes;

    /// AVX2 + FMA lanes (`__m256d`).
    ///
    /// Every method calls AVX/FMA intrinsics: values of this type must only be made and used
    /// in code that runs after `is_x86_feature_detected!("avx2")` and `("fma")` said yes, i.e.
    /// inside the `#[target_feature(enable = "avx2,fma")]` entry points of [`fast`](crate::fast)
    /// (everything is inlined into them).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx(__m256d);

    macro_rules! avx_binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx {
                type Output = Avx;
                #[inline(always)]
                fn $f(self, o: Avx) -> Avx {
                    // SAFETY: AVX is available wherever an `Avx` exists (see the type).
                    Avx(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    avx_binop!(Add, add, _mm256_add_pd);
    avx_binop!(Sub, sub, _mm256_sub_pd);
    avx_binop!(Mul, mul, _mm256_mul_pd);
    avx_binop!(Div, div, _mm256_div_pd);

    impl Neg for Avx {
        type Output = Avx;
        #[inline(always)]
        fn neg(self) -> Avx {
            // SAFETY: as above; flips the sign bits (as scalar negation does).
            Avx(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    /// The 4×4 transpose of rows `r` (`out[j][i] = r[i][j]`).
    #[inline(always)]
    unsafe fn transpose4(r: [__m256d; 4]) -> [__m256d; 4] {
        // SAFETY (all intrinsics here and below): AVX is available, see `Avx`.
        unsafe {
            let t0 = _mm256_unpacklo_pd(r[0], r[1]);
            let t1 = _mm256_unpackhi_pd(r[0], r[1]);
            let t2 = _mm256_unpacklo_pd(r[2], r[3]);
            let t3 = _mm256_unpackhi_pd(r[2], r[3]);
            [
                _mm256_permute2f128_pd::<0x20>(t0, t2),
                _mm256_permute2f128_pd::<0x20>(t1, t3),
                _mm256_permute2f128_pd::<0x31>(t0, t2),
                _mm256_permute2f128_pd::<0x31>(t1, t3),
            ]
        }
    }

    impl Lanes<4> for Avx {
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Avx(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn from_array(a: [f64; 4]) -> Self {
            Avx(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn load(a: &[f64; 4]) -> Self {
            Avx(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, a: &mut [f64; 4]) {
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            Avx(unsafe { _mm256_fmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn mul_sub(self, b: Self, c: Self) -> Self {
            Avx(unsafe { _mm256_fmsub_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Avx(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn all_lt(self, bound: f64) -> bool {
            // ordered, non-signalling: NaN compares false
            unsafe {
                let m = _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, _mm256_set1_pd(bound));
                _mm256_movemask_pd(m) == 0b1111
            }
        }
        #[inline(always)]
        fn load_vec3(a: &[Vec3; 4]) -> [Self; 3] {
            // a0 a1 a2 b0 | b1 b2 c0 c1 | c2 d0 d1 d2  →  (a0 b0 c0 d0), (a1 …), (a2 …)
            let p = a.as_ptr().cast::<f64>();
            // SAFETY: `a` is 12 consecutive f64 (layout asserted above).
            unsafe {
                let r0 = _mm256_loadu_pd(p);
                let r1 = _mm256_loadu_pd(p.add(4));
                let r2 = _mm256_loadu_pd(p.add(8));
                let t0 = _mm256_permute2f128_pd::<0x30>(r0, r1); // a0 a1 c0 c1
                let t1 = _mm256_permute2f128_pd::<0x21>(r0, r2); // a2 b0 c2 d0
                let t2 = _mm256_permute2f128_pd::<0x30>(r1, r2); // b1 b2 d1 d2
                [
                    Avx(_mm256_shuffle_pd::<0b1010>(t0, t1)),
                    Avx(_mm256_shuffle_pd::<0b0101>(t0, t2)),
                    Avx(_mm256_shuffle_pd::<0b1010>(t1, t2)),
                ]
            }
        }
        #[inline(always)]
        fn store_vec3(v: [Self; 3], a: &mut [Vec3; 4]) {
            let p = a.as_mut_ptr().cast::<f64>();
            // SAFETY: as in `load_vec3`.
            unsafe {
                let (x, y, z) = (v[0].0, v[1].0, v[2].0);
                let t0 = _mm256_unpacklo_pd(x, y); // a0 a1 c0 c1
                let t1 = _mm256_shuffle_pd::<0b1010>(z, x); // a2 b0 c2 d0
                let t2 = _mm256_unpackhi_pd(y, z); // b1 b2 d1 d2
                _mm256_storeu_pd(p, _mm256_permute2f128_pd::<0x20>(t0, t1));
                _mm256_storeu_pd(p.add(4), _mm256_permute2f128_pd::<0x30>(t2, t0));
                _mm256_storeu_pd(p.add(8), _mm256_permute2f128_pd::<0x31>(t1, t2));
            }
        }
        #[inline(always)]
        fn load_mat3(a: &[Mat3; 4]) -> [Self; 9] {
            let p = a.as_ptr().cast::<f64>();
            // SAFETY: `a` is 36 consecutive f64 (layout asserted above); matrix i holds
            // entries 9i..9i+8.
            unsafe {
                let lo = transpose4(core::array::from_fn(|i| _mm256_loadu_pd(p.add(9 * i))));
                let hi = transpose4(core::array::from_fn(|i| _mm256_loadu_pd(p.add(9 * i + 4))));
                let last = _mm256_set_pd(*p.add(35), *p.add(26), *p.add(17), *p.add(8));
                [
                    Avx(lo[0]),
                    Avx(lo[1]),
                    Avx(lo[2]),
                    Avx(lo[3]),
                    Avx(hi[0]),
                    Avx(hi[1]),
                    Avx(hi[2]),
                    Avx(hi[3]),
                    Avx(last),
                ]
            }
        }
        #[inline(always)]
        fn store_mat3(m: &[Self; 9], a: &mut [Mat3; 4]) {
            let p = a.as_mut_ptr().cast::<f64>();
            // SAFETY: as in `load_mat3`; the three stores per matrix do not overlap.
            unsafe {
                let lo = transpose4([m[0].0, m[1].0, m[2].0, m[3].0]);
                let hi = transpose4([m[4].0, m[5].0, m[6].0, m[7].0]);
                for i in 0..4 {
                    _mm256_storeu_pd(p.add(9 * i), lo[i]);
                    _mm256_storeu_pd(p.add(9 * i + 4), hi[i]);
                }
                let l = _mm256_castpd256_pd128(m[8].0);
                let h = _mm256_extractf128_pd::<1>(m[8].0);
                _mm_storel_pd(p.add(8), l);
                _mm_storeh_pd(p.add(17), l);
                _mm_storel_pd(p.add(26), h);
                _mm_storeh_pd(p.add(35), h);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx512::Avx512;

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use core::arch::x86_64::*;
    use core::ops::{Add, Div, Mul, Neg, Sub};

    use fastrod_core::{Mat3, Vec3};

    use super::Lanes;

    /// AVX-512F lanes (`__m512d`, eight elements per value).
    ///
    /// As [`Avx`](super::Avx): values of this type must only be made and used in code that
    /// runs after `is_x86_feature_detected!("avx512f")` said yes, inside the
    /// `#[target_feature(enable = "avx512f,…")]` entry points of [`fast`](crate::fast).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx512(__m512d);

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx512 {
                type Output = Avx512;
                #[inline(always)]
                fn $f(self, o: Avx512) -> Avx512 {
                    // SAFETY: AVX-512F is available wherever an `Avx512` exists.
                    Avx512(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    binop!(Add, add, _mm512_add_pd);
    binop!(Sub, sub, _mm512_sub_pd);
    binop!(Mul, mul, _mm512_mul_pd);
    binop!(Div, div, _mm512_div_pd);

    impl Neg for Avx512 {
        type Output = Avx512;
        #[inline(always)]
        fn neg(self) -> Avx512 {
            // SAFETY: as above; flips the sign bits (as scalar negation does).
            Avx512(unsafe {
                _mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MIN),
                ))
            })
        }
    }

    /// Lane indices for `_mm512_permutex2var_pd` (`0..8` from the first source, `8..16`
    /// from the second).
    #[inline(always)]
    unsafe fn idx(i: [i64; 8]) -> __m512i {
        // SAFETY: AVX-512F is available, see `Avx512`.
        unsafe { _mm512_setr_epi64(i[0], i[1], i[2], i[3], i[4], i[5], i[6], i[7]) }
    }

    /// The 8×8 transpose of rows `r` (`out[j][i] = r[i][j]`), in three rounds of unpacks and
    /// 128-bit shuffles.
    #[inline(always)]
    unsafe fn transpose8(r: [__m512d; 8]) -> [__m512d; 8] {
        // SAFETY (all intrinsics here and below): AVX-512F is available, see `Avx512`.
        unsafe {
            let t: [__m512d; 8] = core::array::from_fn(|i| {
                let (a, b) = (r[i & !1], r[i | 1]);
                if i % 2 == 0 {
                    _mm512_unpacklo_pd(a, b)
                } else {
                    _mm512_unpackhi_pd(a, b)
                }
            });
            // t[0] = (r0_0 r1_0 | r0_2 r1_2 | r0_4 r1_4 | r0_6 r1_6), t[1] the odd columns, …
            let u = [
                _mm512_shuffle_f64x2::<0x88>(t[0], t[2]), // cols 0, 4 of rows 0–3
                _mm512_shuffle_f64x2::<0xDD>(t[0], t[2]), // cols 2, 6
                _mm512_shuffle_f64x2::<0x88>(t[4], t[6]), // cols 0, 4 of rows 4–7
                _mm512_shuffle_f64x2::<0xDD>(t[4], t[6]),
                _mm512_shuffle_f64x2::<0x88>(t[1], t[3]), // cols 1, 5 of rows 0–3
                _mm512_shuffle_f64x2::<0xDD>(t[1], t[3]), // cols 3, 7
                _mm512_shuffle_f64x2::<0x88>(t[5], t[7]),
                _mm512_shuffle_f64x2::<0xDD>(t[5], t[7]),
            ];
            [
                _mm512_shuffle_f64x2::<0x88>(u[0], u[2]),
                _mm512_shuffle_f64x2::<0x88>(u[4], u[6]),
                _mm512_shuffle_f64x2::<0x88>(u[1], u[3]),
                _mm512_shuffle_f64x2::<0x88>(u[5], u[7]),
                _mm512_shuffle_f64x2::<0xDD>(u[0], u[2]),
                _mm512_shuffle_f64x2::<0xDD>(u[4], u[6]),
                _mm512_shuffle_f64x2::<0xDD>(u[1], u[3]),
                _mm512_shuffle_f64x2::<0xDD>(u[5], u[7]),
            ]
        }
    }

    /// Offsets of the last entry of each of eight consecutive matrices.
    #[inline(always)]
    unsafe fn last_entries() -> __m512i {
        unsafe { idx([8, 17, 26, 35, 44, 53, 62, 71]) }
    }

    impl Lanes<8> for Avx512 {
        #[inline(always)]
        fn splat(x: f64) -> Self {
            Avx512(unsafe { _mm512_set1_pd(x) })
        }
        #[inline(always)]
        fn from_array(a: [f64; 8]) -> Self {
            Avx512(unsafe { _mm512_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 8] {
            let mut a = [0.0; 8];
            unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn load(a: &[f64; 8]) -> Self {
            Avx512(unsafe { _mm512_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, a: &mut [f64; 8]) {
            unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            Avx512(unsafe { _mm512_fmadd_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn mul_sub(self, b: Self, c: Self) -> Self {
            Avx512(unsafe { _mm512_fmsub_pd(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx512(unsafe { _mm512_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Avx512(unsafe { _mm512_abs_pd(self.0) })
        }
        #[inline(always)]
        fn all_lt(self, bound: f64) -> bool {
            // ordered, non-signalling: NaN compares false
            unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, _mm512_set1_pd(bound)) == 0xFF }
        }
        #[inline(always)]
        fn load_vec3(a: &[Vec3; 8]) -> [Self; 3] {
            // 24 values, element i component c at 3i + c, in three registers
            let p = a.as_ptr().cast::<f64>();
            // SAFETY: `a` is 24 consecutive f64 (layout asserted above).
            unsafe {
                let r = [0, 8, 16].map(|o| _mm512_loadu_pd(p.add(o)));
                let x = _mm512_permutex2var_pd(r[0], idx([0, 3, 6, 9, 12, 15, 0, 0]), r[1]);
                let y = _mm512_permutex2var_pd(r[0], idx([1, 4, 7, 10, 13, 0, 0, 0]), r[1]);
                let z = _mm512_permutex2var_pd(r[0], idx([2, 5, 8, 11, 14, 0, 0, 0]), r[1]);
                [
                    Avx512(_mm512_permutex2var_pd(
                        x,
                        idx([0, 1, 2, 3, 4, 5, 10, 13]),
                        r[2],
                    )),
                    Avx512(_mm512_permutex2var_pd(
                        y,
                        idx([0, 1, 2, 3, 4, 8, 11, 14]),
                        r[2],
                    )),
                    Avx512(_mm512_permutex2var_pd(
                        z,
                        idx([0, 1, 2, 3, 4, 9, 12, 15]),
                        r[2],
                    )),
                ]
            }
        }
        #[inline(always)]
        fn store_vec3(v: [Self; 3], a: &mut [Vec3; 8]) {
            let p = a.as_mut_ptr().cast::<f64>();
            // SAFETY: as in `load_vec3`.
            unsafe {
                let (x, y, z) = (v[0].0, v[1].0, v[2].0);
                // x0 y0 z0 x1 y1 z1 x2 y2 | z2 x3 y3 z3 x4 y4 z4 x5 | y5 z5 x6 y6 z6 x7 y7 z7
                let t0 = _mm512_permutex2var_pd(x, idx([0, 8, 0, 1, 9, 0, 2, 10]), y);
                let t1 = _mm512_permutex2var_pd(x, idx([0, 3, 11, 0, 4, 12, 0, 5]), y);
                let t2 = _mm512_permutex2var_pd(x, idx([13, 0, 6, 14, 0, 7, 15, 0]), y);
                let r0 = _mm512_permutex2var_pd(t0, idx([0, 1, 8, 3, 4, 9, 6, 7]), z);
                let r1 = _mm512_permutex2var_pd(t1, idx([10, 1, 2, 11, 4, 5, 12, 7]), z);
                let r2 = _mm512_permutex2var_pd(t2, idx([0, 13, 2, 3, 14, 5, 6, 15]), z);
                _mm512_storeu_pd(p, r0);
                _mm512_storeu_pd(p.add(8), r1);
                _mm512_storeu_pd(p.add(16), r2);
            }
        }
        #[inline(always)]
        fn load_mat3(a: &[Mat3; 8]) -> [Self; 9] {
            let p = a.as_ptr().cast::<f64>();
            // SAFETY: `a` is 72 consecutive f64 (layout asserted above); matrix i holds
            // entries 9i..9i+8, so the eight-value loads at 9i stay inside.
            unsafe {
                let cols = transpose8(core::array::from_fn(|i| _mm512_loadu_pd(p.add(9 * i))));
                let last = _mm512_i64gather_pd::<8>(last_entries(), p);
                let mut out = [Avx512(last); 9];
                for (o, c) in out.iter_mut().zip(cols) {
                    *o = Avx512(c);
                }
                out
            }
        }
        #[inline(always)]
        fn store_mat3(m: &[Self; 9], a: &mut [Mat3; 8]) {
            let p = a.as_mut_ptr().cast::<f64>();
            // SAFETY: as in `load_mat3`; the eight-value stores at 9i and the scatter of the
            // entries 9i + 8 do not overlap.
            unsafe {
                let rows = transpose8(core::array::from_fn(|e| m[e].0));
                for (i, r) in rows.into_iter().enumerate() {
                    _mm512_storeu_pd(p.add(9 * i), r);
                }
                _mm512_i64scatter_pd::<8>(p, last_entries(), m[8].0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vecs<const N: usize>() -> [Vec3; N] {
        core::array::from_fn(|i| Vec3::new(i as f64, 10.0 + i as f64, 20.0 + i as f64))
    }

    fn mats<const N: usize>() -> [Mat3; N] {
        core::array::from_fn(|i| {
            Mat3(core::array::from_fn(|r| {
                core::array::from_fn(|c| (100 * i + 10 * r + c) as f64)
            }))
        })
    }

    fn round_trip<V: Lanes<N>, const N: usize>() {
        let a = vecs::<N>();
        let l = V::load_vec3(&a);
        for (c, l) in l.iter().enumerate() {
            let want: [f64; N] = core::array::from_fn(|i| a[i].0[c]);
            assert_eq!(l.to_array(), want);
        }
        let mut b = [Vec3::ZERO; N];
        V::store_vec3(l, &mut b);
        assert_eq!(a, b);
        let m = mats::<N>();
        let l = V::load_mat3(&m);
        for (e, l) in l.iter().enumerate() {
            let want: [f64; N] = core::array::from_fn(|i| m[i].0[e / 3][e % 3]);
            assert_eq!(l.to_array(), want);
        }
        let mut n = [Mat3::ZERO; N];
        V::store_mat3(&l, &mut n);
        assert_eq!(m, n);
        let mut x = [1.0; N];
        x[N - 1] = f64::NAN;
        x[1] = -2.0;
        let x = V::from_array(x);
        assert!(!x.all_lt(10.0));
        assert!(V::splat(9.0).all_lt(10.0));
        assert_eq!((-x).abs().to_array()[1], 2.0);
        assert_eq!(
            (-V::splat(0.0)).to_array()[0].to_bits(),
            (-0.0_f64).to_bits()
        );
        let y = V::splat(3.0).mul_add(V::splat(2.0), V::splat(1.0));
        assert_eq!(y.to_array(), [7.0; N]);
        assert_eq!(
            V::splat(3.0)
                .mul_sub(V::splat(2.0), V::splat(1.0))
                .to_array()[0],
            5.0
        );
    }

    #[test]
    fn portable_lanes() {
        round_trip::<Portable<4>, 4>();
        round_trip::<Portable<8>, 8>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_lanes() {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn run() {
            round_trip::<Avx, 4>();
        }
        if fastrod_core::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features.
            unsafe { run() }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_lanes() {
        #[target_feature(enable = "avx512f,avx2,fma")]
        unsafe fn run() {
            round_trip::<Avx512, 8>();
        }
        if fastrod_core::cpu::has_avx512f() {
            // SAFETY: the CPU has the features.
            unsafe { run() }
        }
    }
}
