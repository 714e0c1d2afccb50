//! The batched forward pass, marker terms and reverse sweep, written once over
//! [`Compute`] and compiled twice: over [`Plain`](super::lanes::Plain) for any CPU and over
//! the AVX register types inside `avx2,fma` functions.

use std::ops::Range;

use crate::objective::batched::lanes::{
    Compute, LaneScalar, Lanes, M3, V3, add, arr3, cross, dot, load3, load33, mat_mul, mat_t_vec,
    mat_vec, scale, sp3, splat3, store3, store33, sub,
};
use crate::objective::batched::objective::{BatchedObjective, BatchedScratch, BatchedTerms};
use crate::so3;

/// The scalar of a compute type.
type Scalar<C> = <<C as Compute>::Store as Lanes>::Scalar;

// The Rodrigues coefficients and `Exp` below are those of `so3` (the same series table,
// `so3::RODRIGUES_SERIES`, and the same formulas), written again over `Compute`: here one
// branch serves all lanes of a register (on the largest `θ²` of the lanes), the term
// count follows the lane precision (`LaneScalar::SERIES_TERMS`, fewer for `f32`), and
// every operation is a lane-wide FMA the vectoriser keeps in AVX registers. The scalar
// `so3` versions branch per angle on `f64`; calling them lane by lane would serialise the
// kernel (the libm path below does so, for correctness only).

/// Horner's rule for the first `N` terms of a series in `t`, lane-wide.
#[inline(always)]
fn horner<C: Compute, const N: usize>(k: &[f64; 9], t: C) -> C {
    let mut v = C::splat_f64(k[N - 1]);
    let mut i = N - 1;
    while i > 0 {
        i -= 1;
        v = v.madd(t, C::splat_f64(k[i]));
    }
    v
}

#[inline(always)]
fn series<C: Compute, const N: usize, const WANT_C: bool>(t: C) -> V3<C> {
    let c = if WANT_C {
        horner::<C, N>(&so3::RODRIGUES_SERIES[2], t)
    } else {
        C::zero()
    };
    [
        horner::<C, N>(&so3::RODRIGUES_SERIES[0], t),
        horner::<C, N>(&so3::RODRIGUES_SERIES[1], t),
        c,
    ]
}

/// The Rodrigues coefficients `(a, b, c)` of `θ²` per lane (`c` only when `WANT_C`):
/// ```text
/// a = sin θ/θ,   b = (1 − cos θ)/θ²,   c = (θ − sin θ)/θ³
/// ```
/// by their Taylor polynomials in `θ²` when every lane has `θ² ≤ 1/4` (as many terms as
/// the lane precision needs, fewer when every lane has `θ² ≤ 0.01`), else lane by lane
/// through [`so3::rodrigues_coefficients`] (libm beyond `θ = 1/2`: a rod element never
/// bends that much in practice, so this path is for correctness only).
#[inline(always)]
pub(crate) fn rodrigues<C: Compute, const WANT_C: bool>(t: C) -> V3<C> {
    let max = t.max_lane();
    if max <= so3::SERIES_THETA2_MAX {
        let terms = Scalar::<C>::SERIES_TERMS[usize::from(max > 0.01)];
        return match terms {
            3 => series::<C, 3, WANT_C>(t),
            5 => series::<C, 5, WANT_C>(t),
            6 => series::<C, 6, WANT_C>(t),
            _ => series::<C, 9, WANT_C>(t),
        };
    }
    let c = rodrigues_lanewise(t.store());
    arr3!(i => C::load(c[i]))
}

#[inline(never)]
#[cold]
fn rodrigues_lanewise<V: Lanes>(t: V) -> V3<V> {
    let mut out = [V::zero(); 3];
    for l in 0..V::LANES {
        let (a, b, c) = so3::rodrigues_coefficients(t.lane(l).to_f64());
        out[0].set_lane(l, V::Scalar::from_f64(a));
        out[1].set_lane(l, V::Scalar::from_f64(b));
        out[2].set_lane(l, V::Scalar::from_f64(c));
    }
    out
}

/// Rodrigues' formula per lane from the coefficients:
/// ```text
/// Exp(φ) = cos θ·I + a·hat(φ) + b·φφᵀ,   cos θ = 1 − b·θ²
/// ```
/// (`so3::exp`'s formula, lane-wide: see the note on [`rodrigues`]).
#[inline(always)]
pub(crate) fn exp_matrix<C: Compute>(phi: V3<C>, theta2: C, a: C, b: C) -> M3<C> {
    let [x, y, z] = phi;
    let cos = (-b).madd(theta2, C::splat_f64(1.0));
    let (bx, by, bz) = (b * x, b * y, b * z);
    let (ax, ay, az) = (a * x, a * y, a * z);
    [
        [bx.madd(x, cos), bx.madd(y, -az), bx.madd(z, ay)],
        [by.madd(x, az), by.madd(y, cos), by.madd(z, -ax)],
        [bz.madd(x, -ay), bz.madd(y, ax), bz.madd(z, cos)],
    ]
}

