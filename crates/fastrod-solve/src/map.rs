//! The MAP refinement: the network's coefficients refined to the maximum a posteriori
//! estimate under the stated marker noise and the basis' Gaussian coefficient prior.
//!
//! With markers `x_m = x(s_m) + δx`, `δx ~ N(0, σ_x²I)` (`σ_x = σ_p·L`) and
//! `R_m = R(s_m)·Exp(a)`, `a ~ N(0, σ_a²I)`, and coefficients `c ~ N(μ, Σ)`, the negative
//! log-posterior is, up to a constant and to second order in the rotation noise
//! (`‖R − R·Exp(a)‖²_F = 4(1 − cos|a|) ≈ 2|a|²`),
//! ```text
//! V(c) = ½(c − μ)ᵀΛ(c − μ) + Σ_m valid_m·( w_x/2·|x(s_m) − x_m|² + w_R/2·‖R(s_m) − R_m‖²_F )
//! Λ = Σ⁻¹,   w_x = 1/(σ_p·L)²,   w_R = 1/(2σ_a²)
//! ```
//! In residual form `V = ½|r|²` with the prior rows `Lᵀ(c − μ)` (`Λ = L·Lᵀ`), the position
//! rows `√w_x·(x(s_m) − x_m)` and the rotation rows `√w_R·vec(R(s_m) − R_m)`; with the
//! marker Jacobian `J_x = ∂x(s_m)/∂c`, `J_φ = ∂φ(s_m)/∂c` (`δR = hat(δφ)·R`) the gradient and
//! the Gauss–Newton matrix are
//! ```text
//! g = Λ(c − μ) + Σ_m ( J_xᵀ·w_x·(x(s_m) − x_m) + J_φᵀ·w_R·vee(R Rₘᵀ − Rₘ Rᵀ) )
//! H = Λ + H_L,   H_L = Σ_m ( w_x·J_xᵀJ_x + 2w_R·J_φᵀJ_φ )     (‖hat(δφ)R‖²_F = 2|δφ|²)
//! ```
//! `H⁻¹` is the Laplace approximation of the posterior covariance; `H_L` is the information
//! the frame's markers carry, the measurement of the temporal filter. Unlike the plain `J`,
//! whose marker weight `η` is fixed and whose energy `U` is a stiffness, not a statistical
//! prior, `V` weighs the markers by how noisy they are stated to be and pulls toward the
//! coefficients the arm actually takes: at high noise it trusts the prior, at low noise the
//! markers (Bishop, *Pattern Recognition and Machine Learning*, §3.3, for the linear case).

use std::sync::Arc;

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::{
    GuessSession, InitialGuess, MarkerFrame, MarkerJacobian, MarkerNoise, ObjectiveTerms, Pose,
    Posture, Strain, Vec3, Workspace, so3,
};

use crate::error::SolveError;
use crate::estimation::{CoefficientPrior, check_noise, quadratic};
use crate::input::{check_coefficients, check_fit_frame, check_frame, diverged_at_start};
use crate::lm::iteration::{LmProblem, iterate};
use crate::lm::{Basis, BasisLm, LmOptions, LmReport, copy_posture, copy_strain};
use fastrod_core::dense as cholesky;

/// The MAP objective of the refinement `nn+map` on a basis, with the marker weights of a
/// stated noise: the negative log-posterior of the coefficients `c ~ N(μ, Σ)` given markers
/// with position noise `σ_x = σ_p·L` per coordinate and rotation noise `σ_a` rad,
/// ```text
/// V(c) = ½(c − μ)ᵀΛ(c − μ) + Σ_m valid_m·( w_x/2·|x(s_m) − x_m|² + w_R/2·‖R(s_m) − R_m‖²_F )
/// Λ = Σ⁻¹,   w_x = 1/(σ_p·L)²,   w_R = 1/(2σ_a²)
/// g = Λ(c − μ) + Σ_m ( J_xᵀ·w_x·(x(s_m) − x_m) + J_φᵀ·w_R·vee(R Rₘᵀ − Rₘ Rᵀ) )
/// H = Λ + H_L,   H_L = Σ_m ( w_x·J_xᵀJ_x + 2w_R·J_φᵀJ_φ )
/// ```
/// (`‖R − R·Exp(a)‖²_F ≈ 2|a|²` to second order; `H⁻¹` is the Laplace approximation of the
/// posterior covariance, `H_L` the markers' information, the temporal filter's
/// measurement). The prior is passed per evaluation (the temporal filter changes it every
/// frame).
#[derive(Clone, Debug)]
pub struct MapObjective {
    basis: Basis,
    noise: MarkerNoise,
    position_weight: f64,
    rotation_weight: f64,
}

