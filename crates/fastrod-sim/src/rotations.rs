//! PyElastica's two rotation kernels (`elastica/_rotations.py`), reproduced operation by
//! operation, with polynomial series in place of libm where the angles are small.
//!
//! The series are chosen so that the results differ from the libm versions only at
//! round-off (a few ulp of the angle; tested below), while avoiding `sin`, `cos` and `acos`
//! calls in the hot loops.

use fastrod_core::{Mat3, Vec3};

/// How closely the kernels follow PyElastica's floating-point operations.
///
/// `Fast` (the default) evaluates the step's equations by vectorised kernels, four or eight
/// elements per instruction (AVX2 + FMA or AVX-512, detected at run time; portable code
/// otherwise): series in place of `sin`, `cos`, `arccos` and `θ/sin θ` of small angles,
/// multiplications by reciprocals where PyElastica divides, fused multiply-adds. Every
/// result differs from PyElastica's in the last bits only (t0 kernels within a few ulp),
/// and a stiff or free rod amplifies such differences over many steps exactly as it
/// amplifies any round-off (see the kernel tests). The environment variable
/// `FASTROD_SIM_SIMD=avx2` or `=portable` selects a narrower instruction set; the results
/// agree with each other to round-off. `Exact` performs PyElastica's operations one for
/// one (libm calls, true divisions, same order), which reproduces PyElastica bit for bit on
/// the same libm: the d1/d2 kernel tests show a difference of exactly 0 after 1000 steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Fidelity {
    /// Vectorised kernels, series and reciprocals: round-off differences only, faster.
    #[default]
    Fast,
    /// PyElastica's operations exactly (libm, divisions).
    Exact,
}

/// Below this `θ²` the drift rotation and `sin θ` use their Taylor series.
const SERIES_THETA2_MAX: f64 = 0.02;
/// Below this `1 − x` the arccos of `_inv_rotate` uses `2·asin(√((1 − x)/2))` as a series.
const ACOS_SERIES_MAX: f64 = 0.01;

/// `sin θ` and `1 − cos θ` as PyElastica computes them (`sin(θ)`, `1.0 − cos(θ)`).
///
/// ```text
/// sin θ = θ − θ·θ²/6 (1 − θ²/20 (1 − θ²/42 (1 − θ²/72 (1 − θ²/110))))
/// cos θ = 1 − θ²/2 (1 − θ²/12 (1 − θ²/30 (1 − θ²/56 (1 − θ²/90))))     (θ² < 0.02;
///         the first two terms of each for θ² < 1e-8)
/// ```
/// `1 − cos θ` is formed from the rounded `cos θ`, as libm's result would be, so that the
/// rounding of `1 − cos θ` near zero matches PyElastica's.
#[inline(always)]
#[must_use]
pub fn sin_and_one_minus_cos(theta: f64, trig: Fidelity) -> (f64, f64) {
    let t = theta * theta;
    if t < 1e-8 && trig == Fidelity::Fast {
        // θ < 1e-4 (the drift rotations h|ω| of ordinary runs): truncation below 1e-18
        let s = theta - theta * t * (1.0 / 6.0);
        let c = 1.0 - t * 0.5 * (1.0 - t * (1.0 / 12.0));
        (s, 1.0 - c)
    } else if t < SERIES_THETA2_MAX && trig == Fidelity::Fast {
        let s = theta
            - theta * t / 6.0
                * (1.0 - t / 20.0 * (1.0 - t / 42.0 * (1.0 - t / 72.0 * (1.0 - t / 110.0))));
        let c = 1.0
            - t / 2.0 * (1.0 - t / 12.0 * (1.0 - t / 30.0 * (1.0 - t / 56.0 * (1.0 - t / 90.0))));
        (s, 1.0 - c)
    } else {
        let (s, c) = theta.sin_cos();
        (s, 1.0 - c)
    }
}

