//! `ε = ε̄ + A·c` and the posture of every node in one pass, for per-frame reconstruction.

use crate::arm::Arm;
use crate::kinematics::Posture;
use crate::linalg::{Mat3, Vec3};
use crate::linear_map::LinearStrainMap;
use crate::objective::batched::kernel::{exp_matrix, rodrigues};
#[cfg(target_arch = "x86_64")]
use crate::objective::batched::lanes::Avx4;
use crate::objective::batched::lanes::{Compute, F64x4, Plain, arr3};
use crate::strain::{Strain, StrainComponent};

/// Lanes of the element-parallel phase.
const L: usize = 4;

/// The strains of a linear map and the posture they integrate to, fused:
/// ```text
/// phase 1, four grid points per operation (no dependency between points):
///   κ_i = κ̄_i + A_κ,i·c,   ν_k = ν̄_k + A_ν,k·c     (only the columns of each axis' span)
///   E_i = Exp(D0_i κ_i)                              (Rodrigues, Taylor coefficients)
/// phase 2, the recursion (docs/conventions.md §2), on the columns of R as lane vectors:
///   R_{i+1}[:, j] = Σ_l R_i[:, l]·E_i[l][j],   x_{k+1} = x_k + Σ_l R_k[:, l]·(l0_k ν_k)_l
/// ```
/// The same posture as [`LinearStrainMap::apply_into`] followed by
/// [`integrate_into`](crate::integrate_into), to round-off (phase 2 performs exactly the
/// multiply–adds of `integrate_into`, three rows at a time). Written by hand, and split in
/// two phases on AVX registers when the CPU has them, for the per-frame latency target
/// (network + posture of all 101 nodes ≤ 2.5 µs for BR2): in one scalar loop the rotation
/// steps' arithmetic and the spilled registers of the 3×3 products, not the recursion's
/// latency, bound the time per element (≈ 2 µs for 100 elements; ≈ 1 µs fused).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearPosture {
    elements: usize,
    parameters: usize,
    /// Grid points of `κ` rounded up to whole lane vectors.
    kappa_points: usize,
    nu_points: usize,
    /// Per axis of `κ` then `ν`, per block of four grid points: the offset, then one
    /// profile per column of the axis' span (four values each), so that a block is read
    /// front to back.
    axes: [Vec<f64>; 6],
    spans: [std::ops::Range<usize>; 6],
    nu_active: bool,
    /// `D0_i` (padded with zeros).
    d0: Vec<f64>,
    l0: Vec<f64>,
    /// `ν̄_k` and `l0_k ν̄_k` (the strains and levers when no column changes `ν`).
    nu_offset: Vec<Vec3>,
    lever_offset: Vec<Vec3>,
    base: (Mat3, Vec3),
}

/// Buffers of [`LinearPosture::integrate_into`].
#[derive(Clone, Debug)]
pub struct LinearPostureScratch {
    /// `E_i` entries, entry-major (`[entry][point]`).
    step: [Vec<f64>; 9],
    /// `l0_k ν_k` (when the map changes `ν`).
    lever: Vec<Vec3>,
}

impl LinearPosture {
    /// The fused form of `map` on `arm`.
    ///
    /// # Panics
    /// If the map is on another grid than the arm.
    #[must_use]
    pub fn new(arm: &Arm, map: &LinearStrainMap) -> LinearPosture {
        let n = arm.elements();
        assert_eq!(map.elements(), n, "map and arm on different grids");
        let p = map.parameters();
        let kappa_points = (n - 1).div_ceil(L) * L;
        let nu_points = n.div_ceil(L) * L;
        let spans: [std::ops::Range<usize>; 6] =
            core::array::from_fn(|c| map.span(StrainComponent::ALL[c]));
        let axes = core::array::from_fn(|c| {
            let (points, count) = if c < 3 {
                (kappa_points, n - 1)
            } else {
                (nu_points, n)
            };
            let a = c % 3;
            let width = 1 + spans[c].len();
            let mut v = vec![0.0; points * width];
            for i in 0..count {
                let (off, block) = if c < 3 {
                    (map.offset().kappa[i][a], map.kappa_block(i))
                } else {
                    (map.offset().nu[i][a], map.nu_block(i))
                };
                let at = (i / L) * width * L + i % L;
                v[at] = off;
                for (q, j) in spans[c].clone().enumerate() {
                    v[at + (1 + q) * L] = block[a * p + j];
                }
            }
            v
        });
        let mut d0 = arm.rest_voronoi_lengths().to_vec();
        d0.resize(kappa_points, 0.0);
        let base = arm.base();
        LinearPosture {
            elements: n,
            parameters: p,
            kappa_points,
            nu_points,
            axes,
            nu_active: map.changes().1,
            spans,
            d0,
            l0: arm.rest_lengths().to_vec(),
            nu_offset: map.offset().nu.clone(),
            lever_offset: map
                .offset()
                .nu
                .iter()
                .zip(arm.rest_lengths())
                .map(|(v, l)| *v * *l)
                .collect(),
            base: (base.lab_from_material, base.position),
        }
    }