/// The Gauss–Newton normal equations of `V` at one point.
#[derive(Clone, Debug, PartialEq)]
pub struct MapNormalEquations {
    /// `H = Λ + H_L`, row-major `p × p`.
    pub hessian: Vec<f64>,
    /// `H_L`, the markers' information, row-major `p × p`.
    pub likelihood_information: Vec<f64>,
    /// `g = ∂V/∂c`.
    pub gradient: Vec<f64>,
    /// The marker Jacobian it was built from.
    pub jacobian: MarkerJacobian,
}

impl MapNormalEquations {
    /// Buffers for `markers` markers and `p` coefficients.
    #[must_use]
    pub fn new(markers: usize, p: usize) -> MapNormalEquations {
        MapNormalEquations {
            hessian: vec![0.0; p * p],
            likelihood_information: vec![0.0; p * p],
            gradient: vec![0.0; p],
            jacobian: MarkerJacobian::new(markers, p),
        }
    }
}

impl MapObjective {
    /// The MAP objective on `basis` with the stated marker `noise`.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] for a noise level that is not positive and finite.
    pub fn new(basis: &Basis, noise: MarkerNoise) -> Result<MapObjective, SolveError> {
        check_noise(&noise)?;
        let sigma_x = noise.position * basis.arm().length();
        Ok(MapObjective {
            basis: basis.clone(),
            noise,
            position_weight: 1.0 / (sigma_x * sigma_x),
            rotation_weight: 1.0 / (2.0 * noise.angle * noise.angle),
        })
    }

    /// The basis.
    #[must_use]
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// The stated noise.
    #[must_use]
    pub fn noise(&self) -> MarkerNoise {
        self.noise
    }

    /// The marker weights `(w_x, w_R)`.
    #[must_use]
    pub fn weights(&self) -> (f64, f64) {
        (self.position_weight, self.rotation_weight)
    }

    /// `V(c)` with the prior `(mean, precision)`, and the plain `J = U + η/2·Φ` (its
    /// terms) at `c`; the posture and marker poses of `c` stay in `ws` (ready for
    /// [`linearise`](Self::linearise)). Allocation-free.
    ///
    /// # Panics
    /// If sizes differ from the basis (check frames with [`MarkerFrame::check_for`]).
    pub fn value(
        &self,
        coefficients: &[f64],
        mean: &[f64],
        precision: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
    ) -> (ObjectiveTerms, f64) {
        let b = &self.basis;
        let terms =
            b.objective()
                .value_coefficients_prepared(b.arm(), b.map(), coefficients, frame, ws);
        let v = quadratic(precision, mean, coefficients) + self.likelihood(&ws.marker_pose, frame);
        (terms, v)
    }

    /// `Σ_m valid_m·(w_x/2·|x(s_m) − x_m|² + w_R/2·‖R(s_m) − R_m‖²_F)` for the model marker
    /// poses `model`.
    #[must_use]
    pub fn likelihood(&self, model: &[Pose], frame: &MarkerFrame) -> f64 {
        let mut v = 0.0;
        for (m, pose) in model.iter().enumerate() {
            if !frame.valid[m] {
                continue;
            }
            let dx = pose.position - frame.position[m];
            let dr = pose.lab_from_material - frame.lab_from_material[m];
            v += self.position_weight * dx.norm_squared()
                + self.rotation_weight * dr.frobenius_norm_squared();
        }
        0.5 * v
    }

