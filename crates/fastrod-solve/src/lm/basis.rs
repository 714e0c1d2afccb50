//! Levenberg–Marquardt in the coefficient space of a basis `ε = ε̄ + A·c`.
//!
//! The energy rows of `r` are linear in `c`, so their part of the Gauss–Newton matrix,
//! `AᵀWA`, is constant and computed once ([`Basis::new`]); the marker rows come from one
//! forward tangent sweep per accepted step ([`Objective::normal_equations_weighted`]).
//! One iteration solves the Marquardt-scaled system by Cholesky,
//! ```text
//! (H + λ·diag H)·δ = −g,    H = AᵀWA + Σ_m ω_m (w_x J_xᵀJ_x + 2w_R J_φᵀJ_φ),   g = ∂J_H/∂c
//! ```
//! and accepts `c + δ` when it lowers `J_H` (Nielsen's `λ` update on the gain ratio
//! `ρ = ΔJ / (−gᵀδ − ½δᵀHδ)`), else raises `λ` and solves again. A step that would turn
//! an element by more than 0.5 rad raises `λ` in proportion and is solved again (a trust
//! bound in strain units: from a distant start an undamped Gauss–Newton step can coil the
//! rod into a spurious minimum; shortening it along its direction does not avoid that,
//! turning it toward the gradient does).

use fastrod_core::{
    Arm, EnergyQuadratic, LinearStrainMap, MarkerFrame, NormalEquations, Objective,
    StrainComponent, Workspace,
};

use crate::cholesky;
use crate::error::SolveError;
use crate::lm::{LmOptions, LmReport, MAX_DAMPING, StopReason, accept_damping, robust_value};

/// A basis checked against an arm, with its constant energy quadratic `U(c)`.
#[derive(Clone, Debug)]
pub struct Basis {
    arm: Arm,
    map: LinearStrainMap,
    energy: EnergyQuadratic,
    objective: Objective,
    /// Per column `j`: `max_i D0_i·|A_κ,i[·][j]|` (rotation of an element per unit
    /// coefficient) and `max_k |A_ν,k[·][j]|`.
    rotation_scale: Vec<f64>,
    stretch_scale: Vec<f64>,
}

impl Basis {
    /// Checks that `map` lives on `arm`'s grid and changes only the strains the arm
    /// reconstructs, and precomputes `U(c) = u0 + bᵀc + ½cᵀ(AᵀWA)c`.
    ///
    /// # Errors
    /// [`SolveError::BasisMismatch`] saying what differs.
    pub fn new(arm: &Arm, map: &LinearStrainMap) -> Result<Basis, SolveError> {
        let mismatch = |difference: String| SolveError::BasisMismatch {
            arm: arm.name().to_string(),
            difference,
        };
        if map.elements() != arm.elements() {
            return Err(mismatch(format!(
                "the basis is on a grid of {} elements, the arm has {}",
                map.elements(),
                arm.elements()
            )));
        }
        if map.parameters() == 0 {
            return Err(mismatch("the basis has no columns".into()));
        }
        let free = arm.free_strains();
        let rest = arm.rest_strain();
        for c in StrainComponent::ALL {
            if free.contains(c) {
                continue;
            }
            if !map.span(c).is_empty() {
                return Err(mismatch(format!(
                    "the basis changes {c}, which the arm holds fixed"
                )));
            }
            let n = c.grid_len(arm.elements());
            if let Some(i) =
                (0..n).find(|&i| (map.offset().get(c, i) - rest.get(c, i)).abs() > 1e-9)
            {
                return Err(mismatch(format!(
                    "its offset has {c} = {} at grid point {i}, but the arm holds {c} at {}",
                    map.offset().get(c, i),
                    rest.get(c, i)
                )));
            }
        }
        let p = map.parameters();
        let d0 = arm.rest_voronoi_lengths();
        let mut rotation_scale = vec![0.0_f64; p];
        let mut stretch_scale = vec![0.0_f64; p];
        for j in 0..p {
            for (i, d) in d0.iter().enumerate() {
                let b = map.kappa_block(i);
                let v = (b[j] * b[j] + b[p + j] * b[p + j] + b[2 * p + j] * b[2 * p + j]).sqrt();
                rotation_scale[j] = rotation_scale[j].max(d * v);
            }
            for k in 0..arm.elements() {
                let b = map.nu_block(k);
                let v = (b[j] * b[j] + b[p + j] * b[p + j] + b[2 * p + j] * b[2 * p + j]).sqrt();
                stretch_scale[j] = stretch_scale[j].max(v);
            }
        }
        Ok(Basis {
            arm: arm.clone(),
            map: map.clone(),
            energy: map.energy_quadratic(arm),
            objective: Objective::new(arm),
            rotation_scale,
            stretch_scale,
        })
    }

