//! Levenberg–Marquardt on the full strain field: every free component of every grid point
//! is a variable (`N` of them: 297 for BR2, 597 for the octopus arm).
//!
//! The marker rows of the Jacobian have a closed form, the "geometric Jacobian" of a serial
//! chain ([`ChainJacobian`] of `fastrod-core`, next to the tangent sweep of the basis
//! solvers and under the same finite-difference tests). With the `m = 6·N_m` weighted
//! rows `U` (3 position rows `√(ω w_x)·J_x`, 3 rotation rows `√(2ω w_R)·J_φ` per marker)
//! and the diagonal energy Hessian `W`, the damped system `(D + UᵀU)·δ = −g`, `D = (1 + λ)·W`, is solved by Woodbury through the `m × m`
//! capacitance matrix. (The Marquardt scale here is the constant energy part of `diag H`:
//! the marker part `diag UᵀU` is large along the arm's rigid motions and, added to the
//! damping, stalls the directions only the energy constrains; measured, scaling by `W`
//! converges in 7–26 iterations from the straight rod where `diag H` took 17–44.)
//! ```text
//! δ = −(D⁻¹g − D⁻¹Uᵀ·S⁻¹·U·D⁻¹g),    S = I + U·D⁻¹·Uᵀ
//! ```
//! A step that would turn an element by more than 0.5 rad raises `λ` in proportion and is
//! solved again (a trust bound in strain units). Marker `m`'s rows vanish beyond its place
//! on the arm, so `S` costs
//! `Σ_ab min(e_a, e_b)` (about `n·m²/3`) and one iteration stays `O(n·m²)`.
//!
//! With [`LmOptions::covariance`] the solve ends with the posterior variance of every
//! variable, `diag(H⁻¹)` at the answer, by the same Woodbury identity
//! ([`FullLm::variance`]).

use std::sync::Arc;

use fastrod_core::dense::{self, axpy, dot4, norm};
use fastrod_core::objective::{ChainJacobian, StrainVariables, energy_weights};
use fastrod_core::{
    Arm, MarkerFrame, Objective, ObjectiveTerms, Strain, StrainComponent, Workspace, so3,
};

use crate::error::SolveError;
use crate::input::{
    check_fit_frame, check_frame, check_strain, diverged_at_start, hold_fixed_at_rest,
};
use crate::lm::iteration::{LmProblem, iterate};
use crate::lm::{LmOptions, LmReport, MAX_STEP, copy_strain, robust_value};

/// Levenberg–Marquardt on all free strains, with its scratch space: one per thread,
/// [`solve`](Self::solve) per frame (allocation-free).
#[derive(Clone, Debug)]
pub struct FullLm {
    arm: Arc<Arm>,
    objective: Objective,
    options: LmOptions,
    vars: StrainVariables,
    /// Energy weight and rest value per variable.
    energy: Vec<f64>,
    rest: Vec<f64>,
    ws: Workspace,
    trial: Strain,
    /// The closed-form marker Jacobian at the estimate.
    chain: ChainJacobian,
    /// `U` (rows × N), `U∘D⁻¹`, the extent of each row, the row residuals `ρ` (`Uᵀρ` is
    /// the marker part of the gradient).
    rows: Vec<f64>,
    scaled: Vec<f64>,
    extent: Vec<usize>,
    rho: Vec<f64>,
    gradient: Vec<f64>,
    column_sum: Vec<f64>,
    dinv: Vec<f64>,
    step: Vec<f64>,
    t: Vec<f64>,
    capacitance: Vec<f64>,
    z: Vec<f64>,
    weights: Vec<f64>,
    trial_weights: Vec<f64>,
    used_rows: usize,
    /// `diag(H⁻¹)` at the last answer (see [`FullLm::variance`]).
    variance: Vec<f64>,
    has_variance: bool,
}

