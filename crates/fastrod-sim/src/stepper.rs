//! PyElastica's position-Verlet step (`elastica/timestepper/symplectic_steppers.py`,
//! `elastica/rod/data_structures.py`; docs/models.md §3.7).

use std::sync::OnceLock;

use fastrod_core::Vec3;

use crate::actuators::{InternalStress, add_internal_stress_loads};
use crate::damping::Damper;
use crate::fast::{FastStepper, StepArgs};
use crate::forcing::ExternalLoads;
use crate::internal_forces::compute_internal_forces_and_torques;
use crate::model::Model;
use crate::rod::Rod;
use crate::rotations::{Fidelity, rotation_matrix};

/// Advances a rod by PyElastica's `PositionVerlet`, keeping its own scratch space (external
/// loads, actuator stresses, accelerations, damper coefficients). Its [`step`](Stepper::step)
/// takes everything it touches.
///
/// With [`Fidelity::Exact`] the step is PyElastica's, array operation by array operation
/// (this file, [`internal_forces`](crate::internal_forces)). With [`Fidelity::Fast`] (the
/// default) the same step runs as a few fused, vectorised stages over the rod, block by
/// block (the crate's `fast` module), to round-off the same.
#[derive(Debug)]
pub struct Stepper {
    dt: f64,
    elements: usize,
    loads: ExternalLoads,
    stress: InternalStress,
    acceleration: Vec<Vec3>,
    alpha: Vec<Vec3>,
    dampers: Vec<Damper>,
    clamped_inputs: Vec<f64>,
    trig: Fidelity,
    fast: FastStepper,
    /// Whether the last step was a fast one: its accelerations and loads are then in the
    /// fast scratch, converted on request into the caches below.
    last_fast: bool,
    fast_acceleration: OnceLock<Vec<Vec3>>,
    fast_alpha: OnceLock<Vec<Vec3>>,
    fast_loads: OnceLock<ExternalLoads>,
}

impl Stepper {
    /// A stepper with time step `dt` \[s\] for `rod` under `model` (the damper coefficients
    /// depend on `dt`, as PyElastica's `time_step` argument).
    ///
    /// # Panics
    /// If `dt` is not positive and finite (checked with a clear error by
    /// [`RunOptions`](crate::RunOptions) before any run).
    #[must_use]
    pub fn new(rod: &Rod, model: &Model, dt: f64) -> Stepper {
        assert!(dt.is_finite() && dt > 0.0, "dt must be positive, got {dt}");
        let n = rod.elements();
        let dampers: Vec<Damper> = model.dampers.iter().map(|d| d.build(rod, dt)).collect();
        Stepper {
            dt,
            elements: n,
            loads: ExternalLoads::zeros(n),
            stress: InternalStress::zeros(n),
            acceleration: vec![Vec3::ZERO; n + 1],
            alpha: vec![Vec3::ZERO; n],
            fast: FastStepper::new(rod, &dampers),
            dampers,
            clamped_inputs: vec![0.0; model.actuators.len()],
            trig: Fidelity::default(),
            last_fast: false,
            fast_acceleration: OnceLock::new(),
            fast_alpha: OnceLock::new(),
            fast_loads: OnceLock::new(),
        }
    }

    /// The same stepper evaluating the rotation kernels with `trig` (default
    /// [`Fidelity::Fast`]; [`Fidelity::Exact`] reproduces PyElastica bit for bit).
    #[must_use]
    pub fn with_fidelity(mut self, trig: Fidelity) -> Stepper {
        self.trig = trig;
        self
    }

    /// The time step \[s\].
    #[must_use]
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Nodal accelerations of the last step (lab) [m/s²].
    #[must_use]
    pub fn acceleration(&self) -> &[Vec3] {
        if self.last_fast {
            self.fast_acceleration
                .get_or_init(|| self.fast.acceleration(self.elements + 1))
        } else {
            &self.acceleration
        }
    }

    /// Element angular accelerations of the last step (material) [rad/s²].
    #[must_use]
    pub fn alpha(&self) -> &[Vec3] {
        if self.last_fast {
            self.fast_alpha
                .get_or_init(|| self.fast.alpha(self.elements))
        } else {
            &self.alpha
        }
    }

    /// External loads of the last force evaluation.
    #[must_use]
    pub fn loads(&self) -> &ExternalLoads {
        if self.last_fast {
            self.fast_loads
                .get_or_init(|| self.fast.loads(self.elements))
        } else {
            &self.loads
        }
    }

