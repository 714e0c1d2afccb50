//! COOMM's energy-shaping controller (`tixianw/COOMM`,
//! `coomm/algorithms/forward_backward_muscle.py`, `examples/icra_data_collect/run_simulation.py`;
//! Chang, Shih, Gazzola et al., "Energy shaping control of a muscular octopus arm moving in
//! three dimensions", Proc. R. Soc. A 2023; `models.md` §2.3): the static muscle activations
//! that bring the arm's tip to a target position and frame, by a forward–backward sweep on a
//! static rod.

mod static_rod;

pub use static_rod::StaticRod;

use fastrod_core::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use crate::actuators::{MuscleGeometry, MuscleGroup};
use crate::rod::Rod;
use crate::rotations::Fidelity;

/// The details of COOMM's code that differ from the equations of the method but decide its
/// iteration count (`models.md` §2.3). All on reproduces COOMM (the default); all off is
/// the method as written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoommQuirks {
    /// The costate's step length uses `l0_k |σ_k + 2 e3|` instead of `l0_k |σ_k + e3|`
    /// (`costate_backward_evolution` converts σ to ν twice).
    pub costate_double_e3: bool,
    /// The target activation weighs the couple by `(B/e_v)⁻¹` where the equilibrium uses
    /// `(B/e_v³)⁻¹` (`calculate_target_activation`).
    pub target_voronoi_dilatation_power_one: bool,
    /// The target frame's rows `D₁ = b × t`, `D₀ = D₁ × t`, `D₂ = D₀ × D₁` are not normalised
    /// (`run_simulation.get_algo`).
    pub unnormalised_target_frame: bool,
}

impl CoommQuirks {
    /// Every quirk on: COOMM's iterations.
    pub const COOMM: CoommQuirks = CoommQuirks {
        costate_double_e3: true,
        target_voronoi_dilatation_power_one: true,
        unnormalised_target_frame: true,
    };
    /// Every quirk off: the method as written.
    pub const NONE: CoommQuirks = CoommQuirks {
        costate_double_e3: false,
        target_voronoi_dilatation_power_one: false,
        unnormalised_target_frame: false,
    };
}

impl Default for CoommQuirks {
    fn default() -> Self {
        CoommQuirks::COOMM
    }
}

/// Settings of the controller (COOMM's `algo_config` and `PointTarget` of
/// `run_simulation.py` by default).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerOptions {
    /// Step size `η` of the activation update. (default: `1e-8`)
    pub stepsize: f64,
    /// Stop when `mean_g(Σ_k (a_k − a_prev,k)²/n)` falls below this. (default: `1e-12`)
    pub activation_diff_tolerance: f64,
    /// Largest number of iterations. (default: `100_000`)
    pub max_iterations: usize,
    /// Weight of the tip-position cost [1/m²]. (default: `1e6`)
    pub position_weight: f64,
    /// Weight of the tip-frame cost. (default: `1e3`)
    pub director_weight: f64,
    /// COOMM's quirks. (default: all on, [`CoommQuirks::COOMM`])
    pub quirks: CoommQuirks,
    /// Arithmetic of the pose integration's rotations. (default: [`Fidelity::Fast`]: series
    /// for the small angles `κ l0`, round-off apart from libm)
    #[serde(skip)]
    pub fidelity: Fidelity,
}

impl Default for ControllerOptions {
    fn default() -> Self {
        ControllerOptions {
            stepsize: 1e-8,
            activation_diff_tolerance: 1e-12,
            max_iterations: 100_000,
            position_weight: 1e6,
            director_weight: 1e3,
            quirks: CoommQuirks::COOMM,
            fidelity: Fidelity::Fast,
        }
    }
}

/// A target of the controller: a position and a frame for the tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetPose {
    /// Target position `x*` \[m\].
    pub position: Vec3,
    /// Target frame `Q*` (row form, like the rod's directors).
    pub frame: Mat3,
}

