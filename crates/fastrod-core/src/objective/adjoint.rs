//! The exact gradient of `J` by one reverse sweep (the discrete adjoint).
//!
//! Derived and checked in `reference/adjoint/README.md` §2 for markers on nodes; here
//! generalised to markers anywhere (docs/conventions.md §3). With `λ_{k+1} = ∂J/∂x_{k+1}` (lab
//! frame: minus the internal force, constant between markers, jumping by `w_x·Δx_m` at each
//! marker) and `μ_k` the body-frame gradient for `R_k → R_k·Exp(δθ)` (minus the internal
//! couple), sweeping from the tip (`λ = μ = 0`, a free end) to the base:
//! ```text
//! f_k      = l0_k·λ_{k+1} + Σ_{m in element k} a_m·g_x,m                   (lab lever)
//! ∂J/∂ν_k  = R_kᵀ f_k + l0_k·S_k(ν_k − ν°_k)
//! μ_k      = E_k·μ_{k+1} + ν_k × (R_kᵀ f_k) + Σ_{m on span k} Exp(h_m κ_k)·g_R,m
//! ∂J/∂κ_k  = D0_k·Jr(D0_k κ_k)ᵀ μ_{k+1} + Σ_{m on span k} h_m·Jr(h_m κ_k)ᵀ g_R,m
//!            + D0_k·B_k(κ_k − κ°_k)
//! λ_k      = λ_{k+1} + Σ_{m in element k} g_x,m
//! ```
//! with `g_x,m = w_x (x(s_m) − x_m)` and `g_R,m = w_R·vee(R_mᵀR(s_m) − R(s_m)ᵀR_m)`.
//! Markers before the first element centre see the fixed base frame (no rotation
//! gradient); markers past the last centre attach to `R_{n−1}` directly.

use crate::arm::{Arm, OrientationSource};
use crate::linalg::{Vec3, fused};
use crate::linear_map::LinearStrainMap;
use crate::objective::frame::MarkerFrame;
use crate::objective::mismatch::{Objective, ObjectiveTerms, Workspace, forward};
use crate::strain::Strain;

impl Objective {
    /// `J` and its exact gradient with respect to the strains, by one forward and one
    /// reverse sweep. Entries of components the arm holds fixed are zero. Allocation-free.
    ///
    /// # Panics
    /// If grids or marker counts differ from the arm.
    pub fn value_and_gradient(
        &self,
        arm: &Arm,
        strain: &Strain,
        frame: &MarkerFrame,
        ws: &mut Workspace,
        gradient: &mut Strain,
    ) -> ObjectiveTerms {
        forward(arm, strain, ws, true);
        let terms = self.terms(arm, strain, frame, ws, true);
        reverse_sweep(self, arm, strain, frame, ws, gradient);
        terms
    }

    /// `J(ε̄ + A·c)` and `∂J/∂c = Aᵀ·∂J/∂ε` through a linear strain map. Uses
    /// `ws.strain` and `ws.gradient` as buffers. Allocation-free.
    ///
    /// # Panics
    /// If grids, marker counts or the coefficient count differ.
    pub fn value_and_gradient_coefficients(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        coefficients: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
        gradient: &mut [f64],
    ) -> ObjectiveTerms {
        ws.with_strain(
            |s| map.apply_into(coefficients, s),
            |strain, ws| {
                let mut grad = std::mem::take(&mut ws.gradient);
                let terms = self.value_and_gradient(arm, strain, frame, ws, &mut grad);
                map.pull_back(&grad, gradient);
                ws.gradient = grad;
                terms
            },
        )
    }

    /// `J(ε̄ + A·c)` through a linear strain map (uses `ws.strain`).
    ///
    /// # Panics
    /// If grids, marker counts or the coefficient count differ.
    pub fn value_coefficients(
        &self,
        arm: &Arm,
        map: &LinearStrainMap,
        coefficients: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
    ) -> ObjectiveTerms {
        ws.with_strain(
            |s| map.apply_into(coefficients, s),
            |strain, ws| self.value(arm, strain, frame, ws),
        )
    }
}