    /// The gradient and Gauss–Newton matrix of `V` at the point of the last
    /// [`value`](Self::value) on `ws` (one tangent sweep; the forward pass is reused).
    ///
    /// **Contract:** `ws` holds that evaluation, at these `coefficients` and this `frame`.
    ///
    /// # Panics
    /// If sizes differ.
    pub fn linearise(
        &self,
        coefficients: &[f64],
        mean: &[f64],
        precision: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
        out: &mut MapNormalEquations,
    ) {
        let b = &self.basis;
        let p = coefficients.len();
        b.objective()
            .marker_jacobian_prepared(b.arm(), b.map(), ws, &mut out.jacobian);
        let (wx, wr2) = (self.position_weight, 2.0 * self.rotation_weight);
        let hl = &mut out.likelihood_information;
        hl.fill(0.0);
        // the prior part of the gradient
        for (j, g) in out.gradient.iter_mut().enumerate() {
            let row = &precision[j * p..(j + 1) * p];
            *g = row
                .iter()
                .zip(coefficients.iter().zip(mean))
                .map(|(a, (c, m))| a * (c - m))
                .sum();
        }
        let jac = &out.jacobian;
        for (m, pose) in ws.marker_pose.iter().enumerate() {
            if !frame.valid[m] {
                continue;
            }
            let gx = (pose.position - frame.position[m]) * wx;
            let r = &pose.lab_from_material;
            let rm = &frame.lab_from_material[m];
            // spatial gradient of w_R/2·‖R − R_m‖²: w_R·vee(R R_mᵀ − R_m Rᵀ) = R·(body form)
            let gphi = *r * (so3::vee_antisymmetric(&rm.transpose_mul(r)) * self.rotation_weight);
            for a in 0..3 {
                let (jx, jr) = (jac.position_row(m, a), jac.rotation_row(m, a));
                for j in 0..p {
                    out.gradient[j] += gx[a] * jx[j] + gphi[a] * jr[j];
                    let (xj, rj) = (wx * jx[j], wr2 * jr[j]);
                    if xj == 0.0 && rj == 0.0 {
                        continue;
                    }
                    let row = &mut hl[j * p..(j + 1) * p];
                    for l in j..p {
                        row[l] += xj * jx[l] + rj * jr[l];
                    }
                }
            }
        }
        for j in 0..p {
            for l in 0..j {
                hl[j * p + l] = hl[l * p + j];
            }
        }
        for ((h, l), a) in out.hessian.iter_mut().zip(hl.iter()).zip(precision) {
            *h = l + a;
        }
    }

    /// The residuals `r` of `V = ½|r|²` at `c` into `out`: the `p` prior rows `Lᵀ(c − μ)`
    /// (`precision_factor` = `L`, lower, `Λ = L·Lᵀ`), then per valid marker three position
    /// rows `√w_x·(x(s_m) − x_m)` and nine rotation rows `√w_R·vec(R(s_m) − R_m)`
    /// (row-major). For checks against [`linearise`](Self::linearise); allocates `out`.
    pub fn residuals(
        &self,
        coefficients: &[f64],
        mean: &[f64],
        precision_factor: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
        out: &mut Vec<f64>,
    ) {
        let b = &self.basis;
        let p = coefficients.len();
        let _ = b
            .objective()
            .value_coefficients(b.arm(), b.map(), coefficients, frame, ws);
        out.clear();
        for k in 0..p {
            // (Lᵀ(c − μ))_k = Σ_i L_ik (c_i − μ_i)
            out.push(
                (k..p)
                    .map(|i| precision_factor[i * p + k] * (coefficients[i] - mean[i]))
                    .sum(),
            );
        }
        let (sx, sr) = (self.position_weight.sqrt(), self.rotation_weight.sqrt());
        for (m, pose) in ws.marker_pose.iter().enumerate() {
            if !frame.valid[m] {
                continue;
            }
            let dx = pose.position - frame.position[m];
            out.extend(dx.0.iter().map(|v| sx * v));
            let dr = pose.lab_from_material - frame.lab_from_material[m];
            out.extend(dr.0.iter().flatten().map(|v| sr * v));
        }
    }

    /// The Jacobian `∂r/∂c` of [`residuals`](Self::residuals) at `c` (row-major, one row
    /// per residual, `p` columns) from the marker Jacobian: prior rows `Lᵀ`, position rows
    /// `√w_x·J_x`, rotation rows `√w_R·vec(hat(J_φ,j)·R(s_m))` per column `j`. Allocates.
    pub fn residual_jacobian(
        &self,
        coefficients: &[f64],
        precision_factor: &[f64],
        frame: &MarkerFrame,
        ws: &mut Workspace,
    ) -> Vec<f64> {
        let b = &self.basis;
        let p = coefficients.len();
        let mut jac = MarkerJacobian::new(b.arm().marker_count(), p);
        b.objective()
            .marker_jacobian(b.arm(), b.map(), coefficients, ws, &mut jac);
        let mut out = Vec::new();
        for k in 0..p {
            for j in 0..p {
                out.push(if j >= k {
                    precision_factor[j * p + k]
                } else {
                    0.0
                });
            }
        }
        let (sx, sr) = (self.position_weight.sqrt(), self.rotation_weight.sqrt());
        for (m, pose) in ws.marker_pose.iter().enumerate() {
            if !frame.valid[m] {
                continue;
            }
            for a in 0..3 {
                out.extend(jac.position_row(m, a).iter().map(|v| sx * v));
            }
            let mut rot = vec![0.0; 9 * p];
            for j in 0..p {
                let dphi = Vec3::new(
                    jac.rotation_row(m, 0)[j],
                    jac.rotation_row(m, 1)[j],
                    jac.rotation_row(m, 2)[j],
                );
                let d = so3::hat(dphi) * pose.lab_from_material;
                for (e, v) in d.0.iter().flatten().enumerate() {
                    rot[e * p + j] = sr * v;
                }
            }
            out.extend(rot);
        }
        out
    }
}

