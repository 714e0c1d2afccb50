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

use std::sync::Arc;

use fastrod_core::dense::{self, dot, norm};
use fastrod_core::{
    Arm, EnergyQuadratic, LinearStrainMap, MarkerFrame, NormalEquations, Objective, ObjectiveTerms,
    StrainComponent, Workspace,
};

use crate::error::SolveError;
use crate::input::{check_coefficients, check_fit_frame, check_frame, diverged_at_start};
use crate::lm::iteration::{LmProblem, iterate};
use crate::lm::{LmOptions, LmReport, robust_value};

/// A basis checked against an arm, with its constant energy quadratic `U(c)`. Cheap to
/// clone (the data is shared): every solver in the basis holds one.
#[derive(Clone, Debug)]
pub struct Basis(Arc<BasisData>);

#[derive(Debug)]
struct BasisData {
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
                let v = column_norm(map.kappa_block(i), p, j);
                rotation_scale[j] = rotation_scale[j].max(d * v);
            }
            for k in 0..arm.elements() {
                let v = column_norm(map.nu_block(k), p, j);
                stretch_scale[j] = stretch_scale[j].max(v);
            }
        }
        Ok(Basis(Arc::new(BasisData {
            arm: arm.clone(),
            map: map.clone(),
            energy: map.energy_quadratic(arm),
            objective: Objective::new(arm),
            rotation_scale,
            stretch_scale,
        })))
    }

    /// The arm.
    #[must_use]
    pub fn arm(&self) -> &Arm {
        &self.0.arm
    }

    /// The map `ε = ε̄ + A·c`.
    #[must_use]
    pub fn map(&self) -> &LinearStrainMap {
        &self.0.map
    }

    /// Number of coefficients `p`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.0.map.parameters()
    }

    /// The objective (the arm's `η`).
    #[must_use]
    pub fn objective(&self) -> &Objective {
        &self.0.objective
    }

    /// The energy as a quadratic in the coefficients.
    #[must_use]
    pub fn energy(&self) -> &EnergyQuadratic {
        &self.0.energy
    }

    /// The factor (`≤ 1`) that brings `step` within the trust bound (see
    /// [`BasisLm`]'s step bound), with `scratch` for `A·δ` on the grid.
    pub(crate) fn step_bound(&self, step: &[f64], scratch: &mut fastrod_core::Strain) -> f64 {
        use crate::lm::MAX_STEP;
        let b = &*self.0;
        let rot = scaled_l1(step, &b.rotation_scale);
        let stretch = scaled_l1(step, &b.stretch_scale);
        if rot <= MAX_STEP && stretch <= MAX_STEP {
            return 1.0;
        }
        b.map.apply_into(step, scratch);
        let offset = b.map.offset();
        let d0 = b.arm.rest_voronoi_lengths();
        let turn = scratch
            .kappa
            .iter()
            .zip(&offset.kappa)
            .zip(d0)
            .map(|((k, o), d)| (*k - *o).norm() * d)
            .fold(0.0, f64::max);
        let change = scratch
            .nu
            .iter()
            .zip(&offset.nu)
            .map(|(v, o)| (*v - *o).max_abs())
            .fold(0.0, f64::max);
        (MAX_STEP / turn.max(change)).min(1.0)
    }
}

/// Levenberg–Marquardt in a basis, with all its scratch space: make one per thread and
/// call [`solve`](Self::solve) per frame (allocation-free).
#[derive(Clone, Debug)]
pub struct BasisLm {
    basis: Basis,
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
    /// Whether `ne.hessian` is the Gauss–Newton matrix at the last answer.
    has_information: bool,
    /// `A·δ` of a step, for the step bound.
    step_strain: fastrod_core::Strain,
}

impl BasisLm {
    /// A solver for `basis` with `options`.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] for settings out of range.
    pub fn new(basis: &Basis, options: LmOptions) -> Result<BasisLm, SolveError> {
        options.validate()?;
        let p = basis.parameters();
        let m = basis.arm().marker_count();
        Ok(BasisLm {
            basis: basis.clone(),
            options,
            ws: Workspace::new(basis.arm()),
            ne: NormalEquations::new(m, p),
            trial: vec![0.0; p],
            step: vec![0.0; p],
            factor: vec![0.0; p * p],
            product: vec![0.0; p],
            weights: vec![1.0; m],
            trial_weights: vec![1.0; m],
            covariance: vec![0.0; p * p],
            has_covariance: false,
            has_information: false,
            step_strain: fastrod_core::Strain::zeros(basis.arm().elements()),
        })
    }

