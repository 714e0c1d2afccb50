//! The rotation group SO(3): hat/vee, Exp, Log, right Jacobians, distance.
//!
//! Conventions (see docs/conventions.md §1–2): a rotation `R = [d1 d2 d3]` maps material to
//! lab coordinates; a body-frame perturbation is `R → R·Exp(δθ)`. References: Solà, Deray,
//! Atchuthan, "A micro Lie theory for state estimation in robotics" (2018), eqs. (143)–(146);
//! Barfoot, "State Estimation for Robotics" (2017), §7.1.
//!
//! The rod recursions call [`exp`] and [`right_jacobian`] once per element with small
//! angles (`θ = D0·|κ|`, a few hundredths of a radian), so the trigonometric coefficients
//! come from Taylor polynomials in `θ²` for `θ ≤ 1/2` (exact to round-off there, and free of
//! `sqrt`, `sin`, `cos` and division) and from libm beyond. That is what the integrate
//! target (≤ 1.5 µs for 100 elements) forces.

use crate::linalg::fused::madd;
use crate::linalg::{Mat3, Vec3};

/// Upper bound of `θ²` below which the Taylor polynomials are used.
pub(crate) const SERIES_THETA2_MAX: f64 = 0.25;

/// The Taylor coefficients in `t = θ²` of the three Rodrigues coefficients
/// ([`rodrigues_coefficients`]), nine terms each:
/// ```text
/// a = Σ_k (−t)^k/(2k+1)!,   b = Σ_k (−t)^k/(2k+2)!,   c = Σ_k (−t)^k/(2k+3)!
/// ```
/// The scalar path here and the lane path of the batched objective both evaluate a prefix
/// of them by Horner's rule.
pub(crate) const RODRIGUES_SERIES: [[f64; 9]; 3] = [
    [
        1.0,
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362880.0,
        -1.0 / 39916800.0,
        1.0 / 6227020800.0,
        -1.0 / 1307674368000.0,
        1.0 / 355687428096000.0,
    ],
    [
        1.0 / 2.0,
        -1.0 / 24.0,
        1.0 / 720.0,
        -1.0 / 40320.0,
        1.0 / 3628800.0,
        -1.0 / 479001600.0,
        1.0 / 87178291200.0,
        -1.0 / 20922789888000.0,
        1.0 / 6402373705728000.0,
    ],
    [
        1.0 / 6.0,
        -1.0 / 120.0,
        1.0 / 5040.0,
        -1.0 / 362880.0,
        1.0 / 39916800.0,
        -1.0 / 6227020800.0,
        1.0 / 1307674368000.0,
        -1.0 / 355687428096000.0,
        1.0 / 121645100408832000.0,
    ],
];