impl TargetPose {
    /// COOMM's target frame for a target position (`run_simulation.get_algo`): with
    /// `b = unit(x* − x_base)` and `t = unit(x* − x_tip)` (base and tip of the rest arm),
    /// the rows
    /// ```text
    /// D₁ = b × t,   D₀ = D₁ × t,   D₂ = D₀ × D₁
    /// ```
    /// (not normalised, as in COOMM, when `unnormalised`; else `D₁` is normalised first,
    /// which makes the frame orthonormal). `None` if the target lies on the rest arm's axis
    /// (then `b × t = 0`) or is not finite.
    #[must_use]
    pub fn coomm(position: Vec3, base: Vec3, tip: Vec3, unnormalised: bool) -> Option<TargetPose> {
        if !position.is_finite() {
            return None;
        }
        let (bd, td) = (position - base, position - tip);
        if bd.norm() == 0.0 || td.norm() == 0.0 {
            return None;
        }
        let b = bd * (1.0 / bd.norm());
        let t = td * (1.0 / td.norm());
        let mut d1 = b.cross(t);
        if d1.norm() < 1e-9 {
            return None;
        }
        if !unnormalised {
            d1 = d1 * (1.0 / d1.norm());
        }
        let d0 = d1.cross(t);
        let d2 = d0.cross(d1);
        Some(TargetPose {
            position,
            frame: Mat3::from_rows(d0, d1, d2),
        })
    }
}

/// What the controller found.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerResult {
    /// Activations per group (in the groups' order) and element, in [0, 1].
    pub activations: Vec<Vec<f64>>,
    /// Iterations run.
    pub iterations: usize,
    /// Whether the activation change fell below the tolerance (else the iteration limit
    /// stopped it).
    pub converged: bool,
    /// The last activation change `mean_g(Σ_k (Δa_k)²/n)`.
    pub activation_change: f64,
    /// Tip (last node) of the static rod at the final activations \[m\].
    pub static_tip: Vec3,
    /// Node positions of the static rod \[m\].
    pub static_position: Vec<Vec3>,
}

/// COOMM's `ForwardBackwardMuscle` on a copy of the arm's rest state. Each
/// [`iterate`](EnergyShapingController::iterate) (allocation-free):
/// ```text
/// 1. loads (f, C) of all muscles at the current activations, on the current pose
/// 2. equilibrium:  κ = −(B/e_v³)⁻¹ C,  σ = −(S/e)⁻¹ f     (e, e_v of the current pose)
/// 3. forward:      the pose of (σ, κ) from the base, its lengths, radius, e, e_v
/// 4. tip gradients g_x = w_x (½(x_n + x_{n−1}) − x*),  g_Q = w_Q Q_tipᵀ v,
///                  v = (S₁₂, −S₀₂, S₀₁),  S = Q_tip Q*ᵀ − Q* Q_tipᵀ
/// 5. backward:     n̄ = −g_x on every element (lab),  n̄_mat,k = Q_k n̄
///                  m̄_{n−1} = −g_Q,  m̄_k = m̄_{k+1} + ½[(Q_kᵀν_k + Q_{k+1}ᵀν_{k+1}) × n̄]·½(l0_k ẽ_k + l0_{k+1} ẽ_{k+1})
///                  C̄_i = ½(Q_i m̄_i + Q_{i+1} m̄_{i+1})
///                  (ẽ = |σ + 2e3| with COOMM's quirk, else |σ + e3|)
/// 6. per group g with unit-activation loads (f_g, C_g) on the new pose:
///                  p_k = n̄_mat,k·(S/e)⁻¹ f_g,k,   q_{i+1} = C̄_i·(B/e_v^p)⁻¹ C_g,i
///                  (p = 1 with COOMM's quirk, else 3), q_0 = 2q_1 − q_2, q_n = 2q_{n−1} − q_{n−2}
///                  â_k = −p_k − ½(q_k + q_{k+1})
/// 7. a ← clip((1 − η) a + η â, 0, 1);  done when mean_g(Σ_k (Δa_k)²/n) < tolerance
/// ```
/// The unit-activation loads of step 6 are those step 1 of the next iteration needs (the
/// loads are linear in the activations), so the muscles are evaluated once per iteration.
#[derive(Clone, Debug)]
pub struct EnergyShapingController {
    rod: StaticRod,
    groups: Vec<MuscleGroup>,
    target: TargetPose,
    options: ControllerOptions,
    activations: Vec<Vec<f64>>,
    /// Unit-activation force `f_g,k` and couple density `c_g,k` per group, on the current
    /// pose.
    unit_force: Vec<Vec<Vec3>>,
    unit_couple: Vec<Vec<Vec3>>,
    /// Costate: material-frame force per element, Voronoi couple.
    costate_force: Vec<Vec3>,
    costate_couple: Vec<Vec3>,
    /// Scratch: lab-frame couple derivative per element, lab couple per element,
    /// couple inner products (n + 1).
    scratch_derivative: Vec<Vec3>,
    scratch_couple_lab: Vec<Vec3>,
    scratch_q: Vec<f64>,
    iterations: usize,
    last_change: f64,
}