    /// The basis.
    #[must_use]
    pub fn basis(&self) -> &Basis {
        &self.basis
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

    /// The Gauss–Newton information matrix `H` of `J` at the last answer (row-major
    /// `p × p`; the inverse of [`covariance`](Self::covariance), and the measurement
    /// information of a filter in coefficient space), when [`LmOptions::covariance`] is
    /// set:
    /// ```text
    /// H = AᵀWA + Σ_m ω_m (w_x J_xᵀJ_x + 2w_R J_φᵀJ_φ)     (ω_m the Huber weights, 1 without)
    /// ```
    #[must_use]
    pub fn information(&self) -> Option<&[f64]> {
        self.has_information.then_some(&self.ne.hessian[..])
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
        let basis = Arc::clone(&self.basis.0);
        check_coefficients(coefficients, basis.map.parameters())?;
        check_frame(frame, &basis.arm)?;
        let (_, value) = evaluate(
            &basis,
            self.options.huber,
            coefficients,
            frame,
            &mut self.ws,
            &mut self.trial_weights,
        );
        Ok(value)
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
        let basis = Arc::clone(&self.basis.0);
        let (arm, map, obj) = (&basis.arm, &basis.map, &basis.objective);
        let p = map.parameters();
        check_coefficients(coefficients, p)?;
        check_fit_frame(frame, arm)?;
        if coefficients.iter().any(|v| !v.is_finite()) {
            return Err(diverged_at_start(
                "lm",
                f64::NAN,
                "the starting coefficients hold NaN or infinity; check the initial guess",
            ));
        }
        let opts = self.options;
        self.has_covariance = false;
        self.has_information = false;

        // the start: J_H, its weights and the normal equations
        let (terms, value);
        if opts.huber.is_some() {
            (terms, value) = evaluate(
                &basis,
                opts.huber,
                coefficients,
                frame,
                &mut self.ws,
                &mut self.weights,
            );
            self.normal_equations_at(frame, coefficients);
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
            return Err(diverged_at_start(
                "lm",
                value,
                "J is not finite at the starting coefficients; check the initial guess",
            ));
        }
        let start_objective = terms.value;
        let floor = self.diagonal_floor();
        let mut run = iterate(
            &mut BasisProblem {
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
            run.terms =
                obj.value_coefficients_prepared(arm, map, coefficients, frame, &mut self.ws);
        }
        if opts.covariance {
            if !run.linearised_at_estimate {
                self.normal_equations_at(frame, coefficients);
            }
            self.has_information = true;
            self.factor.copy_from_slice(&self.ne.hessian);
            if dense::factor_in_place(&mut self.factor, p).is_ok() {
                dense::inverse_into(&self.factor, p, &mut self.product, &mut self.covariance);
                self.has_covariance = true;
            }
        }
        run.into_report(&opts, "lm", start_objective, || {
            (self.ws.strain.clone(), coefficients.to_vec())
        })
    }

    /// The normal equations at `coefficients`, evaluated afresh, with the marker weights
    /// of the estimate under Huber.
    fn normal_equations_at(&mut self, frame: &MarkerFrame, coefficients: &[f64]) {
        let basis = Arc::clone(&self.basis.0);
        basis.objective.normal_equations_weighted(
            &basis.arm,
            &basis.map,
            &basis.energy,
            coefficients,
            frame,
            self.options.huber.map(|_| &self.weights[..]),
            &mut self.ws,
            &mut self.ne,
        );
    }

    /// The factor (`≤ 1`) that brings the step within the trust bound: no element turned
    /// by more than [`MAX_STEP`](crate::lm::MAX_STEP) rad, no shear or stretch changed by
    /// more than it. A longer step leaves the region where the linearisation means
    /// anything (from a distant warm start an undamped step can coil the rod into a
    /// spurious minimum): the damping is raised by the factor's inverse and the step solved
    /// again. A per-column bound clears most steps in `O(p)`; only the others are applied
    /// to the grid.
    fn step_bound(&mut self) -> f64 {
        self.basis.step_bound(&self.step, &mut self.step_strain)
    }

    /// A floor for the Marquardt scaling of columns that carry (almost) no curvature.
    fn diagonal_floor(&self) -> f64 {
        let p = self.basis.parameters();
        let max = (0..p)
            .map(|j| self.basis.0.energy.hessian[j * p + j])
            .fold(0.0, f64::max);
        (max * 1e-12).max(f64::MIN_POSITIVE)
    }
}

/// `J` and the minimised `J_H` at `coefficients` on `frame` ([`robust_value`], the marker
/// weights into `weights`), the evaluation into `ws`.
fn evaluate(
    basis: &BasisData,
    huber: Option<f64>,
    coefficients: &[f64],
    frame: &MarkerFrame,
    ws: &mut Workspace,
    weights: &mut [f64],
) -> (ObjectiveTerms, f64) {
    let terms = basis.objective.value_coefficients_prepared(
        &basis.arm,
        &basis.map,
        coefficients,
        frame,
        ws,
    );
    let value = robust_value(
        &basis.objective,
        basis.arm.length(),
        &terms,
        frame,
        ws,
        huber,
        weights,
    );
    (terms, value)
}

/// One [`BasisLm::solve`] as an [`LmProblem`]: `z` the coefficients, `H` and `g` the
/// normal equations, `D = diag H` (floored).
struct BasisProblem<'s> {
    lm: &'s mut BasisLm,
    frame: &'s MarkerFrame,
    coefficients: &'s mut [f64],
    /// The floor of `diag H` ([`BasisLm::diagonal_floor`]).
    floor: f64,
}

impl LmProblem for BasisProblem<'_> {
    fn scaled_gradient(&self) -> f64 {
        let p = self.coefficients.len();
        let (g, h) = (&self.lm.ne.gradient, &self.lm.ne.hessian);
        (0..p)
            .map(|j| g[j].abs() / h[j * p + j].max(self.floor).sqrt())
            .fold(0.0, f64::max)
    }