impl FullLm {
    /// A solver for `arm` with `options` (with `covariance`, each solve ends with the
    /// posterior variances [`variance`](Self::variance): the diagonal of the `N × N`
    /// posterior covariance).
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] for settings out of range.
    pub fn new(arm: &Arm, options: LmOptions) -> Result<FullLm, SolveError> {
        options.validate()?;
        let n = arm.elements();
        let w = energy_weights(arm);
        let rest = arm.rest_strain();
        let vars = StrainVariables::new(arm);
        let energy: Vec<f64> = vars.as_slice().iter().map(|v| v.get(&w)).collect();
        let rest_values: Vec<f64> = vars.as_slice().iter().map(|v| v.get(rest)).collect();
        let big_n = vars.len();
        let m = arm.marker_count();
        let rows = 6 * m;
        Ok(FullLm {
            arm: Arc::new(arm.clone()),
            objective: Objective::new(arm),
            options,
            vars,
            energy,
            rest: rest_values,
            ws: Workspace::new(arm),
            trial: Strain::straight(n),
            chain: ChainJacobian::new(arm),
            rows: vec![0.0; rows * big_n],
            scaled: vec![0.0; rows * big_n],
            extent: vec![0; rows],
            rho: vec![0.0; rows],
            gradient: vec![0.0; big_n],
            column_sum: vec![0.0; big_n],
            dinv: vec![0.0; big_n],
            step: vec![0.0; big_n],
            t: vec![0.0; big_n],
            capacitance: vec![0.0; rows * rows],
            z: vec![0.0; rows],
            weights: vec![1.0; m],
            trial_weights: vec![1.0; m],
            used_rows: 0,
            variance: vec![0.0; big_n],
            has_variance: false,
        })
    }

    /// Number of variables `N`.
    #[must_use]
    pub fn variables(&self) -> usize {
        self.vars.len()
    }

    /// The settings.
    #[must_use]
    pub fn options(&self) -> &LmOptions {
        &self.options
    }

    /// The evaluation at the last answer (posture, marker poses).
    #[must_use]
    pub fn workspace(&self) -> &Workspace {
        &self.ws
    }

    /// The order of the variables, `(component, grid point)` each: grid point by grid
    /// point (`g = 0, 1, …, n − 1`), at each the arm's free components in
    /// [`StrainComponent::ALL`] order (`κ₁ κ₂ κ₃ ν₁ ν₂ ν₃`; the curvatures, on the `n − 1`
    /// Voronoi points, are absent at `g = n − 1`). The layout of
    /// [`jacobian_rows`](Self::jacobian_rows), [`gradient`](Self::gradient) and
    /// [`variance`](Self::variance).
    #[must_use]
    pub fn variable_order(&self) -> Vec<(StrainComponent, usize)> {
        FullLm::variable_layout(&self.arm)
    }

    /// The variables of a solver for `arm` (see [`variable_order`](Self::variable_order)),
    /// without building one: each free component at each grid point `g = 0…n−1` where it
    /// lives (curvatures on the `n − 1` Voronoi points).
    #[must_use]
    pub fn variable_layout(arm: &Arm) -> Vec<(StrainComponent, usize)> {
        StrainVariables::layout(arm)
    }

    /// The marker rows `U` of the Jacobian at the last linearisation, row-major
    /// `rows × N` (`6` rows per valid marker: `√(ω w_x)·∂x/∂z`, then `√(2ω w_R)·∂φ/∂z`),
    /// and the order of the variables ([`variable_order`](Self::variable_order)).
    #[must_use]
    pub fn jacobian_rows(&self) -> (&[f64], Vec<(StrainComponent, usize)>) {
        (
            &self.rows[..self.used_rows * self.vars.len()],
            self.variable_order(),
        )
    }

    /// The posterior variance of each variable at the last answer, `diag(H⁻¹)` of the
    /// Gauss–Newton matrix `H = W + UᵀU` of `J` (undamped; with the Huber weights of the
    /// answer), in the order of [`variable_order`](Self::variable_order), when
    /// [`LmOptions::covariance`] is set and `H` is positive definite. With `J` read as a
    /// negative log-posterior (`η/2·Φ` the measurement term, the energy the prior), this
    /// is the Laplace approximation of each strain's variance `[1/m²]` for `κ`, `[-]` for
    /// `ν`; the off-diagonal covariances (`N × N`) are not formed.
    ///
    /// By the Woodbury identity (Hager 1989, "Updating the inverse of a matrix", SIAM
    /// Review 31(2), 221–239) for `H = B + UᵀU`, `B` the energy part and
    /// `S = I + U·B⁻¹·Uᵀ = L·Lᵀ` the `m × m` capacitance matrix (`m` the marker rows):
    /// ```text
    /// H⁻¹ = B⁻¹ − B⁻¹Uᵀ·S⁻¹·U·B⁻¹
    /// (H⁻¹)_jj = e_jᵀB⁻¹e_j − (U·B⁻¹e_j)ᵀ·L⁻ᵀL⁻¹·(U·B⁻¹e_j)    (B⁻¹ symmetric)
    ///          = (B⁻¹)_jj − |X e_j|² = (B⁻¹)_jj − Σ_a X_aj²,   X = L⁻¹·U·B⁻¹  (m × N)
    /// ```
    /// For a block-diagonal `B` (one block per grid point), `(B⁻¹)_jj` is the diagonal of
    /// the inverted blocks and `U·B⁻¹` is formed block by block; here the energy of each
    /// variable is its own (`B = W` diagonal, `[W]_jj = W_j`), so
    /// ```text
    /// Var(z_j) = 1/W_j − Σ_a X_aj²,    X = L⁻¹·(U∘W⁻¹)
    /// ```
    /// `X` by forward substitution on the rows of `U·W⁻¹` (a marker's rows vanish past
    /// its place on the arm): `O(N·m²)` once per solve, after the iteration (which it
    /// leaves unchanged), at the answer's linearisation. The subtraction loses relative
    /// digits only where the markers tighten a variance far below its prior `1/W_j`
    /// (measured against a dense inverse refined in double-double: at most 4e-13 relative
    /// on BR2 and the octopus arm, 3e-9 where the posterior is 2·10⁶ times tighter).
    #[must_use]
    pub fn variance(&self) -> Option<&[f64]> {
        self.has_variance.then_some(&self.variance[..])
    }

    /// The exact gradient `∂J_H/∂z` at the last linearisation, in the order of
    /// [`jacobian_rows`](Self::jacobian_rows).
    #[must_use]
    pub fn gradient(&self) -> &[f64] {
        &self.gradient
    }

    /// The minimised objective (`J`, or `J` with the Huber weight) at `strain` on
    /// `frame`, for choosing between starts. Allocation-free.
    ///
    /// # Errors
    /// [`SolveError::Frame`] or [`SolveError::Size`].
    pub fn value_at(&mut self, frame: &MarkerFrame, strain: &Strain) -> Result<f64, SolveError> {
        let arm = Arc::clone(&self.arm);
        let arm = &*arm;
        check_strain(strain, arm.elements())?;
        check_frame(frame, arm)?;
        let (_, value) = evaluate(
            arm,
            &self.objective,
            self.options.huber,
            strain,
            frame,
            &mut self.ws,
            &mut self.trial_weights,
        );
        Ok(value)
    }

    /// Minimises `J` over every free strain from the start `strain`, overwritten with the
    /// answer (its fixed components are set to the arm's rest values).
    ///
    /// # Errors
    /// [`SolveError::Frame`], [`SolveError::NoValidMarkers`], [`SolveError::Size`] for a
    /// strain on another grid, [`SolveError::NotConverged`] when convergence is required.
    pub fn solve(
        &mut self,
        frame: &MarkerFrame,
        strain: &mut Strain,
    ) -> Result<LmReport, SolveError> {
        let arm = Arc::clone(&self.arm);
        let arm = &*arm;
        check_strain(strain, arm.elements())?;
        check_fit_frame(frame, arm)?;
        if !strain.is_finite() {
            return Err(diverged_at_start(
                "lm-full",
                f64::NAN,
                "the starting strains hold NaN or infinity; check the initial guess",
            ));
        }
        hold_fixed_at_rest(arm, strain);
        let opts = self.options;
        let obj = self.objective;
        self.has_variance = false;

        let (terms, value) = evaluate(
            arm,
            &obj,
            opts.huber,
            strain,
            frame,
            &mut self.ws,
            &mut self.weights,
        );
        if !value.is_finite() {
            return Err(diverged_at_start(
                "lm-full",
                value,
                "J is not finite at the starting strains; check the initial guess",
            ));
        }
        self.linearise(frame, strain);
        let start_objective = terms.value;
        let floor = self.energy.iter().fold(0.0_f64, |a, v| a.max(*v)) * 1e-12 + f64::MIN_POSITIVE;
        let mut run = iterate(
            &mut FullProblem {
                lm: self,
                frame,
                strain,
                floor,
            },
            &opts,
            terms,
            value,
        );
        if !run.evaluated_at_estimate {
            run.terms = obj.value(arm, strain, frame, &mut self.ws);
        }
        if opts.covariance {
            // the workspace holds the estimate's evaluation, `self.weights` its weights
            if !run.linearised_at_estimate {
                self.linearise(frame, strain);
            }
            self.has_variance = self.posterior_variance();
        }
        run.into_report(&opts, "lm-full", start_objective, || {
            (strain.clone(), Vec::new())
        })
    }

    /// The rows `U`, the exact gradient `g = W∘(z − z°) + Uᵀρ` and `diag(UᵀU)` at the
    /// evaluation in `self.ws` (which must be that of `strain`).
    fn linearise(&mut self, frame: &MarkerFrame, strain: &Strain) {
        let arm = &*self.arm;
        let big_n = self.vars.len();
        let posture = &self.ws.posture;
        self.chain.prepare(arm, strain, posture);
        let wx = self.objective.position_weight();
        let wr = self.objective.rotation_weight();
        let mut r = 0;
        for m in 0..arm.marker_count() {
            let omega = self.weights[m];
            if !frame.valid[m] || omega <= 0.0 {
                continue;
            }
            let pose = &self.ws.marker_pose[m];
            let (sx, sr) = ((omega * wx).sqrt(), (omega * 2.0 * wr).sqrt());
            let (head, tail) = self.rows.split_at_mut((r + 3) * big_n);
            let extent = self.chain.marker_rows(
                arm,
                &self.vars,
                strain,
                posture,
                pose,
                m,
                (sx, sr),
                &mut head[r * big_n..],
                &mut tail[..3 * big_n],
                big_n,
            );
            for row in 0..6 {
                let base = (r + row) * big_n;
                self.rows[base + extent..base + big_n].fill(0.0);
                self.extent[r + row] = extent;
            }
            // ρ: Uᵀρ is the marker part of ∂J_H/∂z
            let dx = pose.position - frame.position[m];
            let body = so3::vee_antisymmetric(
                &frame.lab_from_material[m].transpose_mul(&pose.lab_from_material),
            ) * wr;
            let spatial = pose.lab_from_material * body;
            for a in 0..3 {
                self.rho[r + a] = sx * dx.0[a];
                self.rho[r + 3 + a] = omega * spatial.0[a] / sr;
            }
            r += 6;
        }
        self.used_rows = r;
        // gradient and diag(UᵀU)
        for (j, var) in self.vars.as_slice().iter().enumerate() {
            self.gradient[j] = self.energy[j] * (var.get(strain) - self.rest[j]);
        }
        self.column_sum.fill(0.0);
        for row in 0..r {
            let e = self.extent[row];
            let u = &self.rows[row * big_n..row * big_n + e];
            let rho = self.rho[row];
            for ((g, c), x) in self.gradient[..e]
                .iter_mut()
                .zip(&mut self.column_sum[..e])
                .zip(u)
            {
                *g += rho * x;
                *c += x * x;
            }
        }
    }

    /// The damped Gauss–Newton step into `self.step` by Woodbury; `false` when the
    /// capacitance matrix is not positive definite (raise the damping).
    fn damped_step(&mut self, lambda: f64, floor: f64) -> bool {
        let big_n = self.vars.len();
        let r = self.used_rows;
        for j in 0..big_n {
            self.dinv[j] = 1.0 / (self.energy[j] + lambda * self.energy[j].max(floor)).max(floor);
            self.t[j] = self.dinv[j] * self.gradient[j];
        }
        for row in 0..r {
            let e = self.extent[row];
            let (u, y) = (
                &self.rows[row * big_n..row * big_n + e],
                &mut self.scaled[row * big_n..row * big_n + e],
            );
            for ((y, u), d) in y.iter_mut().zip(u).zip(&self.dinv[..e]) {
                *y = u * d;
            }
        }
        self.fill_capacitance();
        for a in 0..r {
            let e = self.extent[a];
            self.z[a] = dot4(&self.rows[a * big_n..a * big_n + e], &self.t[..e]);
        }
        let s = &mut self.capacitance[..r * r];
        if dense::factor_in_place(s, r).is_err() {
            return false;
        }
        dense::solve_in_place(s, r, &mut self.z[..r]);
        // δ = −(t − D⁻¹ Uᵀ z)
        self.step.fill(0.0);
        for row in 0..r {
            let e = self.extent[row];
            axpy(
                &mut self.step[..e],
                self.z[row],
                &self.rows[row * big_n..row * big_n + e],
            );
        }
        for j in 0..big_n {
            self.step[j] = -(self.t[j] - self.dinv[j] * self.step[j]);
        }
        self.step.iter().all(|v| v.is_finite())
    }

    /// `S = I + U·D⁻¹·Uᵀ` into `self.capacitance` (`r × r`) from `U∘D⁻¹` in
    /// `self.scaled` (rows of a marker vanish past its extent).
    fn fill_capacitance(&mut self) {
        let big_n = self.vars.len();
        let r = self.used_rows;
        for a in 0..r {
            for b in a..r {
                let e = self.extent[a].min(self.extent[b]);
                let s = dot4(
                    &self.scaled[a * big_n..a * big_n + e],
                    &self.rows[b * big_n..b * big_n + e],
                );
                let v = s + if a == b { 1.0 } else { 0.0 };
                self.capacitance[a * r + b] = v;
                self.capacitance[b * r + a] = v;
            }
        }
    }

    /// `diag(H⁻¹)` at the current linearisation into `self.variance` (the equation at
    /// [`FullLm::variance`]); `false` when `H` is not positive definite (an energy
    /// weight not positive, `S` not factorable, a variance not positive and finite).
    /// Uses `self.dinv`, `self.scaled` and `self.capacitance` as scratch.
    fn posterior_variance(&mut self) -> bool {
        let big_n = self.vars.len();
        let r = self.used_rows;
        for (d, w) in self.dinv.iter_mut().zip(&self.energy) {
            if !(*w > 0.0 && w.is_finite()) {
                return false;
            }
            *d = 1.0 / w;
        }
        // Y = U·B⁻¹ (row a vanishes past its extent e_a)
        for row in 0..r {
            let e = self.extent[row];
            let (u, y) = (
                &self.rows[row * big_n..row * big_n + e],
                &mut self.scaled[row * big_n..row * big_n + e],
            );
            for ((y, u), d) in y.iter_mut().zip(u).zip(&self.dinv[..e]) {
                *y = u * d;
            }
        }
        self.fill_capacitance();
        let s = &mut self.capacitance[..r * r];
        if dense::factor_in_place(s, r).is_err() {
            return false;
        }
        // X = L⁻¹·Y in place, row by row: X_a = (Y_a − Σ_{b<a} L_ab·X_b)/L_aa; X_a spans
        // the longest extent of the rows up to a
        let mut span = 0;
        for a in 0..r {
            let e_a = self.extent[a];
            // Y_a is only written up to e_a: clear the rest of the span
            span = span.max(e_a);
            self.scaled[a * big_n + e_a..a * big_n + span].fill(0.0);
            let (done, rest) = self.scaled.split_at_mut(a * big_n);
            let x_a = &mut rest[..span];
            let mut reach = 0;
            for b in 0..a {
                reach = reach.max(self.extent[b]);
                axpy(
                    &mut x_a[..reach],
                    -s[a * r + b],
                    &done[b * big_n..b * big_n + reach],
                );
            }
            let inv = 1.0 / s[a * r + a];
            for x in x_a.iter_mut() {
                *x *= inv;
            }
        }
        // Var(z_j) = 1/W_j − Σ_a X_aj²
        self.variance.copy_from_slice(&self.dinv);
        let mut span = 0;
        for a in 0..r {
            span = span.max(self.extent[a]);
            for (v, x) in self.variance[..span]
                .iter_mut()
                .zip(&self.scaled[a * big_n..a * big_n + span])
            {
                *v -= x * x;
            }
        }
        self.variance.iter().all(|v| *v > 0.0 && v.is_finite())
    }

    /// The factor (`≤ 1`) that brings the step within the trust bound: no element turned
    /// by more than [`MAX_STEP`] rad (`D0_i·|δκ_i|`), no shear or stretch changed by more
    /// than [`MAX_STEP`]. A longer step leaves the region where the linearisation means
    /// anything (from a poor start, undamped steps can coil the rod into a spurious
    /// minimum): the damping is raised by the factor's inverse and the step solved again.
    fn step_bound(&self) -> f64 {
        let d0 = self.arm.rest_voronoi_lengths();
        let mut largest = 0.0_f64;
        let mut angle = [0.0_f64; 3];
        let mut grid = usize::MAX;
        for (v, d) in self.vars.as_slice().iter().zip(&self.step) {
            if v.nu {
                largest = largest.max(d.abs());
                continue;
            }
            if v.grid != grid {
                grid = v.grid;
                angle = [0.0; 3];
            }
            angle[v.axis] = d * d0[v.grid];
            largest = largest
                .max((angle[0] * angle[0] + angle[1] * angle[1] + angle[2] * angle[2]).sqrt());
        }
        (MAX_STEP / largest).min(1.0)
    }

    /// `−gᵀδ − ½(δᵀWδ + |Uδ|²)`.
    fn predicted_decrease(&self) -> f64 {
        let big_n = self.vars.len();
        let mut quad = 0.0;
        let mut lin = 0.0;
        for j in 0..big_n {
            lin += self.gradient[j] * self.step[j];
            quad += self.energy[j] * self.step[j] * self.step[j];
        }
        for row in 0..self.used_rows {
            let e = self.extent[row];
            let ud = dot4(&self.rows[row * big_n..row * big_n + e], &self.step[..e]);
            quad += ud * ud;
        }
        -lin - 0.5 * quad
    }
}

