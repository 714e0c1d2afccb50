//! The forward–backward (FB) baseline of the prior work (Kim et al., ICRA 2022, "A
//! physics-informed, vision-based method to reconstruct all deformation modes in slender
//! bodies"; public code `GazzolaLab/BR2-vision-based-smoothing`,
//! `br2_vision/algorithms/smoothing_algorithm.py`), on the same `J` as every other solver.
//!
//! The decision variable is the strain rate `u = dε/ds` along the arm, with the base
//! strain `ε_0` held at its starting value:
//! ```text
//! ε_{i+1} = ε_i + h_i·u_i        (h_i: spacing of the grid points of the component)
//! ```
//! Each iteration integrates the posture forward, sweeps the costates backward from the
//! free tip with their jumps at the markers (the internal force and couple: the exact
//! adjoint of [`Objective::value_and_gradient`], `reference/adjoint/README.md` §2), and
//! takes a fixed gradient step on `u` through the chain rule of the strain-rate variables
//! (a reverse cumulative sum):
//! ```text
//! ∂J/∂u_j = h_j·Σ_{i>j} ∂J/∂ε_i,     u_j ← u_j − α_c·∂J/∂u_j
//! ```
//! It stops when the relative change of `J` between iterations falls below `1e-5` (the
//! prior work's rule) or at an iteration cap.
//!
//! # The step size
//! The prior work's step is a raw number (`1e-6`, which diverged on a 0.16 m rod, and
//! `1e-7`, which worked: `reference/adjoint/README.md` §6): its stable range depends on the
//! rod's stiffness, length and `η`. Here the step is normalised per strain component `c`:
//! ```text
//! α_c = step / (B·T_c),   T_c ≥ tr H_cc
//! ```
//! with `B` the number of variable blocks (the rates of each free component, plus each
//! component's base strain when it is free) and `T_c` a posture-independent bound on the
//! trace of the Gauss–Newton Hessian of `J` in the block (energy rows exactly; marker rows
//! bounded with lever arms by arc lengths and `‖Jr‖ ≤ 1`). For the scaled iteration
//! matrix, `λ_max(D·H) ≤ tr(D^½·H·D^½) ≤ Σ_c α_c·T_c = step`, so any `step < 2` is stable
//! for the Gauss–Newton part of the curvature on every arm; the default `1` leaves a
//! factor 2 for the residual curvature of large misfits. Measured from the straight rod on
//! noisy frames of both presets: `4` still converges, `8` diverges (the trace bound is
//! about 3–4× the largest eigenvalue); a divergence is caught (`J` rises above its start,
//! which a stable gradient step never does, or turns NaN) and reported with the advice to
//! lower the step.

use std::sync::Arc;

use fastrod_core::arm::OrientationSource;
use fastrod_core::objective::energy_weights;
use fastrod_core::{
    Arm, MarkerFrame, Objective, ObjectiveTerms, Strain, StrainComponent, Workspace,
};

use crate::error::{SolveError, check_option};
use crate::input::{check_fit_frame, check_strain, diverged_at_start, hold_fixed_at_rest};

/// The names of [`FbOptions`]' settings in error messages.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FbNames {
    pub step: &'static str,
    pub tolerance: &'static str,
    pub max_iterations: &'static str,
}

/// [`FbNames`] under a prefix: `fb_names!("ReconstructorOptions::fb.")`.
macro_rules! fb_names {
    ($prefix:literal) => {
        $crate::fb::FbNames {
            step: concat!($prefix, "step"),
            tolerance: concat!($prefix, "tolerance"),
            max_iterations: concat!($prefix, "max_iterations"),
        }
    };
}
pub(crate) use fb_names;

