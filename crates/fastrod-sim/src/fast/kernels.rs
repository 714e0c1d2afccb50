//! The pointwise kernels of the fast step, on four elements at a time: the drift rotation,
//! the curvature magnitude of `_inv_rotate`, and the damper power, with series in place of
//! `sqrt`, division and libm where the arguments are small (libm per lane beyond).

use crate::rotations::{Fidelity, acos, sin};
use crate::simd::Lanes;

/// `a × b`, fused.
#[inline(always)]
pub(crate) fn cross<V: Lanes<N>, const N: usize>(a: [V; 3], b: [V; 3]) -> [V; 3] {
    [
        a[1].mul_sub(b[2], a[2] * b[1]),
        a[2].mul_sub(b[0], a[0] * b[2]),
        a[0].mul_sub(b[1], a[1] * b[0]),
    ]
}

/// `a·b`, fused.
#[inline(always)]
pub(crate) fn dot<V: Lanes<N>, const N: usize>(a: [V; 3], b: [V; 3]) -> V {
    a[2].mul_add(b[2], a[1].mul_add(b[1], a[0] * b[0]))
}

/// `Q v` for a row-major `Q` (`Q_i · v`).
#[inline(always)]
pub(crate) fn mat_vec<V: Lanes<N>, const N: usize>(q: &[V; 9], v: [V; 3]) -> [V; 3] {
    core::array::from_fn(|i| {
        q[3 * i + 2].mul_add(v[2], q[3 * i + 1].mul_add(v[1], q[3 * i] * v[0]))
    })
}

/// `Qᵀ v` for a row-major `Q`.
#[inline(always)]
pub(crate) fn mat_t_vec<V: Lanes<N>, const N: usize>(q: &[V; 9], v: [V; 3]) -> [V; 3] {
    core::array::from_fn(|j| q[6 + j].mul_add(v[2], q[3 + j].mul_add(v[1], q[j] * v[0])))
}

/// Row `r` of a row-major `Q` (`d_(r+1)` in lab coordinates).
#[inline(always)]
pub(crate) fn row<V: Lanes<N>, const N: usize>(q: &[V; 9], r: usize) -> [V; 3] {
    [q[3 * r], q[3 * r + 1], q[3 * r + 2]]
}

/// `(sin x / x, (1 − cos x)/x²)` at `u = x²`:
/// ```text
/// sin x / x       = 1 − u/6 + u²/120 − u³/5040 + u⁴/362880 − u⁵/39916800
/// (1 − cos x)/x²  = 1/2 − u/24 + u²/720 − u³/40320 + u⁴/3628800 − u⁵/479001600
/// ```
/// (the first two terms for `u < 1e-8`, truncation below 1e-18; the six for `u < 0.02`,
/// truncation below 1e-20; libm per lane beyond).
#[inline(always)]
pub(crate) fn sinc_and_cosc<V: Lanes<N>, const N: usize>(u: V) -> (V, V) {
    let s = V::splat;
    if u.all_lt(1e-8) {
        (
            u.mul_add(s(-1.0 / 6.0), s(1.0)),
            u.mul_add(s(-1.0 / 24.0), s(0.5)),
        )
    } else if u.all_lt(0.02) {
        (
            poly(
                u,
                &[
                    1.0,
                    -1.0 / 6.0,
                    1.0 / 120.0,
                    -1.0 / 5040.0,
                    1.0 / 362880.0,
                    -1.0 / 39916800.0,
                ],
            ),
            poly(
                u,
                &[
                    0.5,
                    -1.0 / 24.0,
                    1.0 / 720.0,
                    -1.0 / 40320.0,
                    1.0 / 3628800.0,
                    -1.0 / 479001600.0,
                ],
            ),
        )
    } else {
        let (mut a, mut b) = ([0.0; N], [0.0; N]);
        for (i, u) in u.to_array().into_iter().enumerate() {
            (a[i], b[i]) = sinc_and_cosc_scalar(u);
        }
        (V::from_array(a), V::from_array(b))
    }
}

/// [`sinc_and_cosc`] of one lane.
#[cold]
fn sinc_and_cosc_scalar(u: f64) -> (f64, f64) {
    if u < 0.02 {
        let (s, c) = sinc_and_cosc(crate::simd::Portable::<1>::splat(u));
        (s.to_array()[0], c.to_array()[0])
    } else {
        let x = u.sqrt();
        let (s, c) = x.sin_cos();
        (s / x, (1.0 - c) / u)
    }
}