/// `sin θ` with the series of [`sin_and_one_minus_cos`] for small angles.
#[inline(always)]
#[must_use]
pub fn sin(theta: f64, trig: Fidelity) -> f64 {
    let t = theta * theta;
    if t < 1e-8 && trig == Fidelity::Fast {
        theta - theta * t * (1.0 / 6.0)
    } else if t < SERIES_THETA2_MAX && trig == Fidelity::Fast {
        theta
            - theta * t / 6.0
                * (1.0 - t / 20.0 * (1.0 - t / 42.0 * (1.0 - t / 72.0 * (1.0 - t / 110.0))))
    } else {
        theta.sin()
    }
}

/// `arccos x`; near `x = 1` from the series of `asin`:
/// ```text
/// arccos x = 2 asin s,  s = √((1 − x)/2),
/// asin s = s (1 + s²/6 + 3s⁴/40 + 5s⁶/112 + 35s⁸/1152 + 63s¹⁰/2816 + 231s¹²/13312 + 143s¹⁴/10240)
/// ```
/// (`1 − x` is exact for `x ∈ [½, 1]`; the truncation is below 1e-20 relative.)
#[inline(always)]
#[must_use]
pub fn acos(x: f64, trig: Fidelity) -> f64 {
    let y = 1.0 - x;
    if (0.0..1e-8).contains(&y) && trig == Fidelity::Fast {
        // θ < 1.5e-4: s²·3/40·s⁴ < 1e-18 relative
        let s2 = 0.5 * y;
        let s = s2.sqrt();
        2.0 * (s + s * s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0)))
    } else if (0.0..ACOS_SERIES_MAX).contains(&y) && trig == Fidelity::Fast {
        let s2 = 0.5 * y;
        let s = s2.sqrt();
        let p = s2
            * (1.0 / 6.0
                + s2 * (3.0 / 40.0
                    + s2 * (5.0 / 112.0
                        + s2 * (35.0 / 1152.0
                            + s2 * (63.0 / 2816.0
                                + s2 * (231.0 / 13312.0 + s2 * (143.0 / 10240.0)))))));
        2.0 * (s + s * p)
    } else {
        x.acos()
    }
}

/// The drift rotation of PyElastica's position-Verlet step, `_get_rotation_matrix(h, ω)`
/// (`elastica/_rotations.py`; docs/models.md §3.7): the directors advance as `Q ← R Q` with
/// ```text
/// θ = |ω|,  u = ω/(θ + 1e-14),  θ ← h θ
/// R = I − sin θ [u]× + (1 − cos θ) [u]×²   = exp(−h [ω]×)
/// ```
/// written entry by entry as PyElastica does.
#[inline(always)]
#[must_use]
pub fn rotation_matrix(scale: f64, axis: Vec3, trig: Fidelity) -> Mat3 {
    let [a0, a1, a2] = axis.0;
    let theta = (a0 * a0 + a1 * a1 + a2 * a2).sqrt();
    let d = theta + 1e-14;
    let (v0, v1, v2) = if trig == Fidelity::Exact {
        (a0 / d, a1 / d, a2 / d)
    } else {
        let inv = 1.0 / d;
        (a0 * inv, a1 * inv, a2 * inv)
    };
    let (u, w) = sin_and_one_minus_cos(theta * scale, trig);
    Mat3([
        [
            1.0 - w * (v1 * v1 + v2 * v2),
            u * v2 + w * v0 * v1,
            -u * v1 + w * v0 * v2,
        ],
        [
            -u * v2 + w * v0 * v1,
            1.0 - w * (v0 * v0 + v2 * v2),
            u * v0 + w * v1 * v2,
        ],
        [
            u * v1 + w * v0 * v2,
            -u * v0 + w * v1 * v2,
            1.0 - w * (v0 * v0 + v1 * v1),
        ],
    ])
}