/// `k` of the MAP refinement's starting box `μ ± k·√diag(Σ)` ([`MapLm::start_in_prior`]).
pub(crate) const START_BOX: f64 = 3.0;

/// Levenberg–Marquardt (in practice 1–3 Gauss–Newton steps from the network's answer) on
/// `V(c)`, with all its scratch space; the prior may change between solves.
#[derive(Clone, Debug)]
pub(crate) struct MapLm {
    objective: MapObjective,
    options: LmOptions,
    ws: Workspace,
    ne: MapNormalEquations,
    mean: Vec<f64>,
    precision: Vec<f64>,
    /// The prior's marginal standard deviations `√Σ_jj` (the start's box).
    spread: Vec<f64>,
    trial: Vec<f64>,
    step: Vec<f64>,
    factor: Vec<f64>,
    product: Vec<f64>,
    step_strain: Strain,
    /// Whether `ne` is the linearisation at the last answer (else at the point one
    /// accepted step before it).
    linearised_at_estimate: bool,
}

impl MapLm {
    pub(crate) fn new(
        objective: MapObjective,
        options: LmOptions,
        prior: &CoefficientPrior,
    ) -> Result<MapLm, SolveError> {
        options.validate()?;
        let basis = objective.basis().clone();
        let p = basis.parameters();
        if prior.parameters() != p {
            return Err(SolveError::InvalidPrior {
                problem: format!(
                    "it has {} coefficients but the basis {p}; use the prior stored with this model",
                    prior.parameters()
                ),
            });
        }
        let m = basis.arm().marker_count();
        Ok(MapLm {
            ws: Workspace::new(basis.arm()),
            ne: MapNormalEquations::new(m, p),
            mean: prior.mean().to_vec(),
            precision: prior.precision().to_vec(),
            spread: (0..p)
                .map(|j| prior.covariance()[j * p + j].sqrt())
                .collect(),
            trial: vec![0.0; p],
            step: vec![0.0; p],
            factor: vec![0.0; p * p],
            product: vec![0.0; p],
            step_strain: Strain::zeros(basis.arm().elements()),
            linearised_at_estimate: false,
            objective,
            options,
        })
    }

    /// Sets the prior of the next solves: mean, precision and covariance (`p × p`).
    pub(crate) fn set_prior(&mut self, mean: &[f64], precision: &[f64], covariance: &[f64]) {
        let p = mean.len();
        self.mean.copy_from_slice(mean);
        self.precision.copy_from_slice(precision);
        for (j, s) in self.spread.iter_mut().enumerate() {
            *s = covariance[j * p + j].sqrt();
        }
    }

    /// The squared Mahalanobis distance `d² = (c − μ)ᵀΛ(c − μ)` of `c` from the prior.
    pub(crate) fn prior_distance(&self, coefficients: &[f64]) -> f64 {
        2.0 * quadratic(&self.precision, &self.mean, coefficients)
    }

    /// The start of the solve: the initial guess `c`, or `c` with every coefficient
    /// clamped into the prior's box `μ_j ± k·√Σ_jj` (`k` = [`START_BOX`]) when that is
    /// the lower `V`. A network trained on the plain `J` can answer far outside the prior
    /// where `J` hardly tells (the octopus arm's shear and stretch: hundreds of standard
    /// deviations out, measured on its demo), and a few Gauss–Newton steps of the strongly
    /// nonlinear `V` from there end in another basin; from the box they reach the
    /// posterior's. Inside the box the guess is kept as it is (no evaluation). Returns
    /// whether the start was clamped.
    pub(crate) fn start_in_prior(
        &mut self,
        frame: &MarkerFrame,
        coefficients: &mut [f64],
    ) -> Result<bool, SolveError> {
        let mut clamped = false;
        for (j, t) in self.trial.iter_mut().enumerate() {
            let (lo, hi) = (
                self.mean[j] - START_BOX * self.spread[j],
                self.mean[j] + START_BOX * self.spread[j],
            );
            // NaN stays NaN (the solve refuses it with its message)
            *t = if coefficients[j] < lo {
                lo
            } else if coefficients[j] > hi {
                hi
            } else {
                coefficients[j]
            };
            clamped |= *t != coefficients[j] && coefficients[j].is_finite();
        }
        if !clamped {
            return Ok(false);
        }
        let trial = std::mem::take(&mut self.trial);
        let inside = self.evaluate(frame, &trial).map(|(_, v)| v);
        let outside = self.evaluate(frame, coefficients).map(|(_, v)| v);
        self.trial = trial;
        let (inside, outside) = (inside?, outside?);
        let better = inside < outside || (inside.is_finite() && !outside.is_finite());
        if better {
            coefficients.copy_from_slice(&self.trial);
        }
        Ok(better)
    }