/// Settings of the FB baseline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FbOptions {
    /// Normalised gradient step (`α_c = step/(B·T_c)` per strain component): guaranteed stable below
    /// `2`, measured stable up to `4` on both presets and divergent at `8`
    /// (`--fb-step`; default `1`).
    pub step: f64,
    /// Stop when `|J_k − J_{k−1}|/J_k` falls below this (`--fb-tolerance`; default `1e-5`,
    /// the prior work's).
    pub tolerance: f64,
    /// Iteration cap (`--fb-iterations`; default `100 000`).
    pub max_iterations: u32,
    /// Hold the base strain `ε_0` at its starting value, as the prior work does
    /// (`true`), or make it a variable too (`false`: then FB minimises `J` over the same
    /// set as `lm-full`) (`--fb-free-base` sets `false`; default `true`).
    pub fixed_base: bool,
    /// Return [`SolveError::NotConverged`] when the cap stops it (default `false`).
    pub require_convergence: bool,
}

impl Default for FbOptions {
    fn default() -> FbOptions {
        FbOptions {
            step: 1.0,
            tolerance: 1e-5,
            max_iterations: 100_000,
            fixed_base: true,
            require_convergence: false,
        }
    }
}

impl FbOptions {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] naming the setting (`FbOptions::step`, …).
    pub fn validate(&self) -> Result<(), SolveError> {
        self.validate_named(&fb_names!("FbOptions::"))
    }

    /// [`validate`](Self::validate) with the settings named as `names` says.
    pub(crate) fn validate_named(&self, names: &FbNames) -> Result<(), SolveError> {
        check_option(
            self.step.is_finite() && self.step > 0.0,
            names.step,
            self.step,
            "a positive normalised step: guaranteed stable below 2 (default 1)",
        )?;
        check_option(
            self.tolerance.is_finite() && self.tolerance >= 0.0 && self.tolerance < 1.0,
            names.tolerance,
            self.tolerance,
            "a relative change in [0, 1), e.g. 1e-5",
        )?;
        check_option(
            self.max_iterations >= 1,
            names.max_iterations,
            self.max_iterations,
            "at least 1",
        )
    }
}

/// What an FB solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FbReport {
    /// `J` and its parts at the answer.
    pub terms: ObjectiveTerms,
    /// Iterations (forward pass, backward sweep, step).
    pub iterations: u32,
    /// Whether the relative-change rule stopped it (not the cap).
    pub converged: bool,
}

/// The FB baseline with its scratch space: one per thread, [`solve`](Self::solve) per
/// frame (allocation-free).
#[derive(Clone, Debug)]
pub struct ForwardBackward {
    arm: Arc<Arm>,
    objective: Objective,
    options: FbOptions,
    /// `α_c` of the rates per component (0 for fixed ones).
    step: [f64; 6],
    /// `α_c` of the base strain per component (0 when the base is fixed).
    base_step: [f64; 6],
    /// Grid spacings `h_i` per component kind: κ (n − 2), ν (n − 1).
    spacing_kappa: Vec<f64>,
    spacing_nu: Vec<f64>,
    ws: Workspace,
    gradient: Strain,
    suffix: Vec<f64>,
}

impl ForwardBackward {
    /// The baseline on `arm`; computes the step normalisation `T_c`.
    ///
    /// # Errors
    /// [`SolveError::InvalidOption`] for settings out of range.
    pub fn new(arm: &Arm, options: FbOptions) -> Result<ForwardBackward, SolveError> {
        options.validate()?;
        let n = arm.elements();
        let l0 = arm.rest_lengths();
        let spacing_kappa: Vec<f64> = (0..n.saturating_sub(2)).map(|i| l0[i + 1]).collect();
        let spacing_nu: Vec<f64> = arm.rest_voronoi_lengths().to_vec();
        let objective = Objective::new(arm);
        let free = arm.free_strains();
        // one block per component's rates, and one per component's base strain when free
        let blocks = (free.count() * if options.fixed_base { 1 } else { 2 }) as f64;
        let mut step = [0.0; 6];
        let mut base_step = [0.0; 6];
        for c in free.components() {
            let (rates, base) = trace_bounds(arm, &objective, c);
            step[c.index()] = options.step / (blocks * rates);
            if !options.fixed_base {
                base_step[c.index()] = options.step / (blocks * base);
            }
        }
        Ok(ForwardBackward {
            arm: Arc::new(arm.clone()),
            objective,
            options,
            step,
            base_step,
            spacing_kappa,
            spacing_nu,
            ws: Workspace::new(arm),
            gradient: Strain::zeros(n),
            suffix: vec![0.0; n + 1],
        })
    }

