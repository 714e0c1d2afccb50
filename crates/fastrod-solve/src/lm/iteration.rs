//! The Levenberg–Marquardt iteration both solvers share ([`iterate`]); what differs
//! between them (the variables, the linear solve, the trust bound) is an [`LmProblem`].
//!
//! From an estimate `z` with `J_H(z)`, its gradient `g` and Gauss–Newton matrix `H`, one
//! trial solves the damped system and evaluates `J_H` at `z + δ`:
//! ```text
//! (H + λ·D)·δ = −g,    ρ = (J_H(z) − J_H(z + δ)) / (−gᵀδ − ½δᵀHδ)
//! ```
//! A trial that lowers `J_H` is accepted (Nielsen's update of `λ` on `ρ`,
//! [`accept_damping`]) and `z + δ` linearised; a rejected one, a damped matrix that is not
//! positive definite or a step beyond the trust bound raises `λ` and solves again.

use fastrod_core::ObjectiveTerms;

use crate::error::SolveError;
use crate::lm::{LmOptions, LmReport, MAX_DAMPING, StopReason, accept_damping};

/// One Levenberg–Marquardt problem: an estimate `z` linearised (`g`, `H`), a step `δ` and
/// a trial point `z + δ`, with the evaluations in the solver's workspace.
pub(crate) trait LmProblem {
    /// The Marquardt-scaled gradient at the estimate, `max_j |g_j|/√D_jj`.
    fn scaled_gradient(&self) -> f64;
    /// Solves `(H + λ·D)·δ = −g` for the step; `false` when the damped matrix is not
    /// positive definite (or the step not finite).
    fn solve_damped(&mut self, lambda: f64) -> bool;
    /// The factor (`≤ 1`) that brings the step within the trust bound.
    fn step_bound(&mut self) -> f64;
    /// `J` and the minimised `J_H` at `z + δ` (its marker weights into the trial's); the
    /// workspace then holds the trial's evaluation.
    fn evaluate_trial(&mut self) -> (ObjectiveTerms, f64);
    /// The decrease of the Gauss–Newton model, `−gᵀδ − ½δᵀHδ`.
    fn predicted_decrease(&mut self) -> f64;
    /// `|δ|`.
    fn step_norm(&self) -> f64;
    /// `|z|`.
    fn estimate_norm(&self) -> f64;
    /// Makes the trial (with its marker weights) the estimate.
    fn accept(&mut self);
    /// Linearises at the estimate, whose evaluation is in the workspace.
    fn linearise(&mut self);
}

/// How an [`iterate`] ended.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LmRun {
    pub(crate) stop: StopReason,
    pub(crate) iterations: u32,
    pub(crate) jacobian_evaluations: u32,
    /// `λ` at the end.
    pub(crate) damping: f64,
    /// `J` and `J_H` at the estimate.
    pub(crate) terms: ObjectiveTerms,
    pub(crate) value: f64,
    /// Whether the workspace holds the estimate's evaluation (not a rejected trial's).
    pub(crate) evaluated_at_estimate: bool,
    /// Whether the linearisation is at the estimate (not at the one before it).
    pub(crate) linearised_at_estimate: bool,
}

impl LmRun {
    /// The report of a solve that started at `J = start_objective`, or, when `options`
    /// require convergence and the cap stopped it, [`SolveError::NotConverged`] with the
    /// estimate from `best` (strains, coefficients).
    pub(crate) fn into_report(
        self,
        options: &LmOptions,
        solver: &'static str,
        start_objective: f64,
        best: impl FnOnce() -> (fastrod_core::Strain, Vec<f64>),
    ) -> Result<LmReport, SolveError> {
        if options.require_convergence && !self.stop.converged() {
            let (strain, coefficients) = best();
            return Err(SolveError::NotConverged {
                solver,
                iterations: self.iterations,
                objective: self.terms.value,
                best: Box::new(strain),
                coefficients,
            });
        }
        Ok(LmReport {
            terms: self.terms,
            robust_value: self.value,
            iterations: self.iterations,
            jacobian_evaluations: self.jacobian_evaluations,
            stop: self.stop,
            damping: self.damping,
            start_objective,
        })
    }
}

/// Iterates `problem` from its linearised start (`terms`, `J_H = value`) until a
/// convergence test or the cap of `options` stops it.
pub(crate) fn iterate<P: LmProblem>(
    problem: &mut P,
    options: &LmOptions,
    mut terms: ObjectiveTerms,
    mut value: f64,
) -> LmRun {
    let opts = options;
    let mut jacobian_evaluations = 1;
    let mut iterations = 0;
    let mut lambda = opts.damping;
    let mut nu = 2.0;
    let mut evaluated_at_estimate = true;
    let mut linearised_at_estimate = true;
    let stop = 'outer: loop {
        // scaled gradient test at z
        if problem.scaled_gradient()
            <= opts.gradient_tolerance * value.max(f64::MIN_POSITIVE).sqrt()
        {
            break StopReason::Gradient;
        }
        // damping loop: find a step that lowers J_H
        let (relative, small) = loop {
            if iterations >= opts.max_iterations {
                break 'outer StopReason::IterationCap;
            }
            if !problem.solve_damped(lambda) {
                lambda *= nu;
                nu *= 2.0;
                if lambda > MAX_DAMPING {
                    break 'outer StopReason::Damping;
                }
                continue;
            }
            // a step beyond the trust bound: damp more (in proportion), solve again
            let shrink = problem.step_bound();
            if shrink < 1.0 {
                lambda *= (1.0 / shrink).max(2.0);
                if lambda > MAX_DAMPING {
                    break 'outer StopReason::Damping;
                }
                continue;
            }
            let (t_terms, t_value) = problem.evaluate_trial();
            evaluated_at_estimate = false;
            iterations += 1;
            let predicted = problem.predicted_decrease();
            let actual = value - t_value;
            let small = problem.step_norm()
                <= opts.step_tolerance * (problem.estimate_norm() + opts.step_tolerance);
            if actual > 0.0 && t_value.is_finite() {
                let rho = if predicted > 0.0 {
                    actual / predicted
                } else {
                    1.0
                };
                lambda = accept_damping(lambda, rho);
                nu = 2.0;
                problem.accept();
                evaluated_at_estimate = true;
                linearised_at_estimate = false;
                let relative = actual / value;
                value = t_value;
                terms = t_terms;
                break (relative, small);
            }
            lambda *= nu;
            nu *= 2.0;
            if lambda > MAX_DAMPING {
                break 'outer StopReason::Damping;
            }
            if small {
                break 'outer StopReason::Step;
            }
        };
        if relative < opts.tolerance {
            break StopReason::RelativeDecrease;
        }
        if small {
            break StopReason::Step;
        }
        if iterations >= opts.max_iterations {
            break StopReason::IterationCap;
        }
        // the accepted trial's evaluation is still in the workspace
        problem.linearise();
        jacobian_evaluations += 1;
        linearised_at_estimate = true;
    };
    LmRun {
        stop,
        iterations,
        jacobian_evaluations,
        damping: lambda,
        terms,
        value,
        evaluated_at_estimate,
        linearised_at_estimate,
    }
}