/// `c0 + u (c1 + u (c2 + …))`.
#[inline(always)]
fn poly<V: Lanes<L>, const L: usize, const N: usize>(u: V, c: &[f64; N]) -> V {
    let mut p = V::splat(c[N - 1]);
    for &ci in c[..N - 1].iter().rev() {
        p = p.mul_add(u, V::splat(ci));
    }
    p
}

/// The drift rotation of the position-Verlet step on row-major directors
/// (`_get_rotation_matrix`, docs/models.md §3.7):
/// ```text
/// Q ← R Q,   R = exp(−h [ω]×) = I − a [ω]× + b [ω]×²,
/// a = h sin x / x,  b = h² (1 − cos x)/x²,  x = h|ω|,  [ω]×² = ω ωᵀ − |ω|² I
/// ```
/// PyElastica forms `R` from `u = ω/(|ω| + 1e-14)` and `sin x`, `1 − cos x`: the same matrix
/// up to `h·1e-14` absolutely (the regularisation), without a square root or a division.
/// The product is formed as `Q + (R − I) Q`, which rounds the small change, not `R`.
#[inline(always)]
pub(crate) fn rotate<V: Lanes<N>, const N: usize>(h: f64, w: [V; 3], q: &[V; 9]) -> [V; 9] {
    let [w0, w1, w2] = w;
    let u = dot(w, w) * V::splat(h * h);
    let (sinc, cosc) = sinc_and_cosc(u);
    let a = sinc * V::splat(h);
    let b = cosc * V::splat(h * h);
    let (bw0, bw1, bw2) = (b * w0, b * w1, b * w2);
    let (aw0, aw1, aw2) = (a * w0, a * w1, a * w2);
    let (b01, b02, b12) = (bw0 * w1, bw0 * w2, bw1 * w2);
    let (b00, b11, b22) = (bw0 * w0, bw1 * w1, bw2 * w2);
    // R − I
    let d = [
        -(b11 + b22),
        aw2 + b01,
        b02 - aw1,
        b01 - aw2,
        -(b00 + b22),
        aw0 + b12,
        aw1 + b02,
        b12 - aw0,
        -(b00 + b11),
    ];
    let one = V::splat(1.0);
    let r: [V; 9] = core::array::from_fn(|e| if e % 4 == 0 { one + d[e] } else { d[e] });
    core::array::from_fn(|e| {
        let (i, c) = (e / 3, e % 3);
        r[3 * i] * q[c] + r[3 * i + 1] * q[3 + c] + r[3 * i + 2] * q[6 + c]
    })
}

/// `θ / sin θ` of `_inv_rotate` (docs/models.md §3.2) from `s² = sin²(θ/2) = (3 − tr R)/4`,
/// by the series of `asin(s)/(s √(1 − s²))`:
/// ```text
/// θ / sin θ = Σ c_n s²ⁿ,   c_0 = 1,  c_n = c_{n−1}·2n/(2n + 1)
///           = 1 + 2/3 s² + 8/15 s⁴ + 16/35 s⁶ + 128/315 s⁸ + …
/// ```
/// (three terms for `s² < 1e-6`, nine for `s² < 0.01`, i.e. θ < 0.2, truncation below
/// 1e-18; per lane beyond, from PyElastica's `θ = arccos(½ clip(tr R, −1, 3) − ½) + 1e-14`).
/// PyElastica's `arccos` of a number near 1 and its `+ 1e-14` change `θ/sin θ` only at
/// round-off (`d(θ/sin θ)/dθ = θ/3`), so this is the same factor without `acos`, `sin`, a
/// square root or a division.
#[inline(always)]
pub(crate) fn theta_over_sin<V: Lanes<N>, const N: usize>(s2: V, trace: V) -> V {
    if s2.all_lt(1e-6) {
        poly(s2, &[1.0, 2.0 / 3.0, 8.0 / 15.0])
    } else if s2.all_lt(0.01) {
        poly(s2, &THETA_OVER_SIN)
    } else {
        let (s2, trace) = (s2.to_array(), trace.to_array());
        V::from_array(core::array::from_fn(|i| {
            theta_over_sin_scalar(s2[i], trace[i])
        }))
    }
}

/// `c_0 … c_8` of [`theta_over_sin`].
const THETA_OVER_SIN: [f64; 9] = [
    1.0,
    2.0 / 3.0,
    8.0 / 15.0,
    16.0 / 35.0,
    128.0 / 315.0,
    256.0 / 693.0,
    1024.0 / 3003.0,
    2048.0 / 6435.0,
    32768.0 / 109395.0,
];