    pub(crate) fn workspace(&self) -> &Workspace {
        &self.ws
    }

    /// `H` and `H_L` of the last linearisation, and whether it was at the answer.
    pub(crate) fn normal_equations(&self) -> (&MapNormalEquations, bool) {
        (&self.ne, self.linearised_at_estimate)
    }

    /// The plain `J` and `V` at `coefficients` (the evaluation into the workspace).
    pub(crate) fn evaluate(
        &mut self,
        frame: &MarkerFrame,
        coefficients: &[f64],
    ) -> Result<(ObjectiveTerms, f64), SolveError> {
        check_coefficients(coefficients, self.mean.len())?;
        check_frame(frame, self.objective.basis().arm())?;
        Ok(self.objective.value(
            coefficients,
            &self.mean,
            &self.precision,
            frame,
            &mut self.ws,
        ))
    }

    /// Minimises `V` from `coefficients` (overwritten with the answer) over the valid
    /// markers of `frame`; with `exact_information`, the normal equations are re-linearised
    /// at the answer when the last step left them one step behind.
    pub(crate) fn solve(
        &mut self,
        frame: &MarkerFrame,
        coefficients: &mut [f64],
        exact_information: bool,
    ) -> Result<LmReport, SolveError> {
        let p = self.mean.len();
        check_coefficients(coefficients, p)?;
        check_fit_frame(frame, self.objective.basis().arm())?;
        if coefficients.iter().any(|v| !v.is_finite()) {
            return Err(diverged_at_start(
                "nn+map",
                f64::NAN,
                "the starting coefficients hold NaN or infinity; check the initial guess",
            ));
        }
        let (terms, value) = self.objective.value(
            coefficients,
            &self.mean,
            &self.precision,
            frame,
            &mut self.ws,
        );
        if !value.is_finite() {
            return Err(diverged_at_start(
                "nn+map",
                value,
                "the MAP objective is not finite at the start; check the initial guess and the noise",
            ));
        }
        self.objective.linearise(
            coefficients,
            &self.mean,
            &self.precision,
            frame,
            &mut self.ws,
            &mut self.ne,
        );
        let opts = self.options;
        let floor = self.diagonal_floor();
        let mut run = iterate(
            &mut MapProblem {
                lm: self,
                frame,
                coefficients,
                floor,
            },
            &opts,
            terms,
            value,
        );
        if !run.evaluated_at_estimate {
            let (t, v) = self.objective.value(
                coefficients,
                &self.mean,
                &self.precision,
                frame,
                &mut self.ws,
            );
            run.terms = t;
            run.value = v;
        }
        self.linearised_at_estimate = run.linearised_at_estimate;
        if exact_information && !run.linearised_at_estimate {
            self.objective.linearise(
                coefficients,
                &self.mean,
                &self.precision,
                frame,
                &mut self.ws,
                &mut self.ne,
            );
            self.linearised_at_estimate = true;
        }
        run.into_report(&opts, "nn+map", terms.value, || {
            (self.ws.strain.clone(), coefficients.to_vec())
        })
    }

    /// A floor for the damping's diagonal scale. `H = Λ + H_L` has a positive diagonal (the
    /// prior's precision is positive definite), so the floor only guards against underflow:
    /// a floor relative to the largest precision would freeze the coefficients of a basis
    /// whose prior is nearly degenerate in other directions (variances 1e-30 beside 1e2).
    fn diagonal_floor(&self) -> f64 {
        f64::MIN_POSITIVE
    }
}

/// One [`MapLm::solve`] as an [`LmProblem`].
struct MapProblem<'s> {
    lm: &'s mut MapLm,
    frame: &'s MarkerFrame,
    coefficients: &'s mut [f64],
    floor: f64,
}

