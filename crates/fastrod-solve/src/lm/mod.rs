//! Levenberg–Marquardt on `J` in residual form (`J = ½|r|²`, `reference/adjoint/README.md`
//! §4): in the coefficients of a basis ([`BasisLm`]) and on the full strain field
//! ([`FullLm`]).

mod basis;
mod full;
pub(crate) mod iteration;

pub use basis::{Basis, BasisLm};
pub use full::FullLm;

use fastrod_core::{MarkerFrame, Objective, ObjectiveTerms, Workspace};

use crate::error::{SolveError, check_option};

/// Settings of a Levenberg–Marquardt solve (the defaults converge tightly from a warm
/// start; [`LmOptions::refinement`] are those of the network's refinement).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmOptions {
    /// Cap on trial steps (each one linear solve and one evaluation of `J`)
    /// (`--lm-iterations`; default `50`).
    pub max_iterations: u32,
    /// Stop when an accepted step lowers `J` by less than this fraction of `J`
    /// (`--lm-tolerance`; default `1e-9`).
    pub tolerance: f64,
    /// Stop when the Marquardt-scaled gradient `max_j |g_j|/√H_jj` falls below this
    /// times `√J` (`--lm-gradient-tolerance`; default `1e-9`).
    pub gradient_tolerance: f64,
    /// Stop when the step is smaller than this relative to the estimate
    /// (`|δ| ≤ tol·(|c| + tol)`; `--lm-step-tolerance`; default `1e-12`).
    pub step_tolerance: f64,
    /// Initial damping `λ` of `(H + λ·diag H)·δ = −g` (Marquardt scaling)
    /// (`--lm-damping`; default `1e-3`).
    pub damping: f64,
    /// Huber threshold `δ` on a marker's misfit `√Φ_m` (dimensionless, like a position
    /// error over `L`): markers beyond it weigh `δ/√Φ_m` (iteratively reweighted).
    /// `None`: plain least squares (`--huber`; default `None`).
    pub huber: Option<f64>,
    /// Compute the posterior uncertainty at the answer (`--covariance`; default
    /// `false`): in a basis the covariance of the coefficients, `H⁻¹`
    /// ([`BasisLm::covariance`]); on the full strain the variance of each free strain,
    /// `diag(H⁻¹)` ([`FullLm::variance`]).
    pub covariance: bool,
    /// Return [`SolveError::NotConverged`] when the iteration cap stops the solve instead
    /// of the estimate (default `false`: capped solves are normal for refinement).
    pub require_convergence: bool,
}

/// The names of [`LmOptions`]' settings in error messages.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LmNames {
    pub max_iterations: &'static str,
    pub tolerance: &'static str,
    pub gradient_tolerance: &'static str,
    pub step_tolerance: &'static str,
    pub damping: &'static str,
    pub huber: &'static str,
}

/// [`LmNames`] under a prefix: `lm_names!("ReconstructorOptions::lm.")`.
macro_rules! lm_names {
    ($prefix:literal) => {
        $crate::lm::LmNames {
            max_iterations: concat!($prefix, "max_iterations"),
            tolerance: concat!($prefix, "tolerance"),
            gradient_tolerance: concat!($prefix, "gradient_tolerance"),
            step_tolerance: concat!($prefix, "step_tolerance"),
            damping: concat!($prefix, "damping"),
            huber: concat!($prefix, "huber"),
        }
    };
}
pub(crate) use lm_names;

impl Default for LmOptions {
    fn default() -> LmOptions {
        LmOptions {
            max_iterations: 50,
            tolerance: 1e-9,
            gradient_tolerance: 1e-9,
            step_tolerance: 1e-12,
            damping: 1e-3,
            huber: None,
            covariance: false,
            require_convergence: false,
        }
    }
}

impl LmOptions {
    /// The network's refinement: at most 2 steps from the network's answer, nearly
    /// Gauss–Newton (`λ = 1e-4`), stopping once a step gains less than `1e-6` of `J`.
    ///
    /// Two because Gauss–Newton converges quadratically from the network's answer: on 121
    /// held-out noisy BR2 frames (the demo's model), J after 1, 2, 3 steps is above the
    /// converged LM optimum by a median 4e-4, 1.8e-7, 1.4e-10 relative (max 3.5e-2,
    /// 9.7e-6, 1.4e-7), so a third step buys nothing for a third more time.
    #[must_use]
    pub fn refinement() -> LmOptions {
        LmOptions {
            max_iterations: 2,
            tolerance: 1e-6,
            damping: 1e-4,
            ..LmOptions::default()
        }
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] naming the setting (`LmOptions::max_iterations`, …).
    pub fn validate(&self) -> Result<(), SolveError> {
        self.validate_named(&lm_names!("LmOptions::"))
    }