crate::dispatch_fma!(
    reverse_sweep,
    reverse_sweep_body,
    (objective: &Objective, arm: &Arm, strain: &Strain, frame: &MarkerFrame, ws: &Workspace, gradient: &mut Strain) -> ()
);

#[inline(always)]
fn reverse_sweep_body<const F: bool>(
    objective: &Objective,
    arm: &Arm,
    strain: &Strain,
    frame: &MarkerFrame,
    ws: &Workspace,
    gradient: &mut Strain,
) {
    let n = arm.elements();
    assert_eq!(
        gradient.nu.len(),
        n,
        "gradient buffer has {} elements, arm {n}",
        gradient.nu.len()
    );
    let mask = objective.free_strains();
    let (fk, fn_) = (mask.factors(false), mask.factors(true));
    let (want_kappa, want_nu) = (mask.any_kappa(), mask.any_nu());
    let l0 = arm.rest_lengths();
    let d0 = arm.rest_voronoi_lengths();
    let bend = arm.bend_stiffness();
    let shear = arm.shear_stiffness();
    let rest = arm.rest_strain();
    let markers = arm.markers();
    let posture = &ws.posture;

    // Markers are sorted by arc length, so both their elements and their orientation
    // spans are non-decreasing: walk them backwards with one cursor each.
    let mut pos_cursor = markers.len();
    let mut rot_cursor = markers.len();
    let mut lambda = Vec3::ZERO; // ∂J/∂x_{k+1}
    let mut mu_next = Vec3::ZERO; // μ_{k+1}
    for k in (0..n).rev() {
        let rk = &posture.lab_from_material[k];
        let mut lever = lambda * l0[k];
        let mut jump = Vec3::ZERO;
        while pos_cursor > 0 && markers[pos_cursor - 1].element == k {
            pos_cursor -= 1;
            if frame.valid[pos_cursor] {
                let g = ws.grad_position[pos_cursor];
                lever += g * markers[pos_cursor].offset;
                jump += g;
            }
        }
        let body = fused::mat_t_vec::<F>(rk, lever);
        let nu_k = strain.nu[k];
        if want_nu {
            let d = nu_k - rest.nu[k];
            let s = shear[k];
            gradient.nu[k] = Vec3(core::array::from_fn(|a| {
                fn_[a] * (body[a] + l0[k] * s[a] * d[a])
            }));
        } else {
            gradient.nu[k] = Vec3::ZERO;
        }
        let mut mu = fused::cross::<F>(nu_k, body);
        let mut dkappa = Vec3::ZERO;
        if k + 1 < n {
            mu += fused::mat_vec::<F>(&ws.step[k], mu_next);
            dkappa = fused::mat_t_vec::<F>(&ws.step_jacobian[k], mu_next) * d0[k];
        }
        while rot_cursor > 0 {
            let m = rot_cursor - 1;
            let attached = match markers[m].orientation {
                OrientationSource::Tip => k == n - 1,
                OrientationSource::Between { voronoi, .. } => voronoi == k,
                OrientationSource::Base => false,
            };
            if !attached {
                break;
            }
            rot_cursor -= 1;
            if !frame.valid[m] {
                continue;
            }
            let g = ws.grad_rotation[m];
            match markers[m].orientation {
                OrientationSource::Tip => mu += g,
                OrientationSource::Between { h, .. } => {
                    let (e, j) = &ws.marker_step[m];
                    mu += *e * g;
                    dkappa += j.transpose_mul_vec(g) * h;
                }
                OrientationSource::Base => unreachable!(),
            }
        }
        if k + 1 < n {
            if want_kappa {
                let d = strain.kappa[k] - rest.kappa[k];
                let b = bend[k];
                gradient.kappa[k] = Vec3(core::array::from_fn(|a| {
                    fk[a] * (dkappa[a] + d0[k] * b[a] * d[a])
                }));
            } else {
                gradient.kappa[k] = Vec3::ZERO;
            }
        }
        lambda += jump;
        mu_next = mu;
    }
}
