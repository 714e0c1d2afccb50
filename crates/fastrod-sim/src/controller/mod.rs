//! COOMM's energy-shaping controller (`tixianw/COOMM`,
//! `coomm/algorithms/forward_backward_muscle.py`, `examples/icra_data_collect/run_simulation.py`;
//! Chang, Shih, Gazzola et al., "Energy shaping control of a muscular octopus arm moving in
//! three dimensions", Proc. R. Soc. A 2023; docs/models.md §2.3): the static muscle activations
//! that bring the arm's tip to a target position and frame, by a forward–backward sweep on a
//! static rod.

// index loops over several arrays of one length: the form the vectoriser takes
#![allow(clippy::needless_range_loop)]

mod static_rod;

pub use static_rod::StaticRod;

use fastrod_core::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use crate::actuators::MuscleGroup;
use crate::fast::muscles::{MuscleSet, SoaGeometry};
use crate::rod::Rod;
use crate::rotations::Fidelity;

/// The details of COOMM's code that differ from the equations of the method but decide its
/// iteration count (docs/models.md §2.3). All on reproduces COOMM (the default); all off is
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
    muscles: MuscleSet,
    target: TargetPose,
    options: ControllerOptions,
    activations: Vec<Vec<f64>>,
    /// Unit-activation force `f_g,k` and couple density `c_g,k` per group on the current
    /// pose, by coordinate.
    unit_force: Vec<[Vec<f64>; 3]>,
    unit_couple: Vec<[Vec<f64>; 3]>,
    /// `S_k`, `B_i` by coordinate.
    shear: [Vec<f64>; 3],
    bend: [Vec<f64>; 3],
    /// The pose's strains by coordinate, `1/e_k`, `1/(D0_i e_v,i)` (the muscle kernel's input).
    sigma: [Vec<f64>; 3],
    kappa: [Vec<f64>; 3],
    inv_dilatation: Vec<f64>,
    inv_voronoi_scale: Vec<f64>,
    /// `(S_k/e_k)⁻¹`, `(B_i/e_v,i)⁻¹`, `(B_i/e_v,i³)⁻¹` of the current pose, by coordinate
    /// (COOMM's `inverse(shear_matrix/dilatation)` etc.).
    inv_shear: [Vec<f64>; 3],
    inv_bend1: [Vec<f64>; 3],
    inv_bend3: [Vec<f64>; 3],
    /// Scratch: the total muscle force and couple, by coordinate.
    total_force: [Vec<f64>; 3],
    total_couple: [Vec<f64>; 3],
    /// Costate: material-frame force per element, Voronoi couple, by coordinate.
    costate_force: [Vec<f64>; 3],
    costate_couple: [Vec<f64>; 3],
    /// Scratch: lab-frame couple derivative per element, lab couple per element,
    /// couple inner products (n + 1).
    scratch_derivative: Vec<Vec3>,
    scratch_couple_lab: Vec<Vec3>,
    scratch_q: Vec<f64>,
    scratch_prev: Vec<f64>,
    iterations: usize,
    last_change: f64,
}

