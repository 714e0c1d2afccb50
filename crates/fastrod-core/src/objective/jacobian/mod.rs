//! The Jacobians of the marker poses: the forward-mode (tangent) sweep through a linear
//! strain map and the Gauss–Newton normal equations built from it (here and in
//! `tangent`), and the closed-form Jacobian of the serial chain with respect to every free
//! strain ([`ChainJacobian`], in `chain`), which `lm-full` builds its rows from. The two
//! agree (`J_basis = J_chain·A`) and pass the same finite-difference tests.
//!
//! In the residual form `J = ½|r|²` (`reference/adjoint/README.md` §4) the marker rows are
//! `√w_x·(x(s_m) − x_m)` and `√w_R·vec(R(s_m) − R_m)`. A perturbation `δc` moves the frames
//! by spatial rotations `δR = hat(δφ)·R` and the nodes by `δx`, which follow the chain
//! outward from the fixed base (`δφ_0 = δx_0 = 0`):
//! ```text
//! δx_{k+1} = δx_k + δφ_k × (x_{k+1} − x_k) + l0_k·R_k·δν_k
//! δφ_{k+1} = δφ_k + R_{k+1}·Jr(D0_k κ_k)·D0_k·δκ_k
//! marker:  δx(s) = δx_k + δφ_k × (x(s) − x_k) + a·R_k·δν_k
//!          δφ(s) = δφ_i + R(s)·Jr(h κ_i)·h·δκ_i
//! ```
//! (the spatial form of the tangent recursion of the reference, which saves the `E_kᵀ`
//! product per element). Because `‖hat(δφ)R‖²_F = 2|δφ|²`, the rotation rows contribute
//! `2w_R·J_φᵀJ_φ` to the Gauss–Newton matrix and `J_φᵀ·R(s)·g_R` to the gradient.

mod chain;
mod tangent;

pub use chain::{ChainJacobian, StrainVariable, StrainVariables};

use std::ops::Range;

use crate::arm::Arm;
use crate::dense::{axpy, dot};
use crate::linalg::Vec3;
use crate::linalg::fused::madd;
use crate::linear_map::{EnergyQuadratic, LinearStrainMap};
use crate::objective::energy::energy_weights;
use crate::objective::frame::MarkerFrame;
use crate::objective::mismatch::{Objective, ObjectiveTerms, Workspace, forward};
use crate::so3;
use crate::strain::{Strain, StrainComponent};
use tangent::tangent_sweep;

/// `∂x(s_m)/∂c` and the spatial `∂φ(s_m)/∂c` of every marker, `[marker][axis][parameter]`.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerJacobian {
    parameters: usize,
    /// `∂x(s_m)/∂c` [m per unit coefficient].
    pub position: Vec<f64>,
    /// Spatial rotation `∂φ(s_m)/∂c` with `δR = hat(δφ)·R` [rad per unit coefficient].
    pub rotation: Vec<f64>,
}

impl MarkerJacobian {
    /// A buffer for `markers` markers and `parameters` coefficients.
    #[must_use]
    pub fn new(markers: usize, parameters: usize) -> MarkerJacobian {
        MarkerJacobian {
            parameters,
            position: vec![0.0; markers * 3 * parameters],
            rotation: vec![0.0; markers * 3 * parameters],
        }
    }

    /// Number of coefficients.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.parameters
    }

    /// Row `axis` of marker `m`'s position block.
    #[must_use]
    pub fn position_row(&self, m: usize, axis: usize) -> &[f64] {
        let p = self.parameters;
        &self.position[(m * 3 + axis) * p..(m * 3 + axis + 1) * p]
    }

    /// Row `axis` of marker `m`'s rotation block.
    #[must_use]
    pub fn rotation_row(&self, m: usize, axis: usize) -> &[f64] {
        let p = self.parameters;
        &self.rotation[(m * 3 + axis) * p..(m * 3 + axis + 1) * p]
    }
}