    /// Number of coefficients.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.parameters
    }

    /// Buffers for one thread.
    #[must_use]
    pub fn scratch(&self) -> LinearPostureScratch {
        LinearPostureScratch {
            step: core::array::from_fn(|_| vec![0.0; self.kappa_points]),
            lever: vec![Vec3::ZERO; if self.nu_active { self.nu_points } else { 0 }],
        }
    }

    /// The strains `ε̄ + A·c` into `strain` and their posture into `posture`.
    /// Allocation-free.
    ///
    /// # Panics
    /// If `c`, `strain`, `posture` or `scratch` do not fit the map.
    pub fn integrate_into(
        &self,
        c: &[f64],
        strain: &mut Strain,
        posture: &mut Posture,
        scratch: &mut LinearPostureScratch,
    ) {
        let n = self.elements;
        assert_eq!(c.len(), self.parameters, "coefficient count");
        assert!(
            strain.nu.len() == n && strain.kappa.len() + 1 == n && posture.elements() == n,
            "strain or posture on another grid"
        );
        assert_eq!(
            scratch.step[0].len(),
            self.kappa_points,
            "scratch of another map"
        );
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features `integrate_avx` is compiled for.
            unsafe { integrate_avx(self, c, strain, posture, scratch) };
            return;
        }
        integrate_body::<Plain<F64x4>>(self, c, strain, posture, scratch);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn integrate_avx(
    m: &LinearPosture,
    c: &[f64],
    strain: &mut Strain,
    posture: &mut Posture,
    scratch: &mut LinearPostureScratch,
) {
    integrate_body::<Avx4>(m, c, strain, posture, scratch);
}

/// One axis of `ε̄ + A·c` at points `i..i+4` (`i` a multiple of four).
#[inline(always)]
fn axis_at<C: Compute<Store = F64x4>>(
    v: &[f64],
    span: &std::ops::Range<usize>,
    c: &[f64],
    i: usize,
) -> C {
    let width = (1 + span.len()) * L;
    let block = &v[i / L * width..(i / L + 1) * width];
    let (offset, columns) = block.split_at(L);
    let mut out = load4::<C>(offset, 0);
    for (col, cj) in columns.chunks_exact(L).zip(&c[span.clone()]) {
        out = load4::<C>(col, 0).madd(C::splat(*cj), out);
    }
    out
}

/// `v[at..at + 4]` into a lane vector.
#[inline(always)]
fn load4<C: Compute<Store = F64x4>>(v: &[f64], at: usize) -> C {
    let v: &[f64; L] = v[at..at + L].try_into().expect("four values");
    C::load(F64x4(*v))
}

