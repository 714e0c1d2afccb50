//! The forward-mode (tangent) Jacobian of the marker residuals through a linear strain map,
//! and the Gauss–Newton normal equations built from it.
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

use crate::arm::{Arm, OrientationSource};
use crate::linalg::{Mat3, Vec3};
use crate::linear_map::{EnergyQuadratic, LinearStrainMap, axpy, dot};
use crate::objective::energy::energy_weights;
use crate::objective::frame::MarkerFrame;
use crate::objective::mismatch::{Objective, ObjectiveTerms, Workspace, forward};
use crate::so3;
use crate::strain::{Strain, StrainComponent};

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
    /// Gauss–Newton matrix, row-major `p × p`.
    pub hessian: Vec<f64>,
    /// Exact gradient `∂J/∂c`.
    pub gradient: Vec<f64>,
    /// The marker Jacobian it was built from.
    pub jacobian: MarkerJacobian,
}

impl NormalEquations {
    /// Buffers for `markers` markers and `parameters` coefficients.
    #[must_use]
    pub fn new(markers: usize, parameters: usize) -> NormalEquations {
        NormalEquations {
            hessian: vec![0.0; parameters * parameters],
            gradient: vec![0.0; parameters],
            jacobian: MarkerJacobian::new(markers, parameters),
        }
    }
}

/// `out[a][j] += scale·Σ_b M[a][b]·block[b][j]` for a `3 × p` block whose row `b` is
/// non-zero only in `spans[b]`.
#[inline(always)]
fn mat_times_block(
    m: &Mat3,
    block: &[f64],
    spans: &[std::ops::Range<usize>; 3],
    p: usize,
    scale: f64,
    out: &mut [f64],
) {
    for a in 0..3 {
        let row = &mut out[a * p..(a + 1) * p];
        for (b, span) in spans.iter().enumerate() {
            let f = m.0[a][b] * scale;
            if f != 0.0 && !span.is_empty() {
                axpy(
                    &mut row[span.clone()],
                    f,
                    &block[b * p + span.start..b * p + span.end],
                );
            }
        }
    }
}

/// `out[a][j] += (δφ[·][j] × v)[a]` for a `3 × p` tangent `δφ`.
#[inline(always)]
fn add_cross_block(dphi: &[f64], v: Vec3, p: usize, out: &mut [f64]) {
    let (px, rest) = dphi.split_at(p);
    let (py, pz) = rest.split_at(p);
    let (ox, rest) = out.split_at_mut(p);
    let (oy, oz) = rest.split_at_mut(p);
    for j in 0..p {
        ox[j] += py[j] * v[2] - pz[j] * v[1];
        oy[j] += pz[j] * v[0] - px[j] * v[2];
        oz[j] += px[j] * v[1] - py[j] * v[0];
    }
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
        let mut strain = std::mem::take(&mut ws.strain);
        map.apply_into(coefficients, &mut strain);
        forward(arm, &strain, ws, true);
        tangent_sweep(arm, map, ws, jacobian);
        ws.strain = strain;
    }

    /// `J`, the exact gradient `∂J/∂c` and the Gauss–Newton matrix at `c`, in one forward
    /// and one tangent sweep. `energy` is the map's [`EnergyQuadratic`] for this arm
    /// (constant: compute it once). Allocation-free once `ws` has seen this `p`.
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
        let p = map.parameters();
        let mut strain = std::mem::take(&mut ws.strain);
        map.apply_into(coefficients, &mut strain);
        forward(arm, &strain, ws, true);
        let terms = self.terms(arm, &strain, frame, ws, true);
        tangent_sweep(arm, map, ws, &mut out.jacobian);
        ws.strain = strain;

        // energy part: constant Hessian, affine gradient
        out.hessian.copy_from_slice(&energy.hessian);
        for j in 0..p {
            out.gradient[j] =
                energy.linear[j] + dot(&energy.hessian[j * p..(j + 1) * p], coefficients);
        }
        let wx = self.position_weight();
        let wr2 = 2.0 * self.rotation_weight();
        let jac = &out.jacobian;
        for m in 0..frame.len() {
            if !frame.valid[m] {
                continue;
            }
            let gx = ws.grad_position[m];
            let gs = ws.marker_pose[m].lab_from_material * ws.grad_rotation[m];
            for a in 0..3 {
                let jx = jac.position_row(m, a);
                let jr = jac.rotation_row(m, a);
                axpy(&mut out.gradient, gx[a], jx);
                axpy(&mut out.gradient, gs[a], jr);
                for j in 0..p {
                    let (xj, rj) = (wx * jx[j], wr2 * jr[j]);
                    let row = &mut out.hessian[j * p..(j + 1) * p];
                    for l in 0..p {
                        row[l] += xj * jx[l] + rj * jr[l];
                    }
                }
            }
        }
        terms
    }
}