/// The Gauss–Newton normal equations of `J` in coefficient space at one point:
/// `H = AᵀWA + Σ_m (w_x·J_xᵀJ_x + 2w_R·J_φᵀJ_φ)` and `g = ∂J/∂c`.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalEquations {
    /// Gauss–Newton matrix, row-major `p × p` (symmetric).
    pub hessian: Vec<f64>,
    /// Exact gradient `∂J/∂c`.
    pub gradient: Vec<f64>,
    /// The marker Jacobian it was built from.
    pub jacobian: MarkerJacobian,
    /// Scratch: the weighted marker rows `√(ω_m w)·J_r`, zero-padded to a multiple of
    /// [`GRAM_COLUMNS`] columns.
    rows: Vec<f64>,
}

impl NormalEquations {
    /// Buffers for `markers` markers and `parameters` coefficients.
    #[must_use]
    pub fn new(markers: usize, parameters: usize) -> NormalEquations {
        NormalEquations {
            hessian: vec![0.0; parameters * parameters],
            gradient: vec![0.0; parameters],
            jacobian: MarkerJacobian::new(markers, parameters),
            rows: Vec::new(),
        }
    }
}

/// The smallest column range holding every span (the columns that can change `κ`, i.e.
/// rotate frames: outside it the rotation Jacobian is zero).
fn hull(spans: &[Range<usize>; 3]) -> Range<usize> {
    let mut out: Option<Range<usize>> = None;
    for s in spans.iter().filter(|s| !s.is_empty()) {
        out = Some(match out {
            None => s.clone(),
            Some(o) => o.start.min(s.start)..o.end.max(s.end),
        });
    }
    out.unwrap_or(0..0)
}

impl Objective {
    /// The marker Jacobian `∂(x(s_m), φ(s_m))/∂c` at `c` (forward mode, `O(n·p)`).
    /// Leaves the posture and marker poses of `ε̄ + A·c` in `ws`. Allocation-free once
    /// `ws` has seen this `p`.
    ///
    /// # Panics
    /// If grids or sizes differ.
    pub fn marker_jacobian(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        coefficients: &[f64],
        ws: &mut Workspace,
        jacobian: &mut MarkerJacobian,
    ) {
        ws.with_strain(
            |s| apply_map_into(map, coefficients, s),
            |strain, ws| {
                forward(arm, strain, ws, true);
                tangent_sweep(arm, map, ws, jacobian);
            },
        );
    }

    /// [`marker_jacobian`](Self::marker_jacobian) at the point of the last
    /// [`value_coefficients_prepared`](Self::value_coefficients_prepared) on `ws` (the
    /// tangent sweep only: the forward pass is reused), for objectives assembled by the
    /// caller (e.g. a MAP refinement with its own marker weights and prior).
    ///
    /// **Contract:** as [`normal_equations_prepared`](Self::normal_equations_prepared).
    ///
    /// # Panics
    /// If grids or sizes differ.
    pub fn marker_jacobian_prepared(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        ws: &mut Workspace,
        jacobian: &mut MarkerJacobian,
    ) {
        tangent_sweep(arm, map, ws, jacobian);
    }

    /// `J`, the exact gradient `∂J/∂c` and the Gauss–Newton matrix at `c`, in one forward
    /// and one tangent sweep. `energy` is the map's [`EnergyQuadratic`] for this arm
    /// (constant: compute it once). Allocation-free once `ws` and `out` have seen this `p`.
    ///
    /// # Panics
    /// If grids, sizes or marker counts differ.
    #[allow(clippy::too_many_arguments)]
    pub fn normal_equations(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        energy: &EnergyQuadratic,
        coefficients: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
        out: &mut NormalEquations,
    ) -> ObjectiveTerms {
        self.normal_equations_weighted(arm, map, energy, coefficients, frame, None, ws, out)
    }