    /// The settings.
    #[must_use]
    pub fn options(&self) -> &FbOptions {
        &self.options
    }

    /// The step `α_c` of component `c` (`0` for fixed components).
    #[must_use]
    pub fn component_step(&self, c: StrainComponent) -> f64 {
        self.step[c.index()]
    }

    /// The evaluation at the last answer (posture, marker poses).
    #[must_use]
    pub fn workspace(&self) -> &Workspace {
        &self.ws
    }

    /// Runs FB from the start `strain` (cold: the rest strain; warm: the previous frame),
    /// overwritten with the answer; components the arm holds fixed are set to rest.
    ///
    /// # Errors
    /// [`SolveError::Frame`], [`SolveError::NoValidMarkers`], [`SolveError::Size`],
    /// [`SolveError::Diverged`] when `J` rises above its starting value or turns NaN
    /// (lower [`FbOptions::step`]), and [`SolveError::NotConverged`] when convergence is required.
    pub fn solve(
        &mut self,
        frame: &MarkerFrame,
        strain: &mut Strain,
    ) -> Result<FbReport, SolveError> {
        let arm = Arc::clone(&self.arm);
        let arm = &*arm;
        check_strain(strain, arm.elements())?;
        check_fit_frame(frame, arm)?;
        hold_fixed_at_rest(arm, strain);
        let opts = self.options;
        let mut terms =
            self.objective
                .value_and_gradient(arm, strain, frame, &mut self.ws, &mut self.gradient);
        let start = terms.value;
        if !start.is_finite() {
            return Err(diverged_at_start(
                "fb",
                start,
                "J is not finite at the starting strains; check the start",
            ));
        }
        let mut previous = start;
        let mut iterations = 0;
        let mut converged = false;
        while iterations < opts.max_iterations {
            self.step_rates(strain);
            terms = self.objective.value_and_gradient(
                arm,
                strain,
                frame,
                &mut self.ws,
                &mut self.gradient,
            );
            iterations += 1;
            let j = terms.value;
            // with a stable step every iteration lowers J (the descent lemma): rising above
            // the start means the step is too large for this problem
            if !j.is_finite() || j > start * (1.0 + 1e-6) {
                return Err(SolveError::Diverged {
                    solver: "fb",
                    iteration: iterations,
                    objective: j,
                    start,
                    advice: "lower the step (`FbOptions::step`; stable below 2)",
                });
            }
            if (previous - j).abs() < opts.tolerance * j {
                converged = true;
                break;
            }
            previous = j;
        }
        if opts.require_convergence && !converged {
            return Err(SolveError::NotConverged {
                solver: "fb",
                iterations,
                objective: terms.value,
                best: Box::new(strain.clone()),
                coefficients: Vec::new(),
            });
        }
        Ok(FbReport {
            terms,
            iterations,
            converged,
        })
    }

    /// One gradient step on the rates (and the base strain when free), applied to the
    /// strains through `ε_i = ε_0 + Σ_{j<i} h_j·u_j`.
    fn step_rates(&mut self, strain: &mut Strain) {
        for c in self.arm.free_strains().components() {
            let alpha = self.step[c.index()];
            let alpha_base = self.base_step[c.index()];
            let (values, grads, spacing) = if c.is_curvature() {
                (&mut strain.kappa, &self.gradient.kappa, &self.spacing_kappa)
            } else {
                (&mut strain.nu, &self.gradient.nu, &self.spacing_nu)
            };
            let a = c.axis();
            let len = values.len();
            // S_i = Σ_{i' ≥ i} ∂J/∂ε_i'
            self.suffix[len] = 0.0;
            for i in (0..len).rev() {
                self.suffix[i] = self.suffix[i + 1] + grads[i].0[a];
            }
            // Δε_0 = −α·S_0 (free base), Δu_j = −α·h_j·S_{j+1},  Δε_i = Δε_0 + Σ_{j<i} h_j Δu_j
            let mut shift = -alpha_base * self.suffix[0];
            values[0].0[a] += shift;
            for i in 1..len {
                let h = spacing[i - 1];
                shift += h * (-alpha * h * self.suffix[i]);
                values[i].0[a] += shift;
            }
        }
    }
}