/// `φ × v` and `φ(φ·v) − θ²v`: `hat(φ)·v` and `hat(φ)²·v`.
#[inline(always)]
fn hat_and_hat2<C: Compute>(phi: V3<C>, theta2: C, v: V3<C>) -> (V3<C>, V3<C>) {
    let w = cross(phi, v);
    let d = dot(phi, v);
    let t = arr3!(i => phi[i].madd(d, -(theta2 * v[i])));
    (w, t)
}

/// `I + p·hat(φ) + q·hat(φ)²` applied to `v`, given `hat(φ)·v` and `hat(φ)²·v`.
#[inline(always)]
fn combine<C: Compute>(v: V3<C>, w: V3<C>, t: V3<C>, p: C, q: C) -> V3<C> {
    arr3!(i => p.madd(w[i], q.madd(t[i], v[i])))
}

/// `ε̄ + A·α` at one grid point: per axis `a`, the offset plus the columns of its span
/// (`cols` holds the span entries of the three axes in turn).
#[inline(always)]
fn strain_at<C: Compute>(
    offset: &[Scalar<C>; 3],
    cols: &[Scalar<C>],
    spans: &[Range<usize>; 3],
    alpha: &[C::Store],
) -> V3<C> {
    let mut out = sp3::<C>(offset);
    let mut at = 0;
    for (a, v) in out.iter_mut().enumerate() {
        let span = spans[a].clone();
        let c = &cols[at..at + span.len()];
        at += span.len();
        for (cj, aj) in c.iter().zip(&alpha[span]) {
            *v = C::splat(*cj).madd(C::load(*aj), *v);
        }
    }
    out
}

/// `∂J/∂α += A_pointᵀ·g`, over the same spans.
#[inline(always)]
fn pull_back<C: Compute>(
    gradient: &mut [C::Store],
    cols: &[Scalar<C>],
    spans: &[Range<usize>; 3],
    g: V3<C>,
) {
    let mut at = 0;
    for (a, ga) in g.iter().enumerate() {
        let span = spans[a].clone();
        let c = &cols[at..at + span.len()];
        at += span.len();
        for (gj, cj) in gradient[span].iter_mut().zip(c) {
            *gj = C::splat(*cj).madd(*ga, C::load(*gj)).store();
        }
    }
}

/// `(Aᵀ B)_ij = Σ_l A_li B_lj`.
#[inline(always)]
fn column_dot<C: Compute>(a: &M3<C>, b: &M3<C>, i: usize, j: usize) -> C {
    a[2][i].madd(b[2][j], a[1][i].madd(b[1][j], a[0][i] * b[0][j]))
}

/// `Σ_a w_a·d_a²` added to `acc`.
#[inline(always)]
fn weighted_square<C: Compute>(w: V3<C>, d: V3<C>, acc: C) -> C {
    let mut acc = acc;
    for a in 0..3 {
        acc = (w[a] * d[a]).madd(d[a], acc);
    }
    acc
}