    /// [`normal_equations`](Self::normal_equations) with a weight `ω_m ≥ 0` per marker on
    /// its part of the gradient and of the Gauss–Newton matrix (iteratively reweighted
    /// least squares, e.g. a Huber weight):
    /// ```text
    /// g = AᵀW(ε − ε°) + Σ_m ω_m·(J_xᵀ·w_x·Δx_m + J_φᵀ·R(s_m)·g_R,m)
    /// H = AᵀWA + Σ_m ω_m·(w_x·J_xᵀJ_x + 2w_R·J_φᵀJ_φ)
    /// ```
    /// The returned terms are those of the plain (unweighted) `J`. Allocation-free once
    /// `ws` and `out` have seen this `p`.
    ///
    /// # Panics
    /// If grids, sizes or marker counts differ, or `weights` has another length.
    #[allow(clippy::too_many_arguments)]
    pub fn normal_equations_weighted(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        energy: &EnergyQuadratic,
        coefficients: &[f64],
        frame: &MarkerFrame,
        weights: Option<&[f64]>,
        ws: &mut Workspace,
        out: &mut NormalEquations,
    ) -> ObjectiveTerms {
        // sizes first, before the forward pass (the prepared call checks them again)
        check_normal_equation_sizes(map, energy, frame, weights, out);
        let terms = self.value_coefficients_prepared(arm, map, coefficients, frame, ws);
        self.normal_equations_prepared(arm, map, energy, coefficients, frame, weights, ws, out);
        terms
    }
}

impl Objective {
    /// `J(ε̄ + A·c)` evaluated so that [`normal_equations_prepared`](Self::normal_equations_prepared)
    /// can follow at the same point without a second forward pass (the forward pass also
    /// keeps the rotation steps' right Jacobians, a little dearer than
    /// [`value_coefficients`](Self::value_coefficients)). Leaves the strains, posture and
    /// marker poses in `ws`. Allocation-free.
    ///
    /// # Panics
    /// If grids, marker counts or the coefficient count differ.
    pub fn value_coefficients_prepared(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        coefficients: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
    ) -> ObjectiveTerms {
        ws.with_strain(
            |s| apply_map_into(map, coefficients, s),
            |strain, ws| {
                forward(arm, strain, ws, true);
                self.terms(arm, strain, frame, ws, true)
            },
        )
    }

    /// [`normal_equations_weighted`](Self::normal_equations_weighted) at the point of the
    /// last [`value_coefficients_prepared`](Self::value_coefficients_prepared) on `ws`
    /// (the tangent sweep and the assembly only: the forward pass is reused).
    ///
    /// **Contract:** `ws` holds that evaluation, at these `coefficients` and this `frame`,
    /// untouched since; otherwise the result is meaningless (not unsafe).
    ///
    /// # Panics
    /// If grids, sizes or marker counts differ.
    #[allow(clippy::too_many_arguments)]
    pub fn normal_equations_prepared(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        energy: &EnergyQuadratic,
        coefficients: &[f64],
        frame: &MarkerFrame,
        weights: Option<&[f64]>,
        ws: &mut Workspace,
        out: &mut NormalEquations,
    ) {
        check_normal_equation_sizes(map, energy, frame, weights, out);
        tangent_sweep(arm, map, ws, &mut out.jacobian);
        let rotating = hull(&[0, 1, 2].map(|a| map.span(StrainComponent::ALL[a])));
        let input = Assembly {
            objective: self,
            energy,
            coefficients,
            frame,
            weights,
            rotating,
        };
        assemble(&input, ws, out);
    }
}

/// The size checks of the normal-equation entry points: the energy quadratic and the
/// buffer `out` belong to this map's `p`, and `weights` (when given) has one entry per
/// marker.
///
/// # Panics
/// If any of them differ.
fn check_normal_equation_sizes(
    map: &LinearStrainMap,
    energy: &EnergyQuadratic,
    frame: &MarkerFrame,
    weights: Option<&[f64]>,
    out: &NormalEquations,
) {
    let p = map.parameters();
    assert_eq!(energy.linear.len(), p, "energy quadratic of another map");
    assert_eq!(
        out.gradient.len(),
        p,
        "normal-equation buffer for another p"
    );
    if let Some(w) = weights {
        assert_eq!(w.len(), frame.len(), "one weight per marker");
    }
}

