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
    ($t:ty, $name:literal) => {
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

impl_real!(f32, "F32");
impl_real!(f64, "F64");