/// The forward pass, the marker terms and (when `GRAD`) the reverse sweep of every lane;
/// the equations are those of [`BatchedObjective`] and `objective/adjoint.rs`:
/// ```text
/// forward:  ε_k = ε̄_k + A_k·α,   x_{k+1} = x_k + l0_k·R_k·ν_k,   R_{k+1} = R_k·Exp(D0_k κ_k)
///           x(s_m) = x_k + a_m·R_k ν_k,   R(s_m) = R_i·Exp(h_m κ_i)
///           U = ½ Σ w (ε − ε°)²,   Φ = Σ_m valid_m·(|Δx_m|²/L² + ‖ΔR_m‖²_F/8)
/// markers:  g_x = w_x·Δx_m,   g_R = w_R·vee(R̂ᵀR − RᵀR̂)
/// reverse:  body_k = l0_k·Λ_k + Σ_{m in k} a_m·R_kᵀ g_x,m
///           ∂J/∂ν_k = body_k + l0_k S_k (ν_k − ν°_k)
///           μ_k     = E_k·μ_{k+1} + ν_k × body_k + Σ_{m on span k} Exp(h_m κ_k)·g_R,m
///           ∂J/∂κ_k = D0_k·Jr_kᵀ μ_{k+1} + Σ_{m on span k} h_m·Jr(h_m κ_k)ᵀ g_R,m + D0_k B_k (κ_k − κ°_k)
///           Λ_{k−1} = E_{k−1}·(Λ_k + Σ_{m in k} R_kᵀ g_x,m),   ∂J/∂α = Σ_k A_kᵀ·∂J/∂ε_k
/// ```
#[inline(always)]
pub(super) fn evaluate<C: Compute, const GRAD: bool>(
    o: &BatchedObjective<C::Store>,
    s: &mut BatchedScratch<C::Store>,
) -> BatchedTerms<C::Store> {
    let n = o.elements;
    let markers = &o.markers[..];
    let nm = markers.len();
    let kspans: [Range<usize>; 3] = arr3!(a => o.spans[a].clone());
    let nspans: [Range<usize>; 3] = arr3!(a => o.spans[3 + a].clone());
    let (ks, ns) = (o.kappa_stride, o.nu_stride);
    let BatchedScratch {
        coefficients,
        gradient,
        measured,
        kappa,
        coef,
        nu,
        marker_x,
        marker_r,
        marker_frame,
        marker_phi,
        marker_coef,
        g_body,
        g_rot,
        g_kappa,
    } = s;
    let alpha = &coefficients[..];
    let kappa = &mut kappa[..n - 1];
    let coef = &mut coef[..n - 1];

    // ---- forward: strains, posture, energy, marker poses
    let mut r: M3<C> = arr3!(i => splat3(o.base_r[i]));
    let mut x: V3<C> = splat3(o.base_x);
    let mut u2 = C::zero();
    let (mut pc, mut rc) = (0, 0);
    while rc < nm && markers[rc].attach.is_none() {
        marker_r[rc] = store33(r);
        rc += 1;
    }
    for k in 0..n {
        let nu_k = if o.nu_active {
            let v = strain_at(
                &o.nu_offset[k],
                &o.nu_columns[k * ns..(k + 1) * ns],
                &nspans,
                alpha,
            );
            u2 = weighted_square(
                sp3::<C>(&o.nu_weight[k]),
                sub(v, sp3::<C>(&o.nu_rest[k])),
                u2,
            );
            if GRAD {
                nu[k] = store3(v);
            }
            v
        } else {
            sp3::<C>(&o.nu_offset[k])
        };
        while pc < nm && markers[pc].element == k {
            let lever = scale(nu_k, C::splat(markers[pc].offset));
            marker_x[pc] = store3(add(x, mat_vec(&r, lever)));
            if GRAD {
                marker_frame[pc] = store33(r);
            }
            pc += 1;
        }
        if k + 1 == n {
            // the tip frame R_{n−1}
            while rc < nm {
                marker_r[rc] = store33(r);
                rc += 1;
            }
            break;
        }
        let kap = strain_at(
            &o.kappa_offset[k],
            &o.kappa_columns[k * ks..(k + 1) * ks],
            &kspans,
            alpha,
        );
        u2 = weighted_square(
            sp3::<C>(&o.kappa_weight[k]),
            sub(kap, sp3::<C>(&o.kappa_rest[k])),
            u2,
        );
        if GRAD {
            kappa[k] = store3(kap);
        }
        while rc < nm && markers[rc].attach == Some(k) {
            let phi = scale(kap, C::splat(markers[rc].h));
            let t2 = dot(phi, phi);
            let c = rodrigues::<C, GRAD>(t2);
            marker_r[rc] = store33(mat_mul(&r, &exp_matrix(phi, t2, c[0], c[1])));
            if GRAD {
                marker_phi[rc] = store3(phi);
                marker_coef[rc] = store3(c);
            }
            rc += 1;
        }
        x = add(x, mat_vec(&r, scale(nu_k, C::splat(o.l0[k]))));
        let phi = scale(kap, C::splat(o.d0[k]));
        let t2 = dot(phi, phi);
        let c = rodrigues::<C, GRAD>(t2);
        if GRAD {
            coef[k] = store3(c);
        }
        r = mat_mul(&r, &exp_matrix(phi, t2, c[0], c[1]));
    }
    debug_assert!(pc == nm && rc == nm, "every marker placed");

    // ---- marker terms: Φ and the direct gradients g_x, g_R
    let inv_l2 = C::splat_f64(o.inv_l2);
    let eighth = C::splat_f64(0.125);
    let (wx, wr) = (C::splat_f64(o.wx), C::splat_f64(o.wr));
    let mut phi_sum = C::zero();
    for m in 0..nm {
        let meas = &measured[m];
        let (mx, mr, valid) = (
            load3::<C>(&meas.x),
            load33::<C>(&meas.r),
            C::load(meas.valid),
        );
        let rm = &load33::<C>(&marker_r[m]);
        let dx = sub(load3::<C>(&marker_x[m]), mx);
        let mut dr2 = C::zero();
        for i in 0..3 {
            for j in 0..3 {
                let d = rm[i][j] - mr[i][j];
                dr2 = d.madd(d, dr2);
            }
        }
        let term = dot(dx, dx).madd(inv_l2, dr2 * eighth);
        phi_sum = valid.madd(term, phi_sum);
        if GRAD {
            let gx = scale(dx, wx * valid);
            g_body[m] = store3(mat_t_vec(&load33::<C>(&marker_frame[m]), gx));
            // A = R̂ᵀR, g_R = w_R·(A₂₁ − A₁₂, A₀₂ − A₂₀, A₁₀ − A₀₁)
            let w = wr * valid;
            let rt = &mr;
            let g = [
                (column_dot(rt, rm, 2, 1) - column_dot(rt, rm, 1, 2)) * w,
                (column_dot(rt, rm, 0, 2) - column_dot(rt, rm, 2, 0)) * w,
                (column_dot(rt, rm, 1, 0) - column_dot(rt, rm, 0, 1)) * w,
            ];
            if markers[m].between {
                let phi = load3::<C>(&marker_phi[m]);
                let c = load3::<C>(&marker_coef[m]);
                let (hv, h2v) = hat_and_hat2(phi, dot(phi, phi), g);
                g_rot[m] = store3(combine(g, hv, h2v, c[0], c[1]));
                g_kappa[m] = store3(scale(
                    combine(g, hv, h2v, c[1], c[2]),
                    C::splat(markers[m].h),
                ));
            } else {
                g_rot[m] = store3(g);
                g_kappa[m] = store3([C::zero(); 3]);
            }
        }
    }
    let half = C::splat_f64(0.5);
    let energy = u2 * half;
    let terms = BatchedTerms {
        energy: energy.store(),
        mismatch: phi_sum.store(),
        value: (C::splat_f64(0.5 * o.eta)).madd(phi_sum, energy).store(),
    };
    if !GRAD {
        return terms;
    }

    // ---- reverse sweep, tip to base
    for g in gradient.iter_mut() {
        *g = C::zero().store();
    }
    let zero3 = [C::zero(); 3];
    let (mut lam, mut mu_next) = (zero3, zero3);
    let (mut pc, mut rc) = (nm, nm);
    // element k's rotation step: κ_k, φ_k = D0_k κ_k, θ², (a, b, c); loaded one step ahead
    let (mut kap, mut phi, mut t2, mut c) = (zero3, zero3, C::zero(), zero3);
    for k in (0..n).rev() {
        let (mut g, mut ga) = (zero3, zero3);
        while pc > 0 && markers[pc - 1].element == k {
            pc -= 1;
            let gb = load3::<C>(&g_body[pc]);
            let a = C::splat(markers[pc].offset);
            g = add(g, gb);
            ga = arr3!(i => gb[i].madd(a, ga[i]));
        }
        let l0 = C::splat(o.l0[k]);
        let body: V3<C> = arr3!(i => lam[i].madd(l0, ga[i]));
        let nu_k = if o.nu_active {
            load3::<C>(&nu[k])
        } else {
            sp3::<C>(&o.nu_offset[k])
        };
        if o.want_nu {
            let (w, f) = (sp3::<C>(&o.nu_weight[k]), sp3::<C>(&o.nu_free));
            let d = sub(nu_k, sp3::<C>(&o.nu_rest[k]));
            let gn = arr3!(i => f[i] * w[i].madd(d[i], body[i]));
            pull_back(gradient, &o.nu_columns[k * ns..(k + 1) * ns], &nspans, gn);
        }
        let mut mu = cross(nu_k, body);
        let mut dk = zero3;
        if k + 1 < n {
            let (hv, h2v) = hat_and_hat2(phi, t2, mu_next);
            mu = add(mu, combine(mu_next, hv, h2v, c[0], c[1]));
            dk = scale(combine(mu_next, hv, h2v, c[1], c[2]), C::splat(o.d0[k]));
        }
        while rc > 0 && markers[rc - 1].attach == Some(k) {
            rc -= 1;
            mu = add(mu, load3::<C>(&g_rot[rc]));
            dk = add(dk, load3::<C>(&g_kappa[rc]));
        }
        if k + 1 < n && o.want_kappa {
            let (w, f) = (sp3::<C>(&o.kappa_weight[k]), sp3::<C>(&o.kappa_free));
            let d = sub(kap, sp3::<C>(&o.kappa_rest[k]));
            let gk = arr3!(i => f[i] * w[i].madd(d[i], dk[i]));
            pull_back(
                gradient,
                &o.kappa_columns[k * ks..(k + 1) * ks],
                &kspans,
                gk,
            );
        }
        if k > 0 {
            kap = load3::<C>(&kappa[k - 1]);
            phi = scale(kap, C::splat(o.d0[k - 1]));
            t2 = dot(phi, phi);
            c = load3::<C>(&coef[k - 1]);
            let v = add(lam, g);
            let (hv, h2v) = hat_and_hat2(phi, t2, v);
            lam = combine(v, hv, h2v, c[0], c[1]);
        }
        mu_next = mu;
    }
    terms
}