impl EnergyShapingController {
    /// A controller for the arm `rod` (in its rest state) with muscle `groups` (with their
    /// rest lengths), towards `target`; activations start at 0, as COOMM's.
    ///
    /// # Panics
    /// If the rod has fewer than 3 elements or a group does not fit the rod.
    #[must_use]
    pub fn new(
        rod: &Rod,
        groups: &[MuscleGroup],
        target: TargetPose,
        options: ControllerOptions,
    ) -> EnergyShapingController {
        let n = rod.elements();
        assert!(n >= 3, "the controller needs at least 3 elements");
        let g = groups.len();
        let mut c = EnergyShapingController {
            rod: StaticRod::of_rod(rod),
            groups: groups.to_vec(),
            target,
            options,
            activations: vec![vec![0.0; n]; g],
            unit_force: vec![vec![Vec3::ZERO; n]; g],
            unit_couple: vec![vec![Vec3::ZERO; n]; g],
            costate_force: vec![Vec3::ZERO; n],
            costate_couple: vec![Vec3::ZERO; n - 1],
            scratch_derivative: vec![Vec3::ZERO; n],
            scratch_couple_lab: vec![Vec3::ZERO; n],
            scratch_q: vec![0.0; n + 1],
            iterations: 0,
            last_change: f64::INFINITY,
        };
        c.unit_loads();
        c
    }

    /// The current activations per group and element.
    #[must_use]
    pub fn activations(&self) -> &[Vec<f64>] {
        &self.activations
    }

    /// The static rod in its current pose.
    #[must_use]
    pub fn static_rod(&self) -> &StaticRod {
        &self.rod
    }

    /// Iterations so far.
    #[must_use]
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The unit-activation loads of every group on the current pose.
    fn unit_loads(&mut self) {
        let geo: MuscleGeometry<'_> = self.rod.muscle_geometry();
        for (g, group) in self.groups.iter().enumerate() {
            let (uf, uc) = (&mut self.unit_force[g], &mut self.unit_couple[g]);
            uf.fill(Vec3::ZERO);
            uc.fill(Vec3::ZERO);
            for m in &group.muscles {
                m.for_each_load(
                    &geo,
                    |_| 1.0,
                    |k, f, c| {
                        uf[k] += f;
                        uc[k] += c;
                    },
                );
            }
        }
    }