/// [`theta_over_sin`] of one lane.
#[cold]
fn theta_over_sin_scalar(s2: f64, trace: f64) -> f64 {
    if s2 < 0.01 {
        poly(crate::simd::Portable::<1>::splat(s2), &THETA_OVER_SIN).to_array()[0]
    } else {
        let theta = acos(0.5 * trace.clamp(-1.0, 3.0) - 0.5, Fidelity::Fast) + 1e-14;
        theta / sin(theta, Fidelity::Fast)
    }
}

/// `c^e` for a damper coefficient `c = e^λ` (`ln c` given) and a dilatation `e` near 1:
/// ```text
/// c^e = c · exp((e − 1) ln c),   exp y = 1 + y + y²/2 + …
///       (6 terms for |y| ≤ 2e-3, 9 for |y| ≤ 1/16)
/// ```
/// as the scalar [`pow_near_one`](crate::damping) (libm `powf` per lane beyond).
#[inline(always)]
pub(crate) fn pow_near_one<V: Lanes<N>, const N: usize>(c: V, ln_c: V, e: V) -> V {
    let y = (e - V::splat(1.0)) * ln_c;
    let ay = y.abs();
    if ay.all_lt(2e-3) {
        c * poly(
            y,
            &[1.0, 1.0, 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0],
        )
    } else if ay.all_lt(0.0625) {
        c * poly(
            y,
            &[
                1.0,
                1.0,
                1.0 / 2.0,
                1.0 / 6.0,
                1.0 / 24.0,
                1.0 / 120.0,
                1.0 / 720.0,
                1.0 / 5040.0,
                1.0 / 40320.0,
            ],
        )
    } else {
        let (c, ln_c, e) = (c.to_array(), ln_c.to_array(), e.to_array());
        V::from_array(core::array::from_fn(|i| {
            crate::damping::pow_near_one(c[i], ln_c[i], e[i])
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Portable;

    type P = Portable<4>;

    fn one(x: P) -> f64 {
        x.to_array()[0]
    }

    #[test]
    fn series_match_libm() {
        for i in 0..=3000 {
            let x = 0.3 * (i as f64 / 3000.0).powi(2);
            let u = x * x;
            let (s, c) = sinc_and_cosc(P::splat(u));
            if x > 1e-3 {
                let (sl, cl) = x.sin_cos();
                assert!((one(s) - sl / x).abs() < 2e-16, "sinc {x}");
                // libm's 1 − cos x loses bits for small x: compare with its own error
                let tol = 2e-16 + 2.0 * f64::EPSILON / u;
                assert!((one(c) - (1.0 - cl) / u).abs() < tol, "cosc {x}");
            }
            // θ/sin θ from s² = sin²(θ/2)
            let theta = x;
            let s2 = (theta / 2.0).sin().powi(2);
            let g = one(theta_over_sin(P::splat(s2), P::splat(3.0 - 4.0 * s2)));
            let want = if theta > 0.0 {
                theta / theta.sin()
            } else {
                1.0
            };
            // beyond the series, θ comes from arccos of the rounded trace (as PyElastica's)
            let tol = if s2 < 0.01 { 4e-16 } else { 4e-15 };
            assert!((g - want).abs() < tol, "θ/sin θ at {theta}: {g} vs {want}");
        }
        for &c in &[0.9195_f64, 0.9589, 0.9996] {
            for i in 0..200 {
                let e = 0.9 + 0.2 * i as f64 / 200.0;
                let got = one(pow_near_one(P::splat(c), P::splat(c.ln()), P::splat(e)));
                assert!((got - c.powf(e)).abs() < 4e-16, "{c}^{e}");
            }
        }
    }

    #[test]
    fn rotate_is_exp_of_minus_h_omega() {
        let w = fastrod_core::Vec3::new(0.3, -1.2, 2.0);
        for h in [1e-5, 0.05, 0.5] {
            let q = fastrod_core::so3::exp(fastrod_core::Vec3::new(0.2, 0.1, -0.4));
            let lanes: [P; 9] = core::array::from_fn(|e| P::splat(q.0[e / 3][e % 3]));
            let got = rotate(h, [0, 1, 2].map(|a| P::splat(w[a])), &lanes);
            let want = fastrod_core::so3::exp(w * -h) * q;
            for (e, got) in got.into_iter().enumerate() {
                assert!((one(got) - want.0[e / 3][e % 3]).abs() < 1e-15, "h = {h}");
            }
        }
    }
}