/// `ε = ε̄ + A·c` into `out`: the same as [`LinearStrainMap::apply_into`] (to the last
/// bit), specialised on the column spans of the map (each axis's non-zero columns form one
/// short range in a PCA-like basis, so every grid point is one fixed-length dot product).
/// Allocation-free.
///
/// # Panics
/// If `c` has another length than the map's parameters or `out` another grid.
pub fn apply_map_into(map: &LinearStrainMap, c: &[f64], out: &mut Strain) {
    let p = map.parameters();
    assert_eq!(c.len(), p, "expected {p} coefficients");
    assert_eq!(
        out.elements(),
        map.elements(),
        "strain buffer on another grid"
    );
    let offset = map.offset();
    let (kappa_active, nu_active) = map.changes();
    for (a, comp) in StrainComponent::ALL.into_iter().enumerate() {
        let nu = a >= 3;
        let axis = a % 3;
        let (dst, src): (&mut [Vec3], &[Vec3]) = if nu {
            (&mut out.nu, &offset.nu)
        } else {
            (&mut out.kappa, &offset.kappa)
        };
        let span = map.span(comp);
        let active = if nu { nu_active } else { kappa_active };
        if !active || span.is_empty() {
            for (o, s) in dst.iter_mut().zip(src) {
                o.0[axis] = s.0[axis];
            }
            continue;
        }
        let cs = &c[span.clone()];
        let block = |i: usize| -> &[f64] {
            let b = if nu {
                map.nu_block(i)
            } else {
                map.kappa_block(i)
            };
            &b[axis * p + span.start..axis * p + span.end]
        };
        match cs.len() {
            1 => apply_axis::<1>(dst, src, axis, cs, &block),
            2 => apply_axis::<2>(dst, src, axis, cs, &block),
            3 => apply_axis::<3>(dst, src, axis, cs, &block),
            4 => apply_axis::<4>(dst, src, axis, cs, &block),
            5 => apply_axis::<5>(dst, src, axis, cs, &block),
            6 => apply_axis::<6>(dst, src, axis, cs, &block),
            7 => apply_axis::<7>(dst, src, axis, cs, &block),
            8 => apply_axis::<8>(dst, src, axis, cs, &block),
            _ => {
                for (i, (o, s)) in dst.iter_mut().zip(src).enumerate() {
                    o.0[axis] = s.0[axis] + dot(block(i), cs);
                }
            }
        }
    }
}

/// One axis of [`apply_map_into`] with a span of `W` columns.
#[inline(always)]
fn apply_axis<'m, const W: usize>(
    dst: &mut [Vec3],
    src: &[Vec3],
    axis: usize,
    c: &[f64],
    block: &impl Fn(usize) -> &'m [f64],
) {
    let c: &[f64; W] = c.try_into().expect("span width");
    for (i, (o, s)) in dst.iter_mut().zip(src).enumerate() {
        let row: &[f64; W] = block(i).try_into().expect("span width");
        // the sum in the order (and without the fusing) of `LinearStrainMap::apply_into`,
        // so that both give the same strains to the last bit
        let mut d = 0.0;
        for j in 0..W {
            d += row[j] * c[j];
        }
        o.0[axis] = s.0[axis] + d;
    }
}

/// What the Gauss–Newton assembly reads besides the workspace.
struct Assembly<'a> {
    objective: &'a Objective,
    energy: &'a EnergyQuadratic,
    coefficients: &'a [f64],
    frame: &'a MarkerFrame,
    weights: Option<&'a [f64]>,
    /// The columns that rotate frames.
    rotating: Range<usize>,
}