/// `J` and the minimised `J_H` at `strain` on `frame` ([`robust_value`], the marker
/// weights into `weights`), the evaluation into `ws`.
fn evaluate(
    arm: &Arm,
    objective: &Objective,
    huber: Option<f64>,
    strain: &Strain,
    frame: &MarkerFrame,
    ws: &mut Workspace,
    weights: &mut [f64],
) -> (ObjectiveTerms, f64) {
    let terms = objective.value(arm, strain, frame, ws);
    let value = robust_value(objective, arm.length(), &terms, frame, ws, huber, weights);
    (terms, value)
}

/// One [`FullLm::solve`] as an [`LmProblem`]: `z` the free strains, `H = W + UᵀU`,
/// `D = W` (floored).
struct FullProblem<'s> {
    lm: &'s mut FullLm,
    frame: &'s MarkerFrame,
    strain: &'s mut Strain,
    /// The floor of the energy weights in `D`.
    floor: f64,
}

impl LmProblem for FullProblem<'_> {
    /// `max_j |g_j|/√(W_j + diag(UᵀU)_j)` (here the full `diag H`).
    fn scaled_gradient(&self) -> f64 {
        let lm = &*self.lm;
        (0..lm.vars.len())
            .map(|j| {
                lm.gradient[j].abs() / (lm.energy[j] + lm.column_sum[j]).max(self.floor).sqrt()
            })
            .fold(0.0, f64::max)
    }

    /// By Woodbury ([`FullLm::damped_step`]).
    fn solve_damped(&mut self, lambda: f64) -> bool {
        self.lm.damped_step(lambda, self.floor)
    }

    fn step_bound(&mut self) -> f64 {
        self.lm.step_bound()
    }

    fn evaluate_trial(&mut self) -> (ObjectiveTerms, f64) {
        let lm = &mut *self.lm;
        copy_strain(&mut lm.trial, self.strain);
        for (v, d) in lm.vars.as_slice().iter().zip(&lm.step) {
            *v.get_mut(&mut lm.trial) += d;
        }
        evaluate(
            &lm.arm,
            &lm.objective,
            lm.options.huber,
            &lm.trial,
            self.frame,
            &mut lm.ws,
            &mut lm.trial_weights,
        )
    }

    fn predicted_decrease(&mut self) -> f64 {
        self.lm.predicted_decrease()
    }

    fn step_norm(&self) -> f64 {
        norm(&self.lm.step)
    }

    fn estimate_norm(&self) -> f64 {
        self.lm
            .vars
            .as_slice()
            .iter()
            .map(|v| v.get(self.strain).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    fn accept(&mut self) {
        copy_strain(self.strain, &self.lm.trial);
        std::mem::swap(&mut self.lm.weights, &mut self.lm.trial_weights);
    }

    fn linearise(&mut self) {
        self.lm.linearise(self.frame, self.strain);
    }
}