#[inline(always)]
fn integrate_body<C: Compute<Store = F64x4>>(
    m: &LinearPosture,
    c: &[f64],
    strain: &mut Strain,
    posture: &mut Posture,
    scratch: &mut LinearPostureScratch,
) {
    let n = m.elements;
    let (kp, np) = (m.kappa_points, m.nu_points);
    // phase 1: strains and rotation steps, four points at a time
    for i in (0..kp).step_by(L) {
        let kap: [C; 3] = arr3!(a => axis_at::<C>(&m.axes[a], &m.spans[a], c, i));
        let d0 = load4::<C>(&m.d0, i);
        let phi = [kap[0] * d0, kap[1] * d0, kap[2] * d0];
        let t2 = phi[2].madd(phi[2], phi[1].madd(phi[1], phi[0] * phi[0]));
        let [a, b, _] = rodrigues::<C, false>(t2);
        let e = exp_matrix(phi, t2, a, b);
        for (q, entry) in e.iter().flatten().enumerate() {
            scratch.step[q][i..i + L].copy_from_slice(&entry.store().0);
        }
        let kap = arr3!(a => kap[a].store().0);
        let end = (i + L).min(n - 1);
        for (l, out) in strain.kappa[i..end].iter_mut().enumerate() {
            *out = Vec3([kap[0][l], kap[1][l], kap[2][l]]);
        }
    }
    let lever: &[Vec3] = if m.nu_active {
        for k in (0..np).step_by(L) {
            let nu = arr3!(a => axis_at::<C>(&m.axes[3 + a], &m.spans[3 + a], c, k).store().0);
            let end = (k + L).min(n);
            let out = strain.nu[k..end]
                .iter_mut()
                .zip(&mut scratch.lever[k..end])
                .zip(&m.l0[k..end]);
            for (l, ((s, lv), l0)) in out.enumerate() {
                *s = Vec3([nu[0][l], nu[1][l], nu[2][l]]);
                *lv = *s * *l0;
            }
        }
        &scratch.lever[..n]
    } else {
        strain.nu.copy_from_slice(&m.nu_offset);
        &m.lever_offset[..n]
    };
    // phase 2: the recursion, one element at a time, on the columns of R_k as lane
    // vectors (the fourth lane is zero): R_{k+1}[:, j] = Σ_l R_k[:, l]·E[l][j] and
    // x_{k+1} = x_k + Σ_l R_k[:, l]·(l0ν)_l, the operations (and roundings) of
    // `fused::mat_mul` / `fused::mat_vec` three rows at a time. Slices of known length:
    // no bounds checks in the loop.
    let (r0, x0) = m.base;
    let r = &r0.0;
    let mut col: [C; 3] = arr3!(j => C::load(F64x4([r[0][j], r[1][j], r[2][j], 0.0])));
    let mut xv = C::load(F64x4([x0.0[0], x0.0[1], x0.0[2], 0.0]));
    let [s0, s1, s2, s3, s4, s5, s6, s7, s8] = &scratch.step;
    let (s0, s1, s2, s3, s4, s5, s6, s7, s8) = (
        &s0[..n - 1],
        &s1[..n - 1],
        &s2[..n - 1],
        &s3[..n - 1],
        &s4[..n - 1],
        &s5[..n - 1],
        &s6[..n - 1],
        &s7[..n - 1],
        &s8[..n - 1],
    );
    let position = &mut posture.position[..n + 1];
    let frames = &mut posture.lab_from_material[..n];
    position[0] = x0;
    frames[0] = r0;
    for k in 0..n {
        let lv = lever[k].0;
        xv += columns(&col, lv[0], lv[1], lv[2]);
        let xs = xv.store().0;
        position[k + 1] = Vec3([xs[0], xs[1], xs[2]]);
        if k + 1 == n {
            break;
        }
        col = [
            columns(&col, s0[k], s3[k], s6[k]),
            columns(&col, s1[k], s4[k], s7[k]),
            columns(&col, s2[k], s5[k], s8[k]),
        ];
        let [a, b, c] = [col[0].store().0, col[1].store().0, col[2].store().0];
        frames[k + 1] = Mat3([[a[0], b[0], c[0]], [a[1], b[1], c[1]], [a[2], b[2], c[2]]]);
    }
}

/// `c₀·a + c₁·b + c₂·c` (in that order, as `fused::mat_vec` per row).
#[inline(always)]
fn columns<C: Compute>(col: &[C; 3], a: f64, b: f64, c: f64) -> C {
    col[2].madd(
        C::splat_f64(c),
        col[1].madd(C::splat_f64(b), col[0] * C::splat_f64(a)),
    )
}