    /// One iteration (see the type's documentation); returns whether it converged.
    pub fn iterate(&mut self) -> bool {
        let n = self.rod.elements();
        let opts = self.options;
        let q = opts.quirks;
        // 1–2. equilibrium strains of the current activations (e, e_v of the current pose)
        {
            let rod = &mut self.rod;
            for k in 0..n {
                let mut f = Vec3::ZERO;
                for (a, uf) in self.activations.iter().zip(&self.unit_force) {
                    f += uf[k] * a[k];
                }
                let (s, e) = (rod.shear[k], rod.dilatation[k]);
                rod.sigma[k] = Vec3::new(
                    -(f[0] / (s[0] / e)),
                    -(f[1] / (s[1] / e)),
                    -(f[2] / (s[2] / e)),
                );
            }
            for i in 0..n - 1 {
                let mut c = Vec3::ZERO;
                for (a, uc) in self.activations.iter().zip(&self.unit_couple) {
                    c += (uc[i] * a[i] + uc[i + 1] * a[i + 1]) * 0.5;
                }
                let (b, ev) = (rod.bend[i], rod.voronoi_dilatation[i]);
                let ev3 = ev * ev * ev;
                rod.kappa[i] = Vec3::new(
                    -(c[0] / (b[0] / ev3)),
                    -(c[1] / (b[1] / ev3)),
                    -(c[2] / (b[2] / ev3)),
                );
            }
        }
        // 3. forward
        self.rod.integrate_pose(opts.fidelity);
        // 4. terminal cost gradients
        let rod = &self.rod;
        let tip_mean = (rod.position[n] + rod.position[n - 1]) * 0.5;
        let g_x = (tip_mean - self.target.position) * opts.position_weight;
        let q_tip = rod.material_from_lab[n - 1];
        let qs = self.target.frame;
        let skew = q_tip * qs.transpose() - qs * q_tip.transpose();
        let v = Vec3::new(skew.0[1][2], -skew.0[0][2], skew.0[0][1]);
        let g_q = q_tip.transpose_mul_vec(v) * opts.director_weight;
        // 5. costate
        let n_lab = -g_x;
        for k in 0..n {
            self.costate_force[k] = rod.material_from_lab[k] * n_lab;
            let s = rod.sigma[k];
            let nu_lab =
                rod.material_from_lab[k].transpose_mul_vec(Vec3::new(s[0], s[1], s[2] + 1.0));
            self.scratch_derivative[k] = -nu_lab.cross(n_lab);
        }
        let step_dilatation = |k: usize| {
            let s = rod.sigma[k];
            let extra = if q.costate_double_e3 { 2.0 } else { 1.0 };
            (s[0] * s[0] + s[1] * s[1] + (s[2] + extra) * (s[2] + extra)).sqrt()
        };
        let m = &mut self.scratch_couple_lab;
        m[n - 1] = -g_q;
        let mut e_next = step_dilatation(n - 1);
        for j in (0..n - 1).rev() {
            let e_j = step_dilatation(j);
            let d = (self.scratch_derivative[j] + self.scratch_derivative[j + 1]) * 0.5;
            let h = 0.5 * (rod.rest_lengths[j + 1] * e_next + rod.rest_lengths[j] * e_j);
            m[j] = m[j + 1] - d * h;
            e_next = e_j;
        }
        for i in 0..n - 1 {
            self.costate_couple[i] =
                (rod.material_from_lab[i] * m[i] + rod.material_from_lab[i + 1] * m[i + 1]) * 0.5;
        }
        // 6. target activations from the unit loads on the new pose
        self.unit_loads();
        let rod = &self.rod;
        let eta = opts.stepsize;
        let mut change = 0.0;
        let power_one = q.target_voronoi_dilatation_power_one;
        for g in 0..self.groups.len() {
            let (uf, uc) = (&self.unit_force[g], &self.unit_couple[g]);
            let qv = &mut self.scratch_q;
            qv[0] = 0.0;
            for i in 0..n - 1 {
                let cg = (uc[i] + uc[i + 1]) * 0.5;
                let (b, ev) = (rod.bend[i], rod.voronoi_dilatation[i]);
                let evp = if power_one { ev } else { ev * ev * ev };
                let kt = Vec3::new(
                    cg[0] / (b[0] / evp),
                    cg[1] / (b[1] / evp),
                    cg[2] / (b[2] / evp),
                );
                qv[i + 1] = self.costate_couple[i].dot(kt);
            }
            qv[0] = 2.0 * qv[1] - qv[2];
            qv[n] = 2.0 * qv[n - 1] - qv[n - 2];
            let a = &mut self.activations[g];
            let mut sum = 0.0;
            for k in 0..n {
                let (s, e) = (rod.shear[k], rod.dilatation[k]);
                let f = uf[k];
                let st = Vec3::new(f[0] / (s[0] / e), f[1] / (s[1] / e), f[2] / (s[2] / e));
                let p = self.costate_force[k].dot(st);
                let target = -p - 0.5 * (qv[k] + qv[k + 1]);
                let prev = a[k];
                let next = (prev - eta * (prev - target)).clamp(0.0, 1.0);
                a[k] = next;
                sum += (next - prev) * (next - prev);
            }
            change += sum / n as f64;
        }
        change /= self.groups.len() as f64;
        self.iterations += 1;
        self.last_change = change;
        change < opts.activation_diff_tolerance
    }

    /// Iterates until the activations converge or the iteration limit is reached.
    pub fn run(&mut self) -> ControllerResult {
        let mut converged = false;
        while self.iterations < self.options.max_iterations {
            if self.iterate() {
                converged = true;
                break;
            }
        }
        self.result(converged)
    }

    /// The result so far.
    #[must_use]
    pub fn result(&self, converged: bool) -> ControllerResult {
        let n = self.rod.elements();
        ControllerResult {
            activations: self.activations.clone(),
            iterations: self.iterations,
            converged,
            activation_change: self.last_change,
            static_tip: self.rod.position[n],
            static_position: self.rod.position.clone(),
        }
    }
}