    /// By Cholesky.
    fn solve_damped(&mut self, lambda: f64) -> bool {
        let p = self.coefficients.len();
        let lm = &mut *self.lm;
        lm.factor.copy_from_slice(&lm.ne.hessian);
        for j in 0..p {
            lm.factor[j * p + j] += lambda * lm.ne.hessian[j * p + j].max(self.floor);
        }
        if dense::factor_in_place(&mut lm.factor, p).is_err() {
            return false;
        }
        for (s, g) in lm.step.iter_mut().zip(&lm.ne.gradient) {
            *s = -g;
        }
        dense::solve_in_place(&lm.factor, p, &mut lm.step);
        true
    }

    fn step_bound(&mut self) -> f64 {
        self.lm.step_bound()
    }

    fn evaluate_trial(&mut self) -> (ObjectiveTerms, f64) {
        let lm = &mut *self.lm;
        let basis = Arc::clone(&lm.basis.0);
        for ((t, c), s) in lm
            .trial
            .iter_mut()
            .zip(self.coefficients.iter())
            .zip(&lm.step)
        {
            *t = c + s;
        }
        evaluate(
            &basis,
            lm.options.huber,
            &lm.trial,
            self.frame,
            &mut lm.ws,
            &mut lm.trial_weights,
        )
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
        norm(&self.lm.step)
    }

    fn estimate_norm(&self) -> f64 {
        norm(self.coefficients)
    }

    fn accept(&mut self) {
        self.coefficients.copy_from_slice(&self.lm.trial);
        std::mem::swap(&mut self.lm.weights, &mut self.lm.trial_weights);
    }

    fn linearise(&mut self) {
        let lm = &mut *self.lm;
        let basis = Arc::clone(&lm.basis.0);
        basis.objective.normal_equations_prepared(
            &basis.arm,
            &basis.map,
            &basis.energy,
            self.coefficients,
            self.frame,
            lm.options.huber.map(|_| &lm.weights[..]),
            &mut lm.ws,
            &mut lm.ne,
        );
    }
}

/// `|A[·][j]|`, the norm of column `j` of a row-major `3 × p` block.
fn column_norm(block: &[f64], p: usize, j: usize) -> f64 {
    (block[j] * block[j] + block[p + j] * block[p + j] + block[2 * p + j] * block[2 * p + j]).sqrt()
}

/// `Σ_j |δ_j|·s_j`: a bound on the change a step `δ` makes, given the change `s_j` per
/// unit of each coefficient.
fn scaled_l1(step: &[f64], scale: &[f64]) -> f64 {
    step.iter().zip(scale).map(|(d, s)| d.abs() * s).sum()
}