fn tangent_sweep(arm: &Arm, map: &LinearStrainMap, ws: &mut Workspace, jac: &mut MarkerJacobian) {
    let n = arm.elements();
    let p = map.parameters();
    assert_eq!(
        jac.parameters, p,
        "Jacobian buffer for {} parameters, map has {p}",
        jac.parameters
    );
    assert_eq!(
        jac.position.len(),
        arm.marker_count() * 3 * p,
        "Jacobian buffer for another marker count"
    );
    let (kappa_active, nu_active) = map.changes();
    let kappa_spans = [0, 1, 2].map(|a| map.span(StrainComponent::ALL[a]));
    let nu_spans = [3, 4, 5].map(|a| map.span(StrainComponent::ALL[a]));
    ws.tangent.resize(9 * p, 0.0);
    let (dphi, rest) = ws.tangent.split_at_mut(3 * p);
    let (dx, tmp) = rest.split_at_mut(3 * p);
    dphi.fill(0.0);
    dx.fill(0.0);
    let l0 = arm.rest_lengths();
    let d0 = arm.rest_voronoi_lengths();
    let markers = arm.markers();
    let posture = &ws.posture;
    let mut pos_cursor = 0;
    let mut rot_cursor = 0;
    // markers that see the fixed base frame have a zero rotation Jacobian
    while rot_cursor < markers.len() && markers[rot_cursor].orientation == OrientationSource::Base {
        jac.rotation[rot_cursor * 3 * p..(rot_cursor + 1) * 3 * p].fill(0.0);
        rot_cursor += 1;
    }
    for k in 0..n {
        let rk = &posture.lab_from_material[k];
        let xk = posture.position[k];
        // position markers in element k
        while pos_cursor < markers.len() && markers[pos_cursor].element == k {
            let m = pos_cursor;
            pos_cursor += 1;
            let out = &mut jac.position[m * 3 * p..(m + 1) * 3 * p];
            out.copy_from_slice(dx);
            add_cross_block(dphi, ws.marker_pose[m].position - xk, p, out);
            if nu_active {
                mat_times_block(rk, map.nu_block(k), &nu_spans, p, markers[m].offset, out);
            }
        }
        // orientation markers on frame k (span k, or the tip frame)
        while rot_cursor < markers.len() {
            let m = rot_cursor;
            match markers[m].orientation {
                OrientationSource::Tip if k == n - 1 => {
                    jac.rotation[m * 3 * p..(m + 1) * 3 * p].copy_from_slice(dphi);
                }
                OrientationSource::Between { voronoi, h } if voronoi == k => {
                    let out = &mut jac.rotation[m * 3 * p..(m + 1) * 3 * p];
                    out.copy_from_slice(dphi);
                    if kappa_active {
                        let w = ws.marker_pose[m].lab_from_material * ws.marker_step[m].1;
                        mat_times_block(&w, map.kappa_block(k), &kappa_spans, p, h, out);
                    }
                }
                _ => break,
            }
            rot_cursor += 1;
        }
        // advance the chain to node k+1 and frame k+1
        add_cross_block(dphi, posture.position[k + 1] - xk, p, dx);
        if nu_active {
            mat_times_block(rk, map.nu_block(k), &nu_spans, p, l0[k], dx);
        }
        if k + 1 < n && kappa_active {
            let w = posture.lab_from_material[k + 1] * ws.step_jacobian[k];
            tmp.fill(0.0);
            mat_times_block(&w, map.kappa_block(k), &kappa_spans, p, d0[k], tmp);
            for (a, b) in dphi.iter_mut().zip(tmp.iter()) {
                *a += *b;
            }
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