impl LmProblem for MapProblem<'_> {
    fn scaled_gradient(&self) -> f64 {
        let p = self.coefficients.len();
        let (g, h) = (&self.lm.ne.gradient, &self.lm.ne.hessian);
        (0..p)
            .map(|j| g[j].abs() / h[j * p + j].max(self.floor).sqrt())
            .fold(0.0, f64::max)
    }

    fn solve_damped(&mut self, lambda: f64) -> bool {
        let p = self.coefficients.len();
        let lm = &mut *self.lm;
        lm.factor.copy_from_slice(&lm.ne.hessian);
        for j in 0..p {
            lm.factor[j * p + j] += lambda * lm.ne.hessian[j * p + j].max(self.floor);
        }
        if cholesky::factor_in_place(&mut lm.factor, p).is_err() {
            return false;
        }
        for (s, g) in lm.step.iter_mut().zip(&lm.ne.gradient) {
            *s = -g;
        }
        cholesky::solve_in_place(&lm.factor, p, &mut lm.step);
        lm.step.iter().all(|v| v.is_finite())
    }

    fn step_bound(&mut self) -> f64 {
        let lm = &mut *self.lm;
        lm.objective
            .basis()
            .step_bound(&lm.step, &mut lm.step_strain)
    }

    fn evaluate_trial(&mut self) -> (ObjectiveTerms, f64) {
        let lm = &mut *self.lm;
        for ((t, c), s) in lm
            .trial
            .iter_mut()
            .zip(self.coefficients.iter())
            .zip(&lm.step)
        {
            *t = c + s;
        }
        lm.objective
            .value(&lm.trial, &lm.mean, &lm.precision, self.frame, &mut lm.ws)
    }

    fn predicted_decrease(&mut self) -> f64 {
        let p = self.coefficients.len();
        let lm = &mut *self.lm;
        let h = &lm.ne.hessian;
        for (j, out) in lm.product.iter_mut().enumerate() {
            *out = dot(&h[j * p..(j + 1) * p], &lm.step);
        }
        -dot(&lm.ne.gradient, &lm.step) - 0.5 * dot(&lm.step, &lm.product)
    }

    fn step_norm(&self) -> f64 {
        dot(&self.lm.step, &self.lm.step).sqrt()
    }

    fn estimate_norm(&self) -> f64 {
        dot(self.coefficients, self.coefficients).sqrt()
    }

    fn accept(&mut self) {
        self.coefficients.copy_from_slice(&self.lm.trial);
    }

    fn linearise(&mut self) {
        let lm = &mut *self.lm;
        lm.objective.linearise(
            self.coefficients,
            &lm.mean,
            &lm.precision,
            self.frame,
            &mut lm.ws,
            &mut lm.ne,
        );
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// What one MAP-refined frame took.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MapReport {
    /// Plain `J` at the answer (over the valid markers).
    pub terms: ObjectiveTerms,
    /// Plain `J` at the network's answer.
    pub network_objective: f64,
    /// The solve's report (`None` for a frame without valid markers under the filter:
    /// the prediction).
    pub lm: Option<LmReport>,
    /// `d²` of the MAP answer from the static prior (NaN under the filter).
    pub prior_distance: f64,
    /// Whether that answer lay beyond the prior's threshold, so that `nn+lm` served the
    /// frame ([`MapOptions::trust_prior`](crate::MapOptions::trust_prior)).
    pub beyond_prior: bool,
}

/// The engine of `nn+map`: the network's coefficients (occluded markers filled from the
/// previous answer, or the filter's prediction), refined to the MAP estimate under the
/// static prior, or, with the temporal filter, under the filter's prediction.
pub(crate) struct MapEngine {
    session: Box<dyn GuessSession>,
    basis: Basis,
    lm: MapLm,
    /// The prior check (no filter, prior not trusted): `nn+lm` for the frames whose MAP
    /// answer lies beyond `χ²_p` at [`PRIOR_TAIL`](crate::PRIOR_TAIL), and that threshold.
    check: Option<(Box<BasisLm>, f64)>,
    /// Whether the last frame was served by the check's `nn+lm`.
    served_by_check: bool,
    filter: Option<crate::temporal::FrameFilter>,
    /// The covariance `H⁻¹` at the answer is wanted (every frame).
    covariance_wanted: bool,
    covariance: Vec<f64>,
    has_covariance: bool,
    information: Vec<f64>,
    factor: Vec<f64>,
    column: Vec<f64>,
    filled: MarkerFrame,
    previous: Vec<Pose>,
    has_previous: bool,
    /// The memory saved by [`save_memory`](Self::save_memory).
    saved: Vec<Pose>,
    saved_has_previous: bool,
    rest: Vec<Pose>,
    network: Vec<f64>,
}