/// Posture-independent upper bounds on the traces of the Gauss–Newton Hessian of `J` in
/// the rate variables of component `c`, and in its base strain:
/// ```text
/// T_c = Σ_v [ Σ_i w_i (∂ε_i/∂v)² + Σ_m ( w_x (Σ_i |∂ε_i/∂v|·b^x_mi)² + 2w_R (Σ_i |∂ε_i/∂v|·b^R_mi)² ) ]
/// ```
/// with `b^x_mi ≥ |∂x(s_m)/∂ε_i|` (lever arm `D0_i·(s_m − s_{i+1})` for a curvature,
/// `l0_i` for a shear or stretch) and `b^R_mi ≥ |∂φ(s_m)/∂ε_i|` (`D0_i`, or `h` on the
/// marker's own span).
fn trace_bounds(arm: &Arm, objective: &Objective, c: StrainComponent) -> (f64, f64) {
    let n = arm.elements();
    let l0 = arm.rest_lengths();
    let d0 = arm.rest_voronoi_lengths();
    let s_node = arm.node_arc_lengths();
    let w_all = energy_weights(arm);
    let len = c.grid_len(n);
    let w: Vec<f64> = (0..len).map(|i| w_all.get(c, i)).collect();
    let spacing: Vec<f64> = if c.is_curvature() {
        (0..len.saturating_sub(1)).map(|i| l0[i + 1]).collect()
    } else {
        d0.to_vec()
    };
    let (wx, wr) = (objective.position_weight(), objective.rotation_weight());
    // per marker: suffix sums of the position and rotation bounds
    let markers = arm.markers();
    let mut sx = vec![vec![0.0; len + 1]; markers.len()];
    let mut sr = vec![vec![0.0; len + 1]; markers.len()];
    for (m, loc) in markers.iter().enumerate() {
        for i in (0..len).rev() {
            let (bx, br) = if c.is_curvature() {
                let bx = if i < loc.element {
                    d0[i] * (loc.arc_length - s_node[i + 1])
                } else {
                    0.0
                };
                let br = match loc.orientation {
                    OrientationSource::Base => 0.0,
                    OrientationSource::Tip => d0[i],
                    OrientationSource::Between { voronoi, h } => {
                        if i < voronoi {
                            d0[i]
                        } else if i == voronoi {
                            h
                        } else {
                            0.0
                        }
                    }
                };
                (bx, br)
            } else {
                let bx = if i < loc.element {
                    l0[i]
                } else if i == loc.element {
                    loc.offset
                } else {
                    0.0
                };
                (bx, 0.0)
            };
            sx[m][i] = sx[m][i + 1] + bx;
            sr[m][i] = sr[m][i + 1] + br;
        }
    }
    let mut w_suffix = vec![0.0; len + 1];
    for i in (0..len).rev() {
        w_suffix[i] = w_suffix[i + 1] + w[i];
    }
    let column = |from: usize, h: f64| {
        let mut v = w_suffix[from] * h * h;
        for m in 0..markers.len() {
            v += wx * (h * sx[m][from]).powi(2) + 2.0 * wr * (h * sr[m][from]).powi(2);
        }
        v
    };
    let rates: f64 = spacing
        .iter()
        .enumerate()
        .map(|(j, h)| column(j + 1, *h))
        .sum();
    (rates, column(0, 1.0))
}
