//! The one CPU-feature dispatch of the workspace: which instruction-set extensions the
//! machine running the code has, for the kernels compiled twice (portable, and with
//! `#[target_feature(enable = "avx2,fma")]` or `"avx512f,avx2,fma"`).
//!
//! Every crate asks here, so that a kernel's two builds are chosen by the same rule
//! everywhere. The standard library detects the features once (CPUID) and caches them, so
//! the calls are an atomic load each and can sit in per-frame paths.

/// Whether the CPU runs the `avx2,fma` builds of the kernels: AVX2 and fused multiply–add.
/// `false` off x86-64.
#[inline]
#[must_use]
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the CPU runs the `avx512f,avx2,fma` builds: [`has_avx2_fma`] and AVX-512F.
/// `false` off x86-64.
#[inline]
#[must_use]
pub fn has_avx512f() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        has_avx2_fma() && std::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn avx512f_implies_avx2_fma() {
        assert!(!has_avx512f() || has_avx2_fma());
    }
}
