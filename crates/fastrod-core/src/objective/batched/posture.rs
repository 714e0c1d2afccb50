//! `ε = ε̄ + A·c` and the posture of every node in one pass, for per-frame reconstruction.

use crate::arm::Arm;
use crate::kinematics::Posture;
use crate::linalg::{Mat3, Vec3, fused};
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
/// phase 2, the recursion (conventions §2):
///   R_{i+1} = R_i·E_i,   x_{k+1} = x_k + R_k·(l0_k ν_k)
/// ```
/// The same posture as [`LinearStrainMap::apply_into`] followed by
/// [`integrate_into`](crate::integrate_into), to round-off. Written by hand (and split in
/// two phases, the first on AVX registers when the CPU has them) for the per-frame latency
/// target (network + posture of all 101 nodes ≤ 2.5 µs for BR2): in one loop, the
/// rotation steps' arithmetic, not the recursion, bounds the time per element.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearPosture {
    elements: usize,
    parameters: usize,
    /// Grid points of `κ` rounded up to whole lane vectors.
    kappa_points: usize,
    nu_points: usize,
    /// Per axis of `κ` then `ν`: the offset (`points` values) followed by one profile per
    /// column of the axis' span (`points` values each).
    axes: [Vec<f64>; 6],
    spans: [std::ops::Range<usize>; 6],
    nu_active: bool,
    /// `D0_i` (padded with zeros).
    d0: Vec<f64>,
    l0: Vec<f64>,
    base: (Mat3, Vec3),
}

/// Buffers of [`LinearPosture::integrate_into`].
#[derive(Clone, Debug)]
pub struct LinearPostureScratch {
    /// `E_i` entries, entry-major (`[entry][point]`).
    step: [Vec<f64>; 9],
    /// `κ_i` per axis.
    kappa: [Vec<f64>; 3],
    /// `ν_k` per axis.
    nu: [Vec<f64>; 3],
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
            let mut v = vec![0.0; points * (1 + spans[c].len())];
            for i in 0..count {
                let (off, block) = if c < 3 {
                    (map.offset().kappa[i][a], map.kappa_block(i))
                } else {
                    (map.offset().nu[i][a], map.nu_block(i))
                };
                v[i] = off;
                for (q, j) in spans[c].clone().enumerate() {
                    v[(1 + q) * points + i] = block[a * p + j];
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
            kappa: core::array::from_fn(|_| vec![0.0; self.kappa_points]),
            nu: core::array::from_fn(|_| vec![0.0; self.nu_points]),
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
        if std::is_x86_feature_detected!("fma") && std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the features `integrate_avx` is compiled for.
            unsafe { integrate_avx(self, c, strain, posture, scratch) };
            return;
        }
        integrate_body::<Plain<F64x4>, false>(self, c, strain, posture, scratch);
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
    integrate_body::<Avx4, true>(m, c, strain, posture, scratch);
}

/// One axis of `ε̄ + A·c` at points `i..i+4`.
#[inline(always)]
fn axis_at<C: Compute<Store = F64x4>>(
    v: &[f64],
    points: usize,
    span: &std::ops::Range<usize>,
    c: &[f64],
    i: usize,
) -> C {
    let mut out = load4::<C>(v, i);
    for (q, j) in span.clone().enumerate() {
        out = load4::<C>(v, (1 + q) * points + i).madd(C::splat(c[j]), out);
    }
    out
}

/// `v[at..at + 4]` into a lane vector.
#[inline(always)]
fn load4<C: Compute<Store = F64x4>>(v: &[f64], at: usize) -> C {
    C::load(F64x4([v[at], v[at + 1], v[at + 2], v[at + 3]]))
}

#[inline(always)]
fn integrate_body<C: Compute<Store = F64x4>, const F: bool>(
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
        let kap: [C; 3] = arr3!(a => axis_at::<C>(&m.axes[a], kp, &m.spans[a], c, i));
        let d0 = load4::<C>(&m.d0, i);
        let phi = [kap[0] * d0, kap[1] * d0, kap[2] * d0];
        let t2 = phi[2].madd(phi[2], phi[1].madd(phi[1], phi[0] * phi[0]));
        let [a, b, _] = rodrigues::<C, false>(t2);
        let e = exp_matrix(phi, t2, a, b);
        for (q, entry) in e.iter().flatten().enumerate() {
            scratch.step[q][i..i + L].copy_from_slice(&entry.store().0);
        }
        for (ax, k) in kap.iter().enumerate() {
            scratch.kappa[ax][i..i + L].copy_from_slice(&k.store().0);
        }
    }
    if m.nu_active {
        for k in (0..np).step_by(L) {
            for ax in 0..3 {
                let v = axis_at::<C>(&m.axes[3 + ax], np, &m.spans[3 + ax], c, k);
                scratch.nu[ax][k..k + L].copy_from_slice(&v.store().0);
            }
        }
    } else {
        for ax in 0..3 {
            scratch.nu[ax][..np].copy_from_slice(&m.axes[3 + ax][..np]);
        }
    }
    // phase 2: the recursion, one element at a time
    let (mut r, mut x) = m.base;
    let step = &scratch.step;
    let (nu_axes, kappa) = (&scratch.nu, &scratch.kappa);
    let position = &mut posture.position[..n + 1];
    let frames = &mut posture.lab_from_material[..n];
    let (strain_kappa, strain_nu) = (&mut strain.kappa[..n - 1], &mut strain.nu[..n]);
    let l0 = &m.l0[..n];
    position[0] = x;
    frames[0] = r;
    for k in 0..n {
        let nu = Vec3([nu_axes[0][k], nu_axes[1][k], nu_axes[2][k]]);
        strain_nu[k] = nu;
        x += fused::mat_vec::<F>(&r, nu * l0[k]);
        position[k + 1] = x;
        if k + 1 < n {
            strain_kappa[k] = Vec3([kappa[0][k], kappa[1][k], kappa[2][k]]);
            let e = Mat3([
                [step[0][k], step[1][k], step[2][k]],
                [step[3][k], step[4][k], step[5][k]],
                [step[6][k], step[7][k], step[8][k]],
            ]);
            r = fused::mat_mul::<F>(&r, &e);
            frames[k + 1] = r;
        }
    }
}