/// `hat(v)`, the skew matrix with `hat(v)·w = v × w`:
/// ```text
/// hat(v) = [  0  −v3   v2 ]
///          [  v3   0  −v1 ]
///          [ −v2  v1    0 ]
/// ```
#[inline(always)]
#[must_use]
pub fn hat(v: Vec3) -> Mat3 {
    let [x, y, z] = v.0;
    Mat3([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
}

/// `vee(M) = (M₃₂, M₁₃, M₂₁)`, the inverse of [`hat`] on skew matrices.
#[inline(always)]
#[must_use]
pub fn vee(m: &Mat3) -> Vec3 {
    Vec3([m.0[2][1], m.0[0][2], m.0[1][0]])
}

/// `vee(M − Mᵀ) = 2·vee(skew M)`: the axial vector of twice the skew part.
#[inline(always)]
#[must_use]
pub fn vee_antisymmetric(m: &Mat3) -> Vec3 {
    Vec3([
        m.0[2][1] - m.0[1][2],
        m.0[0][2] - m.0[2][0],
        m.0[1][0] - m.0[0][1],
    ])
}

/// The three Rodrigues coefficients of an angle, from `θ²`:
/// ```text
/// a = sin θ / θ,   b = (1 − cos θ) / θ²,   c = (θ − sin θ) / θ³
/// ```
/// Taylor series in `θ²` (to 1e-17 relative) for `θ ≤ 1/2`, libm beyond.
#[inline(always)]
#[must_use]
pub fn rodrigues_coefficients(theta2: f64) -> (f64, f64, f64) {
    rodrigues_coefficients_fused::<false>(theta2)
}

/// [`rodrigues_coefficients`] over [`madd`].
#[inline(always)]
#[must_use]
pub fn rodrigues_coefficients_fused<const F: bool>(theta2: f64) -> (f64, f64, f64) {
    if theta2 <= SERIES_THETA2_MAX {
        // Horner in t = θ² with the reciprocal factorials as constants (multiplications only).
        let t = theta2;
        const A: &[f64; 9] = &RODRIGUES_SERIES[0];
        const B: &[f64; 9] = &RODRIGUES_SERIES[1];
        const C: &[f64; 9] = &RODRIGUES_SERIES[2];
        // θ ≤ 0.1 (the usual per-element angle): six terms reach 1e-18; up to θ = 1/2 nine.
        // Fixed term counts, so each evaluation unrolls to straight-line FMAs.
        #[inline(always)]
        fn horner<const F: bool, const N: usize>(k: &[f64; 9], t: f64) -> f64 {
            let mut v = k[N - 1];
            let mut i = N - 1;
            while i > 0 {
                i -= 1;
                v = madd::<F>(v, t, k[i]);
            }
            v
        }
        if t <= 0.01 {
            return (
                horner::<F, 6>(A, t),
                horner::<F, 6>(B, t),
                horner::<F, 6>(C, t),
            );
        }
        (
            horner::<F, 9>(A, t),
            horner::<F, 9>(B, t),
            horner::<F, 9>(C, t),
        )
    } else {
        let theta = theta2.sqrt();
        let (s, co) = theta.sin_cos();
        (
            s / theta,
            (1.0 - co) / theta2,
            (theta - s) / (theta2 * theta),
        )
    }
}

/// `Exp(φ)`, Rodrigues' formula:
/// ```text
/// Exp(φ) = I + a·hat(φ) + b·hat(φ)²  =  cos θ·I + a·hat(φ) + b·φφᵀ,   θ = |φ|
/// ```
/// with `a = sin θ/θ`, `b = (1 − cos θ)/θ²` ([`rodrigues_coefficients`]; series near zero,
/// no division by `θ`).
#[inline]
#[must_use]
pub fn exp(phi: Vec3) -> Mat3 {
    let theta2 = phi.norm_squared();
    let (a, b, _) = rodrigues_coefficients(theta2);
    exp_from_coefficients(phi, theta2, a, b)
}

#[inline(always)]
fn exp_from_coefficients(phi: Vec3, theta2: f64, a: f64, b: f64) -> Mat3 {
    exp_from_coefficients_fused::<false>(phi, theta2, a, b)
}

#[inline(always)]
fn exp_from_coefficients_fused<const F: bool>(phi: Vec3, theta2: f64, a: f64, b: f64) -> Mat3 {
    let [x, y, z] = phi.0;
    let cos = madd::<F>(-b, theta2, 1.0);
    let (bx, by, bz) = (b * x, b * y, b * z);
    let (ax, ay, az) = (a * x, a * y, a * z);
    Mat3([
        [
            madd::<F>(bx, x, cos),
            madd::<F>(bx, y, -az),
            madd::<F>(bx, z, ay),
        ],
        [
            madd::<F>(by, x, az),
            madd::<F>(by, y, cos),
            madd::<F>(by, z, -ax),
        ],
        [
            madd::<F>(bz, x, -ay),
            madd::<F>(bz, y, ax),
            madd::<F>(bz, z, cos),
        ],
    ])
}

/// [`exp`] over [`madd`].
#[inline(always)]
#[must_use]
pub fn exp_fused<const F: bool>(phi: Vec3) -> Mat3 {
    let theta2 = phi.norm_squared();
    let (a, b, _) = rodrigues_coefficients_fused::<F>(theta2);
    exp_from_coefficients_fused::<F>(phi, theta2, a, b)
}

/// [`exp_and_right_jacobian`] over [`madd`].
#[inline(always)]
#[must_use]
pub fn exp_and_right_jacobian_fused<const F: bool>(phi: Vec3) -> (Mat3, Mat3) {
    let theta2 = phi.norm_squared();
    let (a, b, c) = rodrigues_coefficients_fused::<F>(theta2);
    (
        exp_from_coefficients_fused::<F>(phi, theta2, a, b),
        right_jacobian_from_coefficients_fused::<F>(phi, theta2, b, c),
    )
}

/// The right Jacobian of SO(3), `Exp(φ + δ) ≈ Exp(φ)·Exp(Jr(φ)·δ)`:
/// ```text
/// Jr(φ) = I − b·hat(φ) + c·hat(φ)²,   b = (1 − cos θ)/θ²,  c = (θ − sin θ)/θ³
/// ```
#[inline]
#[must_use]
pub fn right_jacobian(phi: Vec3) -> Mat3 {
    let theta2 = phi.norm_squared();
    let (_, b, c) = rodrigues_coefficients(theta2);
    right_jacobian_from_coefficients(phi, theta2, b, c)
}

#[inline(always)]
fn right_jacobian_from_coefficients(phi: Vec3, theta2: f64, b: f64, c: f64) -> Mat3 {
    right_jacobian_from_coefficients_fused::<false>(phi, theta2, b, c)
}

#[inline(always)]
fn right_jacobian_from_coefficients_fused<const F: bool>(
    phi: Vec3,
    theta2: f64,
    b: f64,
    c: f64,
) -> Mat3 {
    let [x, y, z] = phi.0;
    let d = madd::<F>(-c, theta2, 1.0);
    let (cx, cy, cz) = (c * x, c * y, c * z);
    let (bx, by, bz) = (b * x, b * y, b * z);
    Mat3([
        [
            madd::<F>(cx, x, d),
            madd::<F>(cx, y, bz),
            madd::<F>(cx, z, -by),
        ],
        [
            madd::<F>(cy, x, -bz),
            madd::<F>(cy, y, d),
            madd::<F>(cy, z, bx),
        ],
        [
            madd::<F>(cz, x, by),
            madd::<F>(cz, y, -bx),
            madd::<F>(cz, z, d),
        ],
    ])
}

/// `Exp(φ)` and `Jr(φ)` together, sharing the trigonometric coefficients.
#[inline]
#[must_use]
pub fn exp_and_right_jacobian(phi: Vec3) -> (Mat3, Mat3) {
    let theta2 = phi.norm_squared();
    let (a, b, c) = rodrigues_coefficients(theta2);
    (
        exp_from_coefficients(phi, theta2, a, b),
        right_jacobian_from_coefficients(phi, theta2, b, c),
    )
}

/// The inverse right Jacobian:
/// ```text
/// Jr⁻¹(φ) = I + ½·hat(φ) + (1/θ² − (1 + cos θ)/(2θ sin θ))·hat(φ)²
/// ```
/// (series `1/12 + θ²/720 + θ⁴/30240` for small θ). Singular at `θ = 2π`.
#[must_use]
pub fn right_jacobian_inv(phi: Vec3) -> Mat3 {
    let theta2 = phi.norm_squared();
    let e = if theta2 < 1e-4 {
        1.0 / 12.0 + theta2 * (1.0 / 720.0 + theta2 / 30240.0)
    } else {
        let theta = theta2.sqrt();
        1.0 / theta2 - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    let k = hat(phi);
    Mat3::IDENTITY + k * 0.5 + (k * k) * e
}

/// `Log(R)`, the rotation vector `φ` with `Exp(φ) = R` and `|φ| ≤ π`.
///
/// ```text
/// θ = atan2(½|vee(R − Rᵀ)|, ½(tr R − 1)),   φ = θ/(2 sin θ)·vee(R − Rᵀ)
/// ```
/// Robust near 0 (series of `θ/(2 sin θ)`) and near π, where the axis comes from the
/// symmetric part `(R + Rᵀ)/2 = cos θ·I + (1 − cos θ)·uuᵀ` (largest diagonal entry) and
/// its sign from the antisymmetric part.
#[must_use]
pub fn log(r: &Mat3) -> Vec3 {
    let v = vee_antisymmetric(r);
    let s2 = 0.5 * v.norm(); // sin θ
    let c = 0.5 * (r.trace() - 1.0); // cos θ
    let theta = s2.atan2(c);
    if c > -0.9 {
        // θ/(2 sin θ), with its series near zero
        let f = if theta < 1e-4 {
            0.5 + theta * theta / 12.0
        } else {
            0.5 * theta / theta.sin()
        };
        return v * f;
    }
    // Near π: from the symmetric part. uuᵀ = (S − cos θ·I)/(1 − cos θ).
    let one_minus_c = 1.0 - c;
    let d = r.diagonal();
    let i = if d[0] >= d[1] && d[0] >= d[2] {
        0
    } else if d[1] >= d[2] {
        1
    } else {
        2
    };
    let mut u = Vec3::ZERO;
    let uii = ((d[i] - c) / one_minus_c).max(0.0).sqrt();
    u[i] = uii;
    for j in 0..3 {
        if j != i {
            u[j] = 0.5 * (r.0[i][j] + r.0[j][i]) / (one_minus_c * uii);
        }
    }
    let u = u.normalized();
    // Fix the sign with the antisymmetric part v = 2 sin θ·u.
    let u = if u.dot(v) < 0.0 { -u } else { u };
    u * theta
}

/// Geodesic distance `|Log(Aᵀ B)|` in radians, in `[0, π]`.
#[must_use]
pub fn distance(a: &Mat3, b: &Mat3) -> f64 {
    log(&a.transpose_mul(b)).norm()
}

/// Projects a nearly orthonormal matrix onto SO(3) by two Newton steps of the polar
/// iteration `M ← ½(M + M⁻ᵀ)`, enough for matrices off by ≤ 1e-6.
#[must_use]
pub fn orthonormalize(m: &Mat3) -> Mat3 {
    let mut x = *m;
    for _ in 0..3 {
        let det = x.determinant();
        // M⁻ᵀ = cofactor(M) / det
        let c0 = x.row(1).cross(x.row(2));
        let c1 = x.row(2).cross(x.row(0));
        let c2 = x.row(0).cross(x.row(1));
        let inv_t = Mat3::from_rows(c0, c1, c2) * (1.0 / det);
        x = (x + inv_t) * 0.5;
    }
    x
}

/// Test angles that every SO(3) property test covers: zero, tiny, moderate, the series
/// boundary, large, and near π.
#[must_use]
pub fn examples() -> Vec<Vec3> {
    let axis = Vec3::new(0.3, -0.5, 0.8).normalized();
    let mut out = vec![
        Vec3::ZERO,
        axis * 1e-9,
        axis * 1e-5,
        axis * 0.03,
        Vec3::new(0.2, 0.1, -0.4),
        axis * 0.5,
        axis * (0.5 + 1e-9),
        Vec3::new(1.0, 2.0, -0.5),
        axis * 2.5,
        axis * (std::f64::consts::PI - 1e-6),
        Vec3::X * (std::f64::consts::PI - 1e-9),
        Vec3::new(0.0, 1.0, 1.0).normalized() * (std::f64::consts::PI - 1e-3),
    ];
    out.push(-axis * 3.0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn exp_reference(phi: Vec3) -> Mat3 {
        // Direct Rodrigues in the axis-angle form, libm only.
        let theta = phi.norm();
        if theta == 0.0 {
            return Mat3::IDENTITY;
        }
        let k = hat(phi * (1.0 / theta));
        Mat3::IDENTITY + k * theta.sin() + (k * k) * (1.0 - theta.cos())
    }

    fn assert_close(a: &Mat3, b: &Mat3, tol: f64) {
        let e = (*a - *b).max_abs();
        assert!(e <= tol, "matrices differ by {e:e}:\n{a:?}\n{b:?}");
    }

    #[test]
    fn there_are_enough_examples() {
        assert!(examples().len() >= 3);
    }

    #[test]
    fn series_coefficients_match_libm() {
        for i in 1..=500 {
            let theta = 0.5 * i as f64 / 500.0;
            let t2 = theta * theta;
            let (a, b, c) = rodrigues_coefficients(t2);
            let s = theta.sin();
            assert!((a - s / theta).abs() <= 2e-16, "a at {theta}");
            // 1 − cos θ = 2 sin²(θ/2), free of cancellation
            let half = (0.5 * theta).sin();
            assert!((b - 2.0 * half * half / t2).abs() <= 2e-16, "b at {theta}");
            // c = (θ − sin θ)/θ³ suffers cancellation in libm form for small θ.
            if theta > 0.1 {
                assert!(
                    (c - (theta - s) / (t2 * theta)).abs() <= 1e-13,
                    "c at {theta}"
                );
            }
        }
        assert_eq!(rodrigues_coefficients(0.0), (1.0, 0.5, 1.0 / 6.0));
    }

    #[test]
    fn exp_is_rodrigues_and_orthonormal() {
        for phi in examples() {
            let r = exp(phi);
            assert_close(&r, &exp_reference(phi), 1e-15);
            assert!(r.orthonormality_error() < 1e-15);
        }
    }

    #[test]
    fn log_inverts_exp_on_examples() {
        for phi in examples() {
            let back = log(&exp(phi));
            let err = (back - phi).max_abs();
            // near π the map is ill-conditioned: δφ ≈ δR / sin θ
            let tol = if phi.norm() > 3.1 { 1e-7 } else { 1e-14 };
            assert!(err <= tol, "Log(Exp({phi:?})) = {back:?}, err {err:e}");
        }
        assert_eq!(log(&Mat3::IDENTITY), Vec3::ZERO);
        // exactly π about an axis: either sign is a valid answer
        let r = exp_reference(Vec3::Y * std::f64::consts::PI);
        let phi = log(&r);
        assert!((phi.norm() - std::f64::consts::PI).abs() < 1e-12);
        assert_close(&exp(phi), &r, 1e-12);
    }

    #[test]
    fn documented_identities_hold() {
        // hat(v) w = v × w, vee(hat(v)) = v, hat² = vvᵀ − |v|² I
        let v = Vec3::new(0.3, -1.2, 2.0);
        let w = Vec3::new(-0.7, 0.4, 0.1);
        assert_eq!(hat(v) * w, v.cross(w));
        assert_eq!(vee(&hat(v)), v);
        assert_close(
            &(hat(v) * hat(v)),
            &(v.outer(v) - Mat3::IDENTITY * v.norm_squared()),
            1e-15,
        );
        // exp_and_right_jacobian agrees with the separate functions
        for phi in examples() {
            let (e, j) = exp_and_right_jacobian(phi);
            assert_eq!(e, exp(phi));
            assert_eq!(j, right_jacobian(phi));
        }
    }

    /// Jr by central differences of `Log(Exp(φ)ᵀ Exp(φ + h eᵢ)) / h`.
    #[test]
    fn right_jacobian_matches_finite_differences() {
        for phi in examples() {
            if phi.norm() > 3.0 {
                continue;
            }
            let j = right_jacobian(phi);
            let r = exp(phi);
            let h = 1e-6;
            for i in 0..3 {
                let mut e = Vec3::ZERO;
                e[i] = h;
                let plus = log(&r.transpose_mul(&exp(phi + e)));
                let minus = log(&r.transpose_mul(&exp(phi - e)));
                let col = (plus - minus) * (0.5 / h);
                let err = (col - j.column(i)).max_abs();
                assert!(err < 1e-8, "Jr column {i} at {phi:?}: err {err:e}");
            }
        }
    }

    #[test]
    fn right_jacobian_inverse_is_inverse() {
        for phi in examples() {
            if phi.norm() > 3.0 {
                continue;
            }
            let p = right_jacobian(phi) * right_jacobian_inv(phi);
            assert_close(&p, &Mat3::IDENTITY, 1e-12);
        }
    }

    #[test]
    fn distance_is_the_angle() {
        let a = exp(Vec3::new(0.1, 0.2, 0.3));
        let d = Vec3::new(-0.4, 0.25, 0.1);
        assert!((distance(&a, &(a * exp(d))) - d.norm()).abs() < 1e-14);
        assert_eq!(distance(&a, &a), 0.0);
    }

    #[test]
    fn orthonormalize_repairs_small_errors() {
        let r = exp(Vec3::new(0.4, -0.3, 1.1));
        let mut m = r;
        m.0[0][1] += 1e-7;
        m.0[2][2] -= 2e-7;
        let q = orthonormalize(&m);
        assert!(q.orthonormality_error() < 1e-15);
        assert!((q - r).max_abs() < 1e-6);
    }

    fn any_rotation_vector() -> impl Strategy<Value = Vec3> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, 0.0..3.1f64).prop_map(|(x, y, z, t)| {
            let v = Vec3::new(x, y, z);
            if v.norm() < 1e-3 {
                Vec3::X * t
            } else {
                v.normalized() * t
            }
        })
    }

    proptest! {
        #[test]
        fn exp_log_round_trip(phi in any_rotation_vector()) {
            let back = log(&exp(phi));
            prop_assert!((back - phi).max_abs() < 1e-10 * (1.0 + 1.0 / (std::f64::consts::PI + 1e-4 - phi.norm())));
            prop_assert!(exp(phi).orthonormality_error() < 1e-14);
        }

        #[test]
        fn exp_of_sum_follows_right_jacobian(phi in any_rotation_vector(), d in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)) {
            let d = Vec3::new(d.0, d.1, d.2) * 1e-7;
            let lhs = exp(phi + d);
            let rhs = exp(phi) * exp(right_jacobian(phi) * d);
            prop_assert!((lhs - rhs).max_abs() < 1e-12);
        }
    }
}