crate::dispatch_fma!(
    assemble,
    assemble_body,
    (input: &Assembly<'_>, ws: &Workspace, out: &mut NormalEquations) -> ()
);

/// Columns per block of the Gram kernel (two AVX registers).
const GRAM_COLUMNS: usize = 8;
/// Rows of `H` per block of the Gram kernel.
const GRAM_ROWS: usize = 4;

/// `Σ_r G[r][j]·G[r][l]` for one `GRAM_ROWS × GRAM_COLUMNS` block of `H` (`j0..`,
/// `l0..`), over the rows `rows` of `G` (row stride `stride`): eight independent
/// accumulators in registers.
#[inline(always)]
fn gram_block<const F: bool>(
    g: &[f64],
    stride: usize,
    rows: Range<usize>,
    j0: usize,
    l0: usize,
) -> [[f64; GRAM_COLUMNS]; GRAM_ROWS] {
    let mut acc = [[0.0; GRAM_COLUMNS]; GRAM_ROWS];
    for r in rows {
        let row = &g[r * stride..(r + 1) * stride];
        let cols: &[f64; GRAM_COLUMNS] = row[l0..l0 + GRAM_COLUMNS].try_into().expect("padded row");
        let left: &[f64; GRAM_ROWS] = row[j0..j0 + GRAM_ROWS].try_into().expect("padded row");
        for (a, out) in acc.iter_mut().enumerate() {
            let f = left[a];
            for i in 0..GRAM_COLUMNS {
                out[i] = madd::<F>(f, cols[i], out[i]);
            }
        }
    }
    acc
}

/// [`gram_block`] in its own function compiled for AVX2 + FMA when `fma` (inside the
/// large assembly function the vectoriser leaves it scalar).
#[inline]
fn gram_block_dispatch(
    fma: bool,
    g: &[f64],
    stride: usize,
    rows: Range<usize>,
    j0: usize,
    l0: usize,
) -> [[f64; GRAM_COLUMNS]; GRAM_ROWS] {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn fused(
            g: &[f64],
            stride: usize,
            rows: Range<usize>,
            j0: usize,
            l0: usize,
        ) -> [[f64; GRAM_COLUMNS]; GRAM_ROWS] {
            gram_block::<true>(g, stride, rows, j0, l0)
        }
        if fma {
            // SAFETY: `fma` says the CPU has the features `fused` is compiled for.
            return unsafe { fused(g, stride, rows, j0, l0) };
        }
    }
    let _ = fma;
    gram_block::<false>(g, stride, rows, j0, l0)
}

#[inline(always)]
fn assemble_body<const F: bool>(input: &Assembly<'_>, ws: &Workspace, out: &mut NormalEquations) {
    let Assembly {
        objective,
        energy,
        coefficients,
        frame,
        weights,
        ref rotating,
    } = *input;
    let p = out.gradient.len();
    // energy part: constant Hessian, affine gradient
    out.hessian.copy_from_slice(&energy.hessian);
    for j in 0..p {
        out.gradient[j] = energy.linear[j] + dot(&energy.hessian[j * p..(j + 1) * p], coefficients);
    }
    // G: per marker with ω_m > 0, three position rows √(ω w_x)·J_x, then (in a second
    // group) three rotation rows √(2ω w_R)·J_φ; the gradient rows ρ with Gᵀρ = the
    // marker part of ∂J/∂c
    let wx = objective.position_weight();
    let wr2 = 2.0 * objective.rotation_weight();
    let stride = p.div_ceil(GRAM_COLUMNS) * GRAM_COLUMNS;
    let used = (0..frame.len())
        .filter(|&m| frame.valid[m] && weights.is_none_or(|w| w[m] > 0.0))
        .count();
    let nrows = 6 * used;
    out.rows.resize(nrows * stride, 0.0);
    let jac = &out.jacobian;
    let mut v = 0;
    for m in 0..frame.len() {
        let w = weights.map_or(1.0, |w| w[m]);
        if !frame.valid[m] || w <= 0.0 {
            continue;
        }
        let gx = ws.grad_position[m] * w;
        let gs = ws.marker_pose[m].lab_from_material * ws.grad_rotation[m] * w;
        let (sx, sr) = ((w * wx).sqrt(), (w * wr2).sqrt());
        for a in 0..3 {
            let rp = 3 * v + a;
            let rr = 3 * used + 3 * v + a;
            let (jx, jr) = (jac.position_row(m, a), jac.rotation_row(m, a));
            for (o, x) in out.rows[rp * stride..rp * stride + p].iter_mut().zip(jx) {
                *o = sx * x;
            }
            for (o, x) in out.rows[rr * stride..rr * stride + p].iter_mut().zip(jr) {
                *o = sr * x;
            }
            axpy(&mut out.gradient, gx[a], jx);
            axpy(
                &mut out.gradient[rotating.clone()],
                gs[a],
                &jr[rotating.clone()],
            );
        }
        v += 1;
    }
    // H += GᵀG block by block over the upper triangle (the rotation rows only where both
    // columns rotate), then mirror
    let fma = F && crate::cpu::has_avx2_fma();
    let g = &out.rows;
    let position_rows = 0..3 * used;
    let all_rows = 0..nrows;
    let mut j0 = 0;
    while j0 < p {
        let mut l0 = j0 - j0 % GRAM_COLUMNS;
        while l0 < p {
            let with_rotation = j0 < rotating.end
                && rotating.start < j0 + GRAM_ROWS
                && l0 < rotating.end
                && rotating.start < l0 + GRAM_COLUMNS;
            let rows = if with_rotation {
                all_rows.clone()
            } else {
                position_rows.clone()
            };
            let acc = gram_block_dispatch(fma, g, stride, rows, j0, l0);
            for (a, row) in acc.iter().enumerate().take(p - j0) {
                let j = j0 + a;
                let hi = (l0 + GRAM_COLUMNS).min(p);
                for (h, add) in out.hessian[j * p + l0..j * p + hi].iter_mut().zip(row) {
                    *h += add;
                }
            }
            l0 += GRAM_COLUMNS;
        }
        j0 += GRAM_ROWS;
    }
    for j in 0..p {
        for l in j + 1..p {
            out.hessian[l * p + j] = out.hessian[j * p + l];
        }
    }
}