impl MapEngine {
    pub(crate) fn new(
        guess: &Arc<dyn InitialGuess>,
        basis: &Basis,
        noise: MarkerNoise,
        prior: &CoefficientPrior,
        refine: LmOptions,
        filter: Option<crate::temporal::FrameFilter>,
        trust_prior: bool,
    ) -> Result<MapEngine, SolveError> {
        if guess.map().parameters() != basis.parameters() {
            return Err(SolveError::BasisMismatch {
                arm: basis.arm().name().to_string(),
                difference: format!(
                    "the network gives {} coefficients, the basis has {}",
                    guess.map().parameters(),
                    basis.parameters()
                ),
            });
        }
        let arm = basis.arm();
        let p = basis.parameters();
        let lm = MapLm::new(MapObjective::new(basis, noise)?, refine, prior)?;
        let rest_strain = arm.rest_strain();
        let rest_posture = fastrod_core::integrate(arm, rest_strain);
        let mut rest = vec![Pose::IDENTITY; arm.marker_count()];
        marker_poses_into(arm, rest_strain, &rest_posture, &mut rest);
        let check = if trust_prior || filter.is_some() {
            None
        } else {
            let mut lm = Box::new(BasisLm::new(basis, refine)?);
            // one solve now (the rest posture's markers), so that the buffers it makes on
            // first use exist before the first frame: frames stay allocation-free
            let _ = lm.solve(&MarkerFrame::from_poses(&rest), &mut vec![0.0; p]);
            Some((
                lm,
                crate::estimation::chi_square_quantile(p, crate::estimation::PRIOR_TAIL),
            ))
        };
        Ok(MapEngine {
            session: Arc::clone(guess).session(),
            basis: basis.clone(),
            lm,
            check,
            served_by_check: false,
            filter,
            covariance_wanted: refine.covariance,
            covariance: vec![0.0; p * p],
            has_covariance: false,
            information: vec![0.0; p * p],
            factor: vec![0.0; p * p],
            column: vec![0.0; p],
            filled: MarkerFrame::empty(arm.marker_count()),
            previous: rest.clone(),
            has_previous: false,
            saved: rest.clone(),
            saved_has_previous: false,
            rest,
            network: vec![0.0; p],
        })
    }

    pub(crate) fn forget(&mut self) {
        self.has_previous = false;
        if let Some(f) = &mut self.filter {
            f.reset();
        }
    }

    /// Saves the memory of the frames before (the previous answer, and the filter's
    /// state and clock), allocation-free, so that a frame solved twice (the outlier test's
    /// second solve) starts from the frame before it and updates the filter once.
    pub(crate) fn save_memory(&mut self) {
        self.saved.copy_from_slice(&self.previous);
        self.saved_has_previous = self.has_previous;
        if let Some(f) = &mut self.filter {
            f.save();
        }
    }

    /// Restores the memory of [`save_memory`](Self::save_memory).
    pub(crate) fn restore_memory(&mut self) {
        self.previous.copy_from_slice(&self.saved);
        self.has_previous = self.saved_has_previous;
        if let Some(f) = &mut self.filter {
            f.restore();
        }
    }

    pub(crate) fn workspace(&self) -> &Workspace {
        match &self.check {
            Some((lm, _)) if self.served_by_check => lm.workspace(),
            _ => self.lm.workspace(),
        }
    }

    pub(crate) fn covariance(&self) -> Option<&[f64]> {
        self.has_covariance.then_some(&self.covariance[..])
    }

    pub(crate) fn information(&self) -> Option<&[f64]> {
        self.covariance_wanted.then_some(&self.information[..])
    }

    pub(crate) fn filter(&self) -> Option<&crate::temporal::FrameFilter> {
        self.filter.as_ref()
    }