/// PyElastica's `_inv_rotate` for one pair of directors (`elastica/_rotations.py`;
/// docs/models.md §3.2): the rotation vector of `Q_{k+1} Q_kᵀ`, negated,
/// ```text
/// v = (R₂₁ − R₁₂, R₀₂ − R₂₀, R₁₀ − R₀₁),   R = Q_{k+1} Q_kᵀ  (rows dotted: Rᵢⱼ = q_{k+1,i}·q_{k,j})
/// θ = arccos(½ clip(tr R, −1, 3) − ½) + 1e-14
/// result = −θ/(2 sin θ) · v
/// ```
/// The trace and the differences are formed in PyElastica's order: the arccos of a number
/// near 1 amplifies their round-off by `1/θ`, so only the same operations give the same
/// curvature to 1e-12.
#[inline(always)]
#[must_use]
pub fn inv_rotate(q_k: &Mat3, q_next: &Mat3, trig: Fidelity) -> Vec3 {
    let (a, b) = (&q_next.0, &q_k.0);
    let dot = |x: &[f64; 3], y: &[f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let v0 = dot(&a[2], &b[1]) - dot(&a[1], &b[2]);
    let v1 = dot(&a[0], &b[2]) - dot(&a[2], &b[0]);
    let v2 = dot(&a[1], &b[0]) - dot(&a[0], &b[1]);
    let mut trace = dot(&a[0], &b[0]) + dot(&a[1], &b[1]) + dot(&a[2], &b[2]);
    trace = trace.min(3.0);
    trace = trace.max(-1.0);
    let theta = acos(0.5 * trace - 0.5, trig) + 1e-14;
    let magnitude = -0.5 * theta / sin(theta, trig);
    Vec3::new(v0 * magnitude, v1 * magnitude, v2 * magnitude)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / (f64::EPSILON * b.abs().max(f64::MIN_POSITIVE))
    }

    #[test]
    fn series_match_libm_to_round_off() {
        for i in 0..2000 {
            let theta = 0.1414 * (i as f64 / 2000.0).powi(3);
            let (s, w) = sin_and_one_minus_cos(theta, Fidelity::Fast);
            assert!(ulps(s, theta.sin()) <= 2.0, "sin {theta}");
            // 1 − cos θ: the same rounded cos, up to one ulp of 1
            assert!(
                (w - (1.0 - theta.cos())).abs() <= f64::EPSILON,
                "1-cos {theta}"
            );
            assert!(ulps(sin(theta, Fidelity::Fast), theta.sin()) <= 2.0);
        }
        for i in 0..2000 {
            let y = 0.01 * (i as f64 / 2000.0).powi(2);
            let x = 1.0 - y;
            let want = x.acos();
            assert!(
                (acos(x, Fidelity::Fast) - want).abs() <= 4.0 * f64::EPSILON * want.max(1e-300),
                "acos({x}) = {} vs {want}",
                acos(x, Fidelity::Fast)
            );
        }
        assert_eq!(acos(1.0, Fidelity::Fast), 0.0);
        assert!((acos(-1.0, Fidelity::Fast) - std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn drift_rotation_is_exp_of_minus_h_omega() {
        let w = Vec3::new(0.3, -1.2, 2.0);
        let h = 0.05;
        let r = rotation_matrix(h, w, Fidelity::Fast);
        let want = fastrod_core::so3::exp(w * -h);
        assert!((r - want).max_abs() < 1e-15);
        assert_eq!(
            rotation_matrix(h, Vec3::ZERO, Fidelity::Fast),
            Mat3::IDENTITY
        );
    }

    #[test]
    fn inv_rotate_inverts_the_kinematics() {
        // Q_{k+1} = exp(−[φ]×) Q_k  ⇒  inv_rotate = φ
        let phi = Vec3::new(0.01, -0.02, 0.015);
        let qk = fastrod_core::so3::exp(Vec3::new(0.4, 0.1, -0.3)).transpose();
        let qn = fastrod_core::so3::exp(phi * -1.0) * qk;
        let got = inv_rotate(&qk, &qn, Fidelity::Fast);
        assert!((got - phi).max_abs() < 1e-13, "{got:?}");
    }
}