/// The full residual vector `r` with `J = ½|r|²` (`reference/adjoint/README.md` §4):
/// energy rows `√(D0·B)(κ − κ°)` and `√(l0·S)(ν − ν°)` (zero for fixed components), then per
/// valid marker `√w_x·(x(s_m) − x_m)` (3) and `√w_R·vec(R(s_m) − R_m)` (9, row-major). For
/// tests and for solvers that want the plain residual form.
#[must_use]
pub fn residuals(
    objective: &Objective,
    arm: &Arm,
    strain: &Strain,
    frame: &MarkerFrame,
) -> Vec<f64> {
    let mut ws = Workspace::new(arm);
    forward(arm, strain, &mut ws, false);
    let w = energy_weights(arm);
    let rest = arm.rest_strain();
    let mut r = Vec::new();
    for i in 0..strain.kappa.len() {
        for a in 0..3 {
            r.push(w.kappa[i][a].sqrt() * (strain.kappa[i][a] - rest.kappa[i][a]));
        }
    }
    for k in 0..strain.nu.len() {
        for a in 0..3 {
            r.push(w.nu[k][a].sqrt() * (strain.nu[k][a] - rest.nu[k][a]));
        }
    }
    let (sx, sr) = (
        objective.position_weight().sqrt(),
        objective.rotation_weight().sqrt(),
    );
    for m in 0..frame.len() {
        if !frame.valid[m] {
            continue;
        }
        let pose = &ws.marker_pose[m];
        let dx = pose.position - frame.position[m];
        r.extend(dx.0.iter().map(|v| v * sx));
        let dr = pose.lab_from_material - frame.lab_from_material[m];
        r.extend(dr.0.iter().flatten().map(|v| v * sr));
    }
    r
}