    /// One frame at `time` (`None`: one frame interval after the last): the answer into
    /// `coefficients`, `strain`, `posture`. A frame without any valid marker is served by
    /// the filter's prediction (an error without the filter: the caller flags it).
    pub(crate) fn reconstruct(
        &mut self,
        frame: &MarkerFrame,
        time: Option<f64>,
        coefficients: &mut [f64],
        strain: &mut Strain,
        posture: &mut Posture,
    ) -> Result<MapReport, SolveError> {
        let arm = self.basis.arm();
        check_coefficients(coefficients, self.basis.parameters())?;
        check_frame(frame, arm)?;
        self.has_covariance = false;
        self.served_by_check = false;
        let p = self.basis.parameters();
        if let Some(f) = &mut self.filter {
            f.predict(time);
            let (mean, precision, covariance) = f.coefficient_prior();
            self.lm.set_prior(mean, precision, covariance);
        }
        if frame.valid_count() == 0 {
            // nothing measured: the filter's prediction (without a filter the caller
            // flags the frame before it gets here)
            let Some(f) = &mut self.filter else {
                return Err(SolveError::NoValidMarkers { frame: 0 });
            };
            f.skip_update();
            coefficients.copy_from_slice(f.coefficients());
            let (terms, _) = self.lm.evaluate(frame, coefficients)?;
            let ws = self.lm.workspace();
            copy_strain(strain, &ws.strain);
            copy_posture(posture, &ws.posture);
            self.previous.copy_from_slice(&self.lm.ws.marker_pose);
            self.has_previous = true;
            if self.covariance_wanted {
                self.covariance.copy_from_slice(f.coefficient_covariance());
                self.has_covariance = true;
                self.information.copy_from_slice(f.coefficient_prior().1);
            }
            return Ok(MapReport {
                terms,
                network_objective: f64::NAN,
                lm: None,
                prior_distance: f64::NAN,
                beyond_prior: false,
            });
        }
        // the network's input: every marker; occluded ones from the prediction (filter) or
        // the previous answer
        let input = if frame.valid_count() == frame.len() {
            frame
        } else {
            if let Some(f) = &self.filter {
                // the predicted posture's marker poses
                self.network.copy_from_slice(f.coefficients());
                let c = std::mem::take(&mut self.network);
                let evaluated = self.lm.evaluate(frame, &c);
                self.network = c;
                evaluated?;
                self.previous.copy_from_slice(&self.lm.ws.marker_pose);
                self.has_previous = true;
            }
            let source = if self.has_previous {
                &self.previous
            } else {
                &self.rest
            };
            for (m, fill) in source.iter().enumerate() {
                if frame.valid[m] {
                    self.filled.position[m] = frame.position[m];
                    self.filled.lab_from_material[m] = frame.lab_from_material[m];
                } else {
                    self.filled.position[m] = fill.position;
                    self.filled.lab_from_material[m] = fill.lab_from_material;
                }
                self.filled.valid[m] = true;
            }
            &self.filled
        };
        self.session.coefficients_into(input, coefficients);
        self.network.copy_from_slice(coefficients);
        self.lm.start_in_prior(frame, coefficients)?;
        let want_exact = self.covariance_wanted;
        let report = self.lm.solve(frame, coefficients, want_exact)?;
        // d² from the static prior (under the filter the prior is its prediction)
        let prior_distance = if self.filter.is_none() {
            self.lm.prior_distance(coefficients)
        } else {
            f64::NAN
        };
        if let Some((lm, threshold)) = &mut self.check
            && prior_distance > *threshold
        {
            // a posture the prior does not describe: the markers alone, through J
            coefficients.copy_from_slice(&self.network);
            let report = lm.solve(frame, coefficients)?;
            let ws = lm.workspace();
            copy_strain(strain, &ws.strain);
            copy_posture(posture, &ws.posture);
            self.previous.copy_from_slice(&ws.marker_pose);
            self.has_previous = true;
            self.served_by_check = true;
            if self.covariance_wanted {
                if let Some(c) = lm.covariance() {
                    self.covariance.copy_from_slice(c);
                    self.has_covariance = true;
                }
                if let Some(i) = lm.information() {
                    self.information.copy_from_slice(i);
                }
            }
            return Ok(MapReport {
                terms: report.terms,
                network_objective: report.start_objective,
                lm: Some(report),
                prior_distance,
                beyond_prior: true,
            });
        }
        let ws = self.lm.workspace();
        copy_strain(strain, &ws.strain);
        copy_posture(posture, &ws.posture);
        self.previous.copy_from_slice(&ws.marker_pose);
        self.has_previous = true;
        let (ne, _) = self.lm.normal_equations();
        if let Some(f) = &mut self.filter {
            // the posterior of the coefficients, N(ĉ, H⁻¹), into the filter's state
            self.factor.copy_from_slice(&ne.hessian);
            if cholesky::factor_in_place(&mut self.factor, p).is_ok() {
                cholesky::inverse_into(&self.factor, p, &mut self.column, &mut self.covariance);
                f.update(coefficients, &self.covariance);
                if self.covariance_wanted {
                    self.has_covariance = true;
                }
            } else {
                f.skip_update();
            }
        } else if self.covariance_wanted {
            self.factor.copy_from_slice(&ne.hessian);
            if cholesky::factor_in_place(&mut self.factor, p).is_ok() {
                cholesky::inverse_into(&self.factor, p, &mut self.column, &mut self.covariance);
                self.has_covariance = true;
            }
        }
        if self.covariance_wanted {
            self.information.copy_from_slice(&ne.hessian);
        }
        Ok(MapReport {
            terms: report.terms,
            network_objective: report.start_objective,
            lm: Some(report),
            prior_distance,
            beyond_prior: false,
        })
    }
}