    /// The arm.
    #[must_use]
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The map `ε = ε̄ + A·c`.
    #[must_use]
    pub fn map(&self) -> &LinearStrainMap {
        &self.map
    }

    /// Number of coefficients `p`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.map.parameters()
    }

    /// The objective (the arm's `η`).
    #[must_use]
    pub fn objective(&self) -> &Objective {
        &self.objective
    }

    /// The energy as a quadratic in the coefficients.
    #[must_use]
    pub fn energy(&self) -> &EnergyQuadratic {
        &self.energy
    }
}

/// Levenberg–Marquardt in a basis, with all its scratch space: make one per thread and
/// call [`solve`](Self::solve) per frame (allocation-free).
#[derive(Clone, Debug)]
pub struct BasisLm<'b> {
    basis: &'b Basis,
    options: LmOptions,
    ws: Workspace,
    ne: NormalEquations,
    trial: Vec<f64>,
    step: Vec<f64>,
    factor: Vec<f64>,
    product: Vec<f64>,
    weights: Vec<f64>,
    trial_weights: Vec<f64>,
    covariance: Vec<f64>,
    has_covariance: bool,
    /// `A·δ` of a step, for the step bound.
    step_strain: fastrod_core::Strain,
}

impl<'b> BasisLm<'b> {
    /// A solver for `basis` with `options`.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] for settings out of range.
    pub fn new(basis: &'b Basis, options: LmOptions) -> Result<BasisLm<'b>, SolveError> {
        options.validate()?;
        let p = basis.parameters();
        let m = basis.arm.marker_count();
        Ok(BasisLm {
            basis,
            options,
            ws: Workspace::new(&basis.arm),
            ne: NormalEquations::new(m, p),
            trial: vec![0.0; p],
            step: vec![0.0; p],
            factor: vec![0.0; p * p],
            product: vec![0.0; p],
            weights: vec![1.0; m],
            trial_weights: vec![1.0; m],
            covariance: vec![0.0; p * p],
            has_covariance: false,
            step_strain: fastrod_core::Strain::zeros(basis.arm.elements()),
        })
    }

    /// The basis.
    #[must_use]
    pub fn basis(&self) -> &'b Basis {
        self.basis
    }

    /// The settings.
    #[must_use]
    pub fn options(&self) -> &LmOptions {
        &self.options
    }

    /// The evaluation at the last answer: its posture (`posture`), marker poses
    /// (`marker_pose`) and strains (`strain`).
    #[must_use]
    pub fn workspace(&self) -> &Workspace {
        &self.ws
    }

    /// The posterior covariance of the coefficients at the last answer, `H⁻¹` of the
    /// Gauss–Newton matrix of `J` (row-major `p × p`), when
    /// [`LmOptions::covariance`] is set and `H` is positive definite. With `J` read as a
    /// negative log-posterior (`η/2·Φ` the measurement term, `U` the prior), this is the
    /// Laplace approximation of the coefficients' covariance.
    #[must_use]
    pub fn covariance(&self) -> Option<&[f64]> {
        self.has_covariance.then_some(&self.covariance[..])
    }

    /// The minimised objective (`J`, or `J` with the Huber weight) at `coefficients` on
    /// `frame`, for choosing between starts. Allocation-free.
    ///
    /// # Errors
    /// [`SolveError::Frame`] or [`SolveError::Size`].
    pub fn value_at(
        &mut self,
        frame: &MarkerFrame,
        coefficients: &[f64],
    ) -> Result<f64, SolveError> {
        let basis = self.basis;
        let p = basis.parameters();
        if coefficients.len() != p {
            return Err(SolveError::Size {
                what: "the coefficient buffer",
                expected: p,
                got: coefficients.len(),
            });
        }
        frame
            .check_for(&basis.arm)
            .map_err(|source| SolveError::Frame { frame: 0, source })?;
        let terms = basis.objective.value_coefficients_prepared(
            &basis.arm,
            &basis.map,
            coefficients,
            frame,
            &mut self.ws,
        );
        Ok(robust_value(
            &basis.objective,
            basis.arm.length(),
            &terms,
            frame,
            &self.ws,
            self.options.huber,
            &mut self.trial_weights,
        ))
    }