    /// [`validate`](Self::validate) with the settings named as `names` says (as the `lm`
    /// or `refine` settings of a reconstructor, say).
    pub(crate) fn validate_named(&self, names: &LmNames) -> Result<(), SolveError> {
        check_option(
            self.max_iterations >= 1,
            names.max_iterations,
            self.max_iterations,
            "at least 1",
        )?;
        check_option(
            self.tolerance.is_finite() && self.tolerance >= 0.0 && self.tolerance < 1.0,
            names.tolerance,
            self.tolerance,
            "a relative decrease in [0, 1), e.g. 1e-9",
        )?;
        check_option(
            self.gradient_tolerance.is_finite() && self.gradient_tolerance >= 0.0,
            names.gradient_tolerance,
            self.gradient_tolerance,
            "finite and ≥ 0, e.g. 1e-9",
        )?;
        check_option(
            self.step_tolerance.is_finite() && self.step_tolerance >= 0.0,
            names.step_tolerance,
            self.step_tolerance,
            "finite and ≥ 0, e.g. 1e-12",
        )?;
        check_option(
            self.damping.is_finite() && self.damping > 0.0,
            names.damping,
            self.damping,
            "finite and > 0, e.g. 1e-3",
        )?;
        if let Some(h) = self.huber {
            check_option(
                h.is_finite() && h > 0.0,
                names.huber,
                h,
                "a positive misfit threshold √Φ_m, e.g. 0.02 (2 % of L); leave it out for plain least squares",
            )?;
        }
        Ok(())
    }
}

/// Why a Levenberg–Marquardt solve stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// An accepted step lowered `J` by less than the relative tolerance.
    RelativeDecrease,
    /// The scaled gradient fell below its tolerance.
    Gradient,
    /// The step became negligible.
    Step,
    /// No step lowers `J` even with very large damping (converged to round-off).
    Damping,
    /// The iteration cap was reached first.
    IterationCap,
}

impl StopReason {
    /// Whether a convergence test (not the cap) stopped the solve.
    #[must_use]
    pub fn converged(self) -> bool {
        self != StopReason::IterationCap
    }
}

/// What a Levenberg–Marquardt solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmReport {
    /// `J` and its parts at the answer (plain, unweighted).
    pub terms: ObjectiveTerms,
    /// The minimised objective: `J` with the Huber marker weight when set, else `J`.
    pub robust_value: f64,
    /// Trial steps taken (each a linear solve and an evaluation of `J`).
    pub iterations: u32,
    /// Jacobian evaluations (accepted steps, plus the start).
    pub jacobian_evaluations: u32,
    /// Why it stopped.
    pub stop: StopReason,
    /// The damping `λ` at the end.
    pub damping: f64,
    /// `J` at the start.
    pub start_objective: f64,
}

/// The largest change of an element's rotation [rad] (`D0_i·|δκ_i|`) or of a shear or
/// stretch in one Levenberg–Marquardt step: larger steps count as rejected.
pub(crate) const MAX_STEP: f64 = 0.5;

/// Largest damping before a solve gives up on finding a decrease.
pub(crate) const MAX_DAMPING: f64 = 1e16;

/// Per-marker misfits `Φ_m` of the last evaluation in `ws`, the robust marker sum and
/// the IRLS weights:
/// ```text
/// Φ_m = |x(s_m) − x_m|²/L² + ‖R(s_m) − R_m‖²_F/8
/// ψ(Φ) = Φ (√Φ ≤ δ),  2δ√Φ − δ² (beyond);   ω_m = ψ'(Φ_m) = min(1, δ/√Φ_m)
/// ```
/// Returns `J_H = U + η/2·Σ ψ(Φ_m)` (`= J` without Huber).
pub(crate) fn robust_value(
    objective: &Objective,
    length: f64,
    terms: &ObjectiveTerms,
    frame: &MarkerFrame,
    ws: &Workspace,
    huber: Option<f64>,
    weights: &mut [f64],
) -> f64 {
    let Some(delta) = huber else {
        for (w, v) in weights.iter_mut().zip(&frame.valid) {
            *w = if *v { 1.0 } else { 0.0 };
        }
        return terms.value;
    };
    let inv_l2 = 1.0 / (length * length);
    let mut psi = 0.0;
    for (m, weight) in weights.iter_mut().enumerate().take(frame.len()) {
        if !frame.valid[m] {
            *weight = 0.0;
            continue;
        }
        let pose = &ws.marker_pose[m];
        let dx = pose.position - frame.position[m];
        let dr = pose.lab_from_material - frame.lab_from_material[m];
        let phi = dx.norm_squared() * inv_l2 + dr.frobenius_norm_squared() * 0.125;
        let r = phi.sqrt();
        if r <= delta {
            psi += phi;
            *weight = 1.0;
        } else {
            psi += 2.0 * delta * r - delta * delta;
            *weight = delta / r;
        }
    }
    terms.energy + 0.5 * objective.eta() * psi
}

/// The Nielsen damping update after an accepted step with gain ratio `ρ`:
/// `λ ← λ·max(1/3, 1 − (2ρ − 1)³)`, `ν ← 2` (Madsen, Nielsen & Tingleff 2004, §3.2).
pub(crate) fn accept_damping(lambda: f64, rho: f64) -> f64 {
    let t = 2.0 * rho - 1.0;
    (lambda * (1.0 - t * t * t).max(1.0 / 3.0)).max(1e-15)
}

/// `dst = src` for strain fields on one grid, without allocating (the derived
/// `clone_from` of [`Strain`] reallocates).
pub(crate) fn copy_strain(dst: &mut fastrod_core::Strain, src: &fastrod_core::Strain) {
    dst.kappa.copy_from_slice(&src.kappa);
    dst.nu.copy_from_slice(&src.nu);
}

/// `dst = src` for postures on one grid, without allocating.
pub(crate) fn copy_posture(dst: &mut fastrod_core::Posture, src: &fastrod_core::Posture) {
    dst.position.copy_from_slice(&src.position);
    dst.lab_from_material
        .copy_from_slice(&src.lab_from_material);
}
