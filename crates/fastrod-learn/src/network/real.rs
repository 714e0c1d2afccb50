//! The floating-point types a network computes in (`f32` for training and inference, `f64`
//! for gradient checks).

use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// `f32` or `f64`.
pub trait Real:
    Copy
    + Default
    + Send
    + Sync
    + PartialOrd
    + std::fmt::Debug
    + std::fmt::Display
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Bytes per value.
    const BYTES: usize;
    /// The safetensors dtype name (`F32`, `F64`).
    const NAME: &'static str;
    /// From `f64` (rounded).
    fn from_f64(v: f64) -> Self;
    /// To `f64` (exact).
    fn to_f64(self) -> f64;
    /// `eˣ`.
    fn exp(self) -> Self;
    /// `eˣ` in a form that vectorises (f32: range reduction and a degree-6 polynomial,
    /// relative error ≲ 2e-7; f64: [`exp`](Self::exp)).
    fn exp_fast(self) -> Self;
    /// `√x`.
    fn sqrt(self) -> Self;
    /// `self·a + b`, fused when `F` (use only inside `avx2,fma` code when `F`).
    fn madd<const F: bool>(self, a: Self, b: Self) -> Self;
    /// Little-endian bytes.
    fn to_le(self, out: &mut Vec<u8>);
    /// From little-endian bytes (`BYTES` of them).
    fn from_le(b: &[u8]) -> Self;
}

macro_rules! impl_real {
    ($t:ty, $name:literal, $fast:path) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const BYTES: usize = std::mem::size_of::<$t>();
            const NAME: &'static str = $name;
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn exp_fast(self) -> Self {
                $fast(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn madd<const F: bool>(self, a: Self, b: Self) -> Self {
                if F { self.mul_add(a, b) } else { self * a + b }
            }
            fn to_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn from_le(b: &[u8]) -> Self {
                <$t>::from_le_bytes(b.try_into().expect("BYTES bytes"))
            }
        }
    };
}

impl_real!(f32, "F32", exp_f32);
impl_real!(f64, "F64", f64::exp);

/// `eˣ = 2ⁿ·e^r`, `n = ⌊x·log2(e) + ½⌋`, `r = x − n·ln 2` (Cody–Waite split of ln 2),
/// `e^r` by its Taylor polynomial to degree 6 on `|r| ≤ ln2/2` (Cephes `expf`). Every step
/// is a lane-wise operation, so loops over it vectorise.
#[inline(always)]
fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.clamp(-87.0, 88.0);
    let n = (x * LOG2E + 0.5).floor();
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate() {
        let mut worst: f64 = 0.0;
        for k in -8700..8800 {
            let x = k as f32 * 0.01;
            let want = f64::from(x).exp();
            let got = f64::from(x.exp_fast());
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 3e-7, "relative error {worst:e}");
        assert_eq!((-200.0f32).exp_fast(), (-87.0f32).exp_fast());
    }
}