    /// Minimises `J` over the coefficients from the start `coefficients`, which are
    /// overwritten with the answer. Only valid markers enter.
    ///
    /// # Errors
    /// [`SolveError::Frame`] for an unusable frame, [`SolveError::NoValidMarkers`],
    /// [`SolveError::Size`] for a buffer of another length, and, when
    /// [`LmOptions::require_convergence`] is set, [`SolveError::NotConverged`].
    pub fn solve(
        &mut self,
        frame: &MarkerFrame,
        coefficients: &mut [f64],
    ) -> Result<LmReport, SolveError> {
        let basis = self.basis;
        let (arm, map, obj) = (&basis.arm, &basis.map, &basis.objective);
        let p = map.parameters();
        if coefficients.len() != p {
            return Err(SolveError::Size {
                what: "the coefficient buffer",
                expected: p,
                got: coefficients.len(),
            });
        }
        frame
            .check_for(arm)
            .map_err(|source| SolveError::Frame { frame: 0, source })?;
        if frame.valid_count() == 0 {
            return Err(SolveError::NoValidMarkers { frame: 0 });
        }
        if coefficients.iter().any(|v| !v.is_finite()) {
            return Err(SolveError::Diverged {
                solver: "lm",
                iteration: 0,
                objective: f64::NAN,
                start: f64::NAN,
                advice: "the starting coefficients hold NaN or infinity; check the initial guess",
            });
        }
        let opts = self.options;
        let length = arm.length();
        self.has_covariance = false;

        // the start: J_H, its weights and the normal equations
        let mut terms;
        let mut value;
        if opts.huber.is_some() {
            terms = obj.value_coefficients_prepared(arm, map, coefficients, frame, &mut self.ws);
            value = robust_value(
                obj,
                length,
                &terms,
                frame,
                &self.ws,
                opts.huber,
                &mut self.weights,
            );
            obj.normal_equations_weighted(
                arm,
                map,
                &basis.energy,
                coefficients,
                frame,
                Some(&self.weights),
                &mut self.ws,
                &mut self.ne,
            );
        } else {
            terms = obj.normal_equations(
                arm,
                map,
                &basis.energy,
                coefficients,
                frame,
                &mut self.ws,
                &mut self.ne,
            );
            value = terms.value;
        }
        if !value.is_finite() {
            return Err(SolveError::Diverged {
                solver: "lm",
                iteration: 0,
                objective: value,
                start: value,
                advice: "J is not finite at the starting coefficients; check the initial guess",
            });
        }
        let start_objective = terms.value;
        let mut jacobian_evaluations = 1;
        let mut iterations = 0;
        let mut lambda = opts.damping;
        let mut nu = 2.0;
        let mut ws_at_c = true;
        let mut ne_at_c = true;
        let floor = self.diagonal_floor();
        let stop = 'outer: loop {
            // scaled gradient test at c
            let g = &self.ne.gradient;
            let h = &self.ne.hessian;
            let scaled = (0..p)
                .map(|j| g[j].abs() / h[j * p + j].max(floor).sqrt())
                .fold(0.0, f64::max);
            if scaled <= opts.gradient_tolerance * value.max(f64::MIN_POSITIVE).sqrt() {
                break StopReason::Gradient;
            }
            // damping loop: find a step that lowers J_H
            let (relative, small) = loop {
                if iterations >= opts.max_iterations {
                    break 'outer StopReason::IterationCap;
                }
                self.factor.copy_from_slice(&self.ne.hessian);
                for j in 0..p {
                    self.factor[j * p + j] += lambda * self.ne.hessian[j * p + j].max(floor);
                }
                if cholesky::factor_in_place(&mut self.factor, p).is_err() {
                    lambda *= nu;
                    nu *= 2.0;
                    if lambda > MAX_DAMPING {
                        break 'outer StopReason::Damping;
                    }
                    continue;
                }
                for (s, g) in self.step.iter_mut().zip(&self.ne.gradient) {
                    *s = -g;
                }
                cholesky::solve_in_place(&self.factor, p, &mut self.step);
                // a step beyond the trust bound: damp more (in proportion), solve again
                let shrink = self.step_bound();
                if shrink < 1.0 {
                    lambda *= (1.0 / shrink).max(2.0);
                    if lambda > MAX_DAMPING {
                        break 'outer StopReason::Damping;
                    }
                    continue;
                }
                for ((t, c), s) in self
                    .trial
                    .iter_mut()
                    .zip(coefficients.iter())
                    .zip(&self.step)
                {
                    *t = c + s;
                }
                let t_terms =
                    obj.value_coefficients_prepared(arm, map, &self.trial, frame, &mut self.ws);
                ws_at_c = false;
                let t_value = robust_value(
                    obj,
                    length,
                    &t_terms,
                    frame,
                    &self.ws,
                    opts.huber,
                    &mut self.trial_weights,
                );
                iterations += 1;
                // predicted decrease of the Gauss–Newton model: −gᵀδ − ½δᵀHδ
                let h = &self.ne.hessian;
                for (j, out) in self.product.iter_mut().enumerate() {
                    *out = dot(&h[j * p..(j + 1) * p], &self.step);
                }
                let predicted =
                    -dot(&self.ne.gradient, &self.step) - 0.5 * dot(&self.step, &self.product);
                let actual = value - t_value;
                let step_norm = norm(&self.step);
                let small =
                    step_norm <= opts.step_tolerance * (norm(coefficients) + opts.step_tolerance);
                if actual > 0.0 && t_value.is_finite() {
                    let rho = if predicted > 0.0 {
                        actual / predicted
                    } else {
                        1.0
                    };
                    lambda = accept_damping(lambda, rho);
                    nu = 2.0;
                    coefficients.copy_from_slice(&self.trial);
                    std::mem::swap(&mut self.weights, &mut self.trial_weights);
                    ws_at_c = true;
                    ne_at_c = false;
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
            obj.normal_equations_prepared(
                arm,
                map,
                &basis.energy,
                coefficients,
                frame,
                opts.huber.map(|_| &self.weights[..]),
                &mut self.ws,
                &mut self.ne,
            );
            jacobian_evaluations += 1;
            ne_at_c = true;
        };
        if !ws_at_c {
            terms = obj.value_coefficients_prepared(arm, map, coefficients, frame, &mut self.ws);
        }
        if opts.covariance {
            if !ne_at_c {
                obj.normal_equations_weighted(
                    arm,
                    map,
                    &basis.energy,
                    coefficients,
                    frame,
                    opts.huber.map(|_| &self.weights[..]),
                    &mut self.ws,
                    &mut self.ne,
                );
            }
            self.factor.copy_from_slice(&self.ne.hessian);
            if cholesky::factor_in_place(&mut self.factor, p).is_ok() {
                cholesky::inverse_into(&self.factor, p, &mut self.product, &mut self.covariance);
                self.has_covariance = true;
            }
        }
        if opts.require_convergence && !stop.converged() {
            return Err(SolveError::NotConverged {
                solver: "lm",
                iterations,
                objective: terms.value,
                best: Box::new(self.ws.strain.clone()),
                coefficients: coefficients.to_vec(),
            });
        }
        Ok(LmReport {
            terms,
            robust_value: value,
            iterations,
            jacobian_evaluations,
            stop,
            damping: lambda,
            start_objective,
        })
    }

    /// The factor (`≤ 1`) that brings the step within the trust bound: no element turned
    /// by more than [`MAX_STEP`](crate::lm::MAX_STEP) rad, no shear or stretch changed by
    /// more than it. A longer step leaves the region where the linearisation means
    /// anything (from a distant warm start an undamped step can coil the rod into a
    /// spurious minimum): the damping is raised by the factor's inverse and the step solved
    /// again. A per-column bound clears most steps in `O(p)`; only the others are applied
    /// to the grid.
    fn step_bound(&mut self) -> f64 {
        use crate::lm::MAX_STEP;
        let b = self.basis;
        let rot: f64 = self
            .step
            .iter()
            .zip(&b.rotation_scale)
            .map(|(d, s)| d.abs() * s)
            .sum();
        let stretch: f64 = self
            .step
            .iter()
            .zip(&b.stretch_scale)
            .map(|(d, s)| d.abs() * s)
            .sum();
        if rot <= MAX_STEP && stretch <= MAX_STEP {
            return 1.0;
        }
        b.map.apply_into(&self.step, &mut self.step_strain);
        let offset = b.map.offset();
        let d0 = b.arm.rest_voronoi_lengths();
        let turn = self
            .step_strain
            .kappa
            .iter()
            .zip(&offset.kappa)
            .zip(d0)
            .map(|((k, o), d)| (*k - *o).norm() * d)
            .fold(0.0, f64::max);
        let change = self
            .step_strain
            .nu
            .iter()
            .zip(&offset.nu)
            .map(|(v, o)| (*v - *o).max_abs())
            .fold(0.0, f64::max);
        (MAX_STEP / turn.max(change)).min(1.0)
    }

    /// A floor for the Marquardt scaling of columns that carry (almost) no curvature.
    fn diagonal_floor(&self) -> f64 {
        let p = self.basis.parameters();
        let max = (0..p)
            .map(|j| self.basis.energy.hessian[j * p + j])
            .fold(0.0, f64::max);
        (max * 1e-12).max(f64::MIN_POSITIVE)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}