fn split(v: &[Vec3]) -> [Vec<f64>; 3] {
    core::array::from_fn(|a| v.iter().map(|x| x[a]).collect())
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
        let zeros = |m: usize| -> [Vec<f64>; 3] { core::array::from_fn(|_| vec![0.0; m]) };
        let static_rod = StaticRod::of_rod(rod);
        let refs: Vec<&MuscleGroup> = groups.iter().collect();
        let mut c = EnergyShapingController {
            shear: split(&static_rod.shear),
            bend: split(&static_rod.bend),
            rod: static_rod,
            muscles: MuscleSet::new(&refs, n, false),
            groups: groups.to_vec(),
            target,
            options,
            activations: vec![vec![0.0; n]; g],
            unit_force: (0..g).map(|_| zeros(n)).collect(),
            unit_couple: (0..g).map(|_| zeros(n)).collect(),
            sigma: zeros(n),
            kappa: zeros(n - 1),
            inv_dilatation: vec![0.0; n],
            inv_voronoi_scale: vec![0.0; n - 1],
            inv_shear: zeros(n),
            inv_bend1: zeros(n - 1),
            inv_bend3: zeros(n - 1),
            total_force: zeros(n),
            total_couple: zeros(n - 1),
            costate_force: zeros(n),
            costate_couple: zeros(n - 1),
            scratch_derivative: vec![Vec3::ZERO; n],
            scratch_couple_lab: vec![Vec3::ZERO; n],
            scratch_q: vec![0.0; n + 1],
            scratch_prev: vec![0.0; n],
            iterations: 0,
            last_change: f64::INFINITY,
        };
        // the kernel evaluates the loads of unit activation (1 on every element)
        let ones = vec![1.0; n];
        for group in 0..g {
            c.muscles.set_activation(group, &ones);
        }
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
    #[inline(always)]
    fn unit_loads(&mut self) {
        let n = self.rod.elements();
        let rod = &self.rod;
        for a in 0..3 {
            for k in 0..n {
                self.sigma[a][k] = rod.sigma[k][a];
            }
            for i in 0..n - 1 {
                self.kappa[a][i] = rod.kappa[i][a];
            }
        }
        // (every array sliced to its length first, so that these loops of divisions
        // vectorise: scalar, they took a tenth of an iteration)
        let (e, ev) = (&rod.dilatation[..n], &rod.voronoi_dilatation[..n - 1]);
        let d0 = &rod.rest_voronoi_lengths[..n - 1];
        let ie = &mut self.inv_dilatation[..n];
        for k in 0..n {
            ie[k] = 1.0 / e[k];
        }
        let ivs = &mut self.inv_voronoi_scale[..n - 1];
        for i in 0..n - 1 {
            ivs[i] = 1.0 / (d0[i] * ev[i]);
        }
        for a in 0..3 {
            let (is, sh) = (&mut self.inv_shear[a][..n], &self.shear[a][..n]);
            for k in 0..n {
                is[k] = 1.0 / (sh[k] / e[k]);
            }
            let (b1, b3, bd) = (
                &mut self.inv_bend1[a][..n - 1],
                &mut self.inv_bend3[a][..n - 1],
                &self.bend[a][..n - 1],
            );
            for i in 0..n - 1 {
                let ev = ev[i];
                b1[i] = 1.0 / (bd[i] / ev);
                b3[i] = 1.0 / (bd[i] / (ev * ev * ev));
            }
        }
        let geo = SoaGeometry {
            sigma: self.sigma.each_ref().map(|v| v.as_slice()),
            kappa: self.kappa.each_ref().map(|v| v.as_slice()),
            radius: &rod.radius,
            inv_dilatation: &self.inv_dilatation,
            inv_voronoi_scale: &self.inv_voronoi_scale,
        };
        for g in 0..self.groups.len() {
            let (uf, uc) = (&mut self.unit_force[g], &mut self.unit_couple[g]);
            for a in 0..3 {
                uf[a].fill(0.0);
                uc[a].fill(0.0);
            }
            self.muscles.add_loads_body(
                Some(g),
                &geo,
                uf.each_mut().map(|v| v.as_mut_slice()),
                uc.each_mut().map(|v| v.as_mut_slice()),
            );
        }
    }

    /// One iteration (see the type's documentation); returns whether it converged.
    pub fn iterate(&mut self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if crate::fast::has_avx2() {
            #[target_feature(enable = "avx2,fma")]
            unsafe fn avx2(c: &mut EnergyShapingController) -> bool {
                c.iterate_body()
            }
            // SAFETY: the CPU has AVX2 and FMA.
            return unsafe { avx2(self) };
        }
        self.iterate_body()
    }

    #[inline(always)]
    fn iterate_body(&mut self) -> bool {
        let n = self.rod.elements();
        let opts = self.options;
        let q = opts.quirks;
        // 1–2. equilibrium strains of the current activations (e, e_v of the current pose,
        // whose (S/e)⁻¹ and (B/e_v³)⁻¹ were made with its unit loads)
        let nv = n - 1;
        for a in 0..3 {
            let (tf, tc) = (
                &mut self.total_force[a][..n],
                &mut self.total_couple[a][..nv],
            );
            tf.fill(0.0);
            tc.fill(0.0);
            for (act, (uf, uc)) in self
                .activations
                .iter()
                .zip(self.unit_force.iter().zip(&self.unit_couple))
            {
                let (act, uf, uc) = (&act[..n], &uf[a][..n], &uc[a][..n]);
                for k in 0..n {
                    tf[k] += uf[k] * act[k];
                }
                let (c0, c1) = (&uc[..nv], &uc[1..n]);
                let (a0, a1) = (&act[..nv], &act[1..n]);
                for i in 0..nv {
                    tc[i] += (c0[i] * a0[i] + c1[i] * a1[i]) * 0.5;
                }
            }
            let (is, ib) = (&self.inv_shear[a][..n], &self.inv_bend3[a][..nv]);
            for k in 0..n {
                tf[k] = -(is[k] * tf[k]);
            }
            for i in 0..nv {
                tc[i] = -(ib[i] * tc[i]);
            }
        }
        {
            let rod = &mut self.rod;
            let [fx, fy, fz] = self.total_force.each_ref().map(|v| &v[..n]);
            for (k, s) in rod.sigma[..n].iter_mut().enumerate() {
                *s = Vec3::new(fx[k], fy[k], fz[k]);
            }
            let [cx, cy, cz] = self.total_couple.each_ref().map(|v| &v[..nv]);
            for (i, kp) in rod.kappa[..nv].iter_mut().enumerate() {
                *kp = Vec3::new(cx[i], cy[i], cz[i]);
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
            let f = rod.material_from_lab[k] * n_lab;
            for a in 0..3 {
                self.costate_force[a][k] = f[a];
            }
            let s = rod.sigma[k];
            let nu_lab =
                rod.material_from_lab[k].transpose_mul_vec(Vec3::new(s[0], s[1], s[2] + 1.0));
            self.scratch_derivative[k] = -nu_lab.cross(n_lab);
        }
        let extra = if q.costate_double_e3 { 2.0 } else { 1.0 };
        let step_dilatation = |k: usize| {
            let s = rod.sigma[k];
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
            let c =
                (rod.material_from_lab[i] * m[i] + rod.material_from_lab[i + 1] * m[i + 1]) * 0.5;
            for a in 0..3 {
                self.costate_couple[a][i] = c[a];
            }
        }
        // 6. target activations from the unit loads on the new pose
        self.unit_loads();
        let rod = &self.rod;
        let eta = opts.stepsize;
        let power_one = q.target_voronoi_dilatation_power_one;
        let mut change = 0.0;
        let [cfx, cfy, cfz] = self.costate_force.each_ref().map(|v| &v[..n]);
        let [ccx, ccy, ccz] = self.costate_couple.each_ref().map(|v| &v[..nv]);
        let [isx, isy, isz] = self.inv_shear.each_ref().map(|v| &v[..n]);
        let ib = if power_one {
            &self.inv_bend1
        } else {
            &self.inv_bend3
        };
        let [ibx, iby, ibz] = ib.each_ref().map(|v| &v[..nv]);
        let _ = rod;
        for g in 0..self.groups.len() {
            let [ufx, ufy, ufz] = self.unit_force[g].each_ref().map(|v| &v[..n]);
            let [ucx, ucy, ucz] = self.unit_couple[g].each_ref().map(|v| &v[..n]);
            let qv = &mut self.scratch_q[..n + 1];
            {
                let qi = &mut qv[1..n];
                for i in 0..nv {
                    let gx = (ucx[i] + ucx[i + 1]) * 0.5;
                    let gy = (ucy[i] + ucy[i + 1]) * 0.5;
                    let gz = (ucz[i] + ucz[i + 1]) * 0.5;
                    qi[i] =
                        ccx[i] * (ibx[i] * gx) + ccy[i] * (iby[i] * gy) + ccz[i] * (ibz[i] * gz);
                }
            }
            qv[0] = 2.0 * qv[1] - qv[2];
            qv[n] = 2.0 * qv[n - 1] - qv[n - 2];
            let act = &mut self.activations[g][..n];
            let prev = &mut self.scratch_prev[..n];
            prev.copy_from_slice(act);
            let (q0, q1) = (&qv[..n], &qv[1..n + 1]);
            for k in 0..n {
                let p = cfx[k] * (isx[k] * ufx[k])
                    + cfy[k] * (isy[k] * ufy[k])
                    + cfz[k] * (isz[k] * ufz[k]);
                let target = -p - 0.5 * (q0[k] + q1[k]);
                act[k] = (prev[k] - eta * (prev[k] - target)).clamp(0.0, 1.0);
            }
            let mut sum = 0.0;
            for k in 0..n {
                let d = act[k] - prev[k];
                sum += d * d;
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