/// Expands a [`MarkerJacobian`] to the rows of [`residuals`] that belong to the markers:
/// per valid marker `√w_x·∂x/∂c` (3 rows) and `√w_R·vec(hat(∂φ)·R)` (9 rows). Row-major,
/// `rows × p`.
#[must_use]
pub fn marker_residual_jacobian(
    objective: &Objective,
    jacobian: &MarkerJacobian,
    poses: &[crate::se3::Pose],
    frame: &MarkerFrame,
) -> Vec<f64> {
    let p = jacobian.parameters();
    let (sx, sr) = (
        objective.position_weight().sqrt(),
        objective.rotation_weight().sqrt(),
    );
    let mut out = Vec::new();
    for (m, pose) in poses.iter().enumerate() {
        if !frame.valid[m] {
            continue;
        }
        for a in 0..3 {
            out.extend(jacobian.position_row(m, a).iter().map(|v| v * sx));
        }
        let r = pose.lab_from_material;
        let mut rows = vec![0.0; 9 * p];
        for j in 0..p {
            let dphi = Vec3::new(
                jacobian.rotation_row(m, 0)[j],
                jacobian.rotation_row(m, 1)[j],
                jacobian.rotation_row(m, 2)[j],
            );
            let d = so3::hat(dphi) * r;
            for a in 0..3 {
                for b in 0..3 {
                    rows[(a * 3 + b) * p + j] = sr * d.0[a][b];
                }
            }
        }
        out.extend(rows);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::so3;
    use crate::strain::StrainMask;

    /// A 14-element arm with all strains free and markers before the first centre,
    /// between centres and at the tip.
    fn arm() -> Arm {
        let mut spec = crate::arm::presets::octopus();
        spec.elements = 14;
        spec.cross_section.node_radius = None;
        spec.cross_section.radius = Some(0.01);
        spec.free_strains = StrainMask::ALL;
        let l = spec.length;
        spec.markers.arc_lengths = vec![0.02 * l, 0.31 * l, 0.5 * l, 0.77 * l, l];
        Arm::from_spec(spec).unwrap()
    }

    /// A dense map: every column changes every free component (spans overlap), with
    /// `p` columns (so chunks of 8 and a tail).
    fn dense_map(arm: &Arm, p: usize) -> LinearStrainMap {
        let n = arm.elements();
        let cols: Vec<Strain> = (0..p)
            .map(|j| {
                let mut s = Strain::zeros(n);
                for i in 0..n - 1 {
                    let x = i as f64 / n as f64;
                    s.kappa[i] = Vec3::new(
                        3.0 * (1.3 * x * (j + 1) as f64).sin(),
                        2.0 * (0.7 * x + j as f64).cos(),
                        (x * j as f64).sin(),
                    );
                }
                for k in 0..n {
                    let x = k as f64 / n as f64;
                    s.nu[k] = Vec3::new(
                        0.01 * (x + j as f64).sin(),
                        0.01 * (2.0 * x * j as f64).cos(),
                        0.02 * (x - 0.3 * j as f64).sin(),
                    );
                }
                s
            })
            .collect();
        LinearStrainMap::new(arm.rest_strain().clone(), &cols).unwrap()
    }

    fn frame(arm: &Arm, strain: &Strain) -> MarkerFrame {
        let mut other = strain.clone();
        for (i, v) in other.kappa.iter_mut().enumerate() {
            *v += Vec3::new(1.5, -1.0, 0.5) * (i as f64 * 0.3).cos();
        }
        let mut f = MarkerFrame::exact(arm, &other);
        for (m, r) in f.lab_from_material.iter_mut().enumerate() {
            *r = *r * so3::exp(Vec3::new(0.02, -0.01, 0.03) * (m as f64 + 1.0));
        }
        f
    }

    /// `J_ω = U + Σ_m ω_m·(marker part)` from the plain residual form.
    fn weighted_value(obj: &Objective, arm: &Arm, s: &Strain, f: &MarkerFrame, w: &[f64]) -> f64 {
        let r = residuals(obj, arm, s, f);
        let energy_rows = 3 * (arm.elements() - 1) + 3 * arm.elements();
        let mut total = 0.5 * r[..energy_rows].iter().map(|v| v * v).sum::<f64>();
        let mut offset = energy_rows;
        for (m, wm) in w.iter().enumerate() {
            if !f.valid[m] {
                continue;
            }
            total += wm * 0.5 * r[offset..offset + 12].iter().map(|v| v * v).sum::<f64>();
            offset += 12;
        }
        total
    }

    #[test]
    fn span_specialised_map_application_equals_the_map() {
        let arm = arm();
        let n = arm.elements();
        // a dense map, and per-component maps with spans of 1 to 9 columns
        let mut maps = vec![dense_map(&arm, 11)];
        for per in [1, 3, 4, 9] {
            let cols: Vec<(StrainComponent, Vec<f64>)> = arm
                .free_strains()
                .components()
                .flat_map(|c| {
                    (0..per).map(move |j| {
                        let len = c.grid_len(n);
                        (
                            c,
                            (0..len)
                                .map(|i| ((j + 1) as f64 * i as f64 / len as f64).cos())
                                .collect(),
                        )
                    })
                })
                .collect();
            maps.push(
                LinearStrainMap::from_component_profiles(arm.rest_strain().clone(), &cols).unwrap(),
            );
        }
        for map in &maps {
            let c: Vec<f64> = (0..map.parameters())
                .map(|j| (j as f64 * 0.37).sin())
                .collect();
            let mut fast = Strain::zeros(n);
            apply_map_into(map, &c, &mut fast);
            let slow = map.apply(&c);
            assert_eq!(fast, slow, "p = {}", map.parameters());
        }
    }

    #[test]
    fn dense_weighted_normal_equations_match_finite_differences() {
        let arm = arm();
        let obj = Objective::new(&arm);
        for p in [5, 11, 19] {
            let map = dense_map(&arm, p);
            let quad = map.energy_quadratic(&arm);
            let c: Vec<f64> = (0..p).map(|j| 0.3 * ((j as f64) * 0.7).sin()).collect();
            let strain = map.apply(&c);
            let mut f = frame(&arm, &strain);
            f.valid[2] = false;
            let weights = [1.0, 0.4, 1.0, 0.0, 0.7];
            let mut ws = Workspace::new(&arm);
            let mut ne = NormalEquations::new(arm.marker_count(), p);
            obj.normal_equations_weighted(
                &arm,
                &map,
                &quad,
                &c,
                &f,
                Some(&weights),
                &mut ws,
                &mut ne,
            );
            // gradient of the weighted objective
            let h = 1e-6;
            for j in 0..p {
                let mut cp = c.clone();
                cp[j] += h;
                let jp = weighted_value(&obj, &arm, &map.apply(&cp), &f, &weights);
                cp[j] -= 2.0 * h;
                let jm = weighted_value(&obj, &arm, &map.apply(&cp), &f, &weights);
                let fd = (jp - jm) / (2.0 * h);
                let scale = ne.gradient.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
                assert!(
                    (ne.gradient[j] - fd).abs() < 1e-6 * scale,
                    "p = {p}, ∂J/∂c_{j}: {} vs {fd}",
                    ne.gradient[j]
                );
            }
            // Gauss–Newton matrix: energy + weighted JᵀJ of the FD marker rows
            let mut jac = MarkerJacobian::new(arm.marker_count(), p);
            obj.marker_jacobian(&arm, &map, &c, &mut ws, &mut jac);
            let rows = marker_residual_jacobian(&obj, &jac, &ws.marker_pose, &f);
            let mut expected = quad.hessian.clone();
            let valid: Vec<usize> = (0..arm.marker_count()).filter(|&m| f.valid[m]).collect();
            for (v, m) in valid.iter().enumerate() {
                for r in 0..12 {
                    let row = &rows[(12 * v + r) * p..(12 * v + r + 1) * p];
                    for a in 0..p {
                        for b in 0..p {
                            expected[a * p + b] += weights[*m] * row[a] * row[b];
                        }
                    }
                }
            }
            let scale = expected.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let err = ne
                .hessian
                .iter()
                .zip(&expected)
                .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
            assert!(err < 1e-12 * scale, "p = {p}: H error {err:e} of {scale:e}");
            // and the marker rows themselves against central differences
            let energy_rows = 3 * (arm.elements() - 1) + 3 * arm.elements();
            for j in 0..p {
                let mut cp = c.clone();
                cp[j] += h;
                let rp = residuals(&obj, &arm, &map.apply(&cp), &f);
                cp[j] -= 2.0 * h;
                let rm = residuals(&obj, &arm, &map.apply(&cp), &f);
                for i in 0..rows.len() / p {
                    let fd = (rp[energy_rows + i] - rm[energy_rows + i]) / (2.0 * h);
                    assert!(
                        (rows[i * p + j] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                        "p = {p}, row {i}, column {j}: {} vs {fd}",
                        rows[i * p + j]
                    );
                }
            }
        }
    }
}