    /// One position-Verlet step from `time`, with the actuator inputs `inputs` (one per
    /// actuator of `model`, held through the step); returns the new time. In PyElastica's
    /// order (docs/models.md §3.7):
    /// ```text
    /// 1. x += ½dt v,  Q ← exp(−½dt [ω]×) Q,  t += ½dt;  constrain values
    /// 2. internal forces and torques on the mid-step state
    /// 3. external loads: forcings (at the mid-step t), legacy ν damping, actuator stresses
    /// 4. v += dt (F_int + F_ext)/m,  ω += dt e J⁻¹(τ_int + τ_ext)
    /// 5. constrain rates, then analytical dampers
    /// 6. x += ½dt v,  Q ← exp(−½dt [ω]×) Q,  t += ½dt;  constrain values
    /// ```
    /// The time advances as PyElastica's does, by two additions of `½dt`.
    ///
    /// # Panics
    /// If `inputs` does not have one value per actuator, or `rod` not the number of elements
    /// of the rod the stepper was made for.
    pub fn step(&mut self, rod: &mut Rod, model: &Model, inputs: &[f64], time: f64) -> f64 {
        assert_eq!(
            inputs.len(),
            model.actuators.len(),
            "one input per actuator"
        );
        assert_eq!(
            rod.elements(),
            self.elements,
            "the stepper was made for a rod of {} elements",
            self.elements
        );
        if self.clamped_inputs.len() != inputs.len() {
            self.clamped_inputs.resize(inputs.len(), 0.0);
        }
        for ((a, &u), c) in model
            .actuators
            .iter()
            .zip(inputs)
            .zip(&mut self.clamped_inputs)
        {
            let (lo, hi) = a.input_range();
            *c = u.clamp(lo, hi);
        }
        match self.trig {
            Fidelity::Exact => {
                self.last_fast = false;
                self.step_exact(rod, model, time)
            }
            Fidelity::Fast => {
                self.last_fast = true;
                self.fast_acceleration = OnceLock::new();
                self.fast_alpha = OnceLock::new();
                self.fast_loads = OnceLock::new();
                let args = StepArgs {
                    dt: self.dt,
                    time,
                    inputs: &self.clamped_inputs,
                    dampers: &self.dampers,
                    loads: &mut self.loads,
                    stress: &mut self.stress,
                };
                crate::fast::step(&mut self.fast, rod, model, args)
            }
        }
    }

    /// [`Stepper::step`] with PyElastica's operations, one array operation at a time.
    fn step_exact(&mut self, rod: &mut Rod, model: &Model, time: f64) -> f64 {
        let dt = self.dt;
        let half = 0.5 * dt;
        drift(rod, half);
        let mut t = time + half;
        if let Some(bc) = &model.boundary {
            bc.constrain_values(rod);
        }
        compute_internal_forces_and_torques(rod, Fidelity::Exact);

        self.loads.clear();
        for forcing in &model.forcings {
            forcing.apply(rod, t, &mut self.loads);
        }
        for d in &self.dampers {
            d.apply_loads(rod, &mut self.loads);
        }
        if !model.actuators.is_empty() {
            self.stress.clear();
            for (a, &c) in model.actuators.iter().zip(&self.clamped_inputs) {
                a.add_internal_stress(rod, c, &mut self.stress);
            }
            add_internal_stress_loads(rod, &self.stress, &mut self.loads);
        }

        kick(
            rod,
            &self.loads,
            &mut self.acceleration,
            &mut self.alpha,
            dt,
        );
        if let Some(bc) = &model.boundary {
            bc.constrain_rates(rod);
        }
        for d in &self.dampers {
            d.dampen_rates(rod);
        }

        drift(rod, half);
        t += half;
        if let Some(bc) = &model.boundary {
            bc.constrain_values(rod);
        }
        t
    }
}

/// The kinematic half step (`overload_operator_kinematic_numba`):
/// ```text
/// x_j += h v_j,   Q_k ← R(h, ω_k) Q_k,   R(h, ω) = exp(−h [ω]×)
/// ```
/// with [`rotation_matrix`] (`_get_rotation_matrix`).
#[inline]
fn drift(rod: &mut Rod, h: f64) {
    for (x, v) in rod.position.iter_mut().zip(&rod.velocity) {
        *x = Vec3::new(x[0] + h * v[0], x[1] + h * v[1], x[2] + h * v[2]);
    }
    for (q, w) in rod.material_from_lab.iter_mut().zip(&rod.omega) {
        *q = rotation_matrix(h, *w, Fidelity::Exact) * *q;
    }
}

/// Accelerations and the dynamic step (`_update_accelerations`,
/// `overload_operator_dynamic_numba`):
/// ```text
/// a_j = (F_int + F_ext)_j / m_j,   α_k = (J_k⁻¹ (τ_int + τ_ext)_k) e_k
/// v_j += dt a_j,                   ω_k += dt α_k
/// ```
#[inline]
fn kick(rod: &mut Rod, loads: &ExternalLoads, acc: &mut [Vec3], alpha: &mut [Vec3], dt: f64) {
    let m = &rod.constants.mass;
    let fi = &rod.fields.internal_forces;
    for j in 0..rod.velocity.len() {
        let f = fi[j] + loads.forces[j];
        let a = Vec3::new(f[0] / m[j], f[1] / m[j], f[2] / m[j]);
        acc[j] = a;
        let v = &mut rod.velocity[j];
        *v = Vec3::new(v[0] + dt * a[0], v[1] + dt * a[1], v[2] + dt * a[2]);
    }
    let inv_j = &rod.constants.inv_mass_second_moment;
    let ti = &rod.fields.internal_torques;
    let e = &rod.fields.dilatation;
    for k in 0..rod.omega.len() {
        let t = ti[k] + loads.torques[k];
        let ij = inv_j[k];
        let a = Vec3::new(
            ij[0] * t[0] * e[k],
            ij[1] * t[1] * e[k],
            ij[2] * t[2] * e[k],
        );
        alpha[k] = a;
        let w = &mut rod.omega[k];
        *w = Vec3::new(w[0] + dt * a[0], w[1] + dt * a[1], w[2] + dt * a[2]);
    }
}
