//! External loads: the [`Forcing`] trait and PyElastica's gravity, end-point forces and
//! uniform torques (`elastica/external_forces.py`; docs/models.md §3.9).

mod drag;

pub use drag::{SEA_WATER_DENSITY, WaterDrag};

use fastrod_core::Vec3;

use crate::rod::Rod;

/// The external loads of one force evaluation: nodal forces in the lab frame and element
/// torques in the material frame (PyElastica's `external_forces`, `external_torques`).
#[derive(Clone, Debug)]
pub struct ExternalLoads {
    /// Nodal forces (n + 1), lab frame \[N\].
    pub forces: Vec<Vec3>,
    /// Element torques (n), material frame [N m].
    pub torques: Vec<Vec3>,
}

impl ExternalLoads {
    /// Zero loads for an `n`-element rod.
    #[must_use]
    pub fn zeros(elements: usize) -> ExternalLoads {
        ExternalLoads {
            forces: vec![Vec3::ZERO; elements + 1],
            torques: vec![Vec3::ZERO; elements],
        }
    }

    /// Sets every load to zero.
    pub fn clear(&mut self) {
        self.forces.fill(Vec3::ZERO);
        self.torques.fill(Vec3::ZERO);
    }
}

/// An external load on the rod, added once per step at the mid-step force evaluation
/// (PyElastica's `NoForces` subclasses: `apply_forces` then `apply_torques`).
pub trait Forcing: Send + Sync + std::fmt::Debug {
    /// Adds this load to `loads`; `time` is the simulation time of the force evaluation
    /// (the middle of the step) \[s\], `rod` holds the mid-step state and its fields.
    fn apply(&self, rod: &Rod, time: f64, loads: &mut ExternalLoads);

    /// This forcing as [`Gravity`], if it is: the [`Fidelity::Fast`](crate::Fidelity)
    /// stepper then adds `m_j g` within its kick instead of calling
    /// [`apply`](Forcing::apply). (default: `None`)
    fn as_gravity(&self) -> Option<&Gravity> {
        None
    }

    /// This forcing as [`WaterDrag`], if it is (the fast stepper evaluates the drag with its
    /// own kernels). (default: `None`)
    fn as_water_drag(&self) -> Option<&WaterDrag> {
        None
    }
}

/// `GravityForces(acc_gravity)`: `F_j += m_j g`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gravity {
    /// Gravitational acceleration `g` in the lab frame [m/s²].
    pub acceleration: Vec3,
}

impl Forcing for Gravity {
    fn apply(&self, rod: &Rod, _time: f64, loads: &mut ExternalLoads) {
        let g = self.acceleration;
        for (f, &m) in loads.forces.iter_mut().zip(rod.mass()) {
            *f += Vec3::new(g[0] * m, g[1] * m, g[2] * m);
        }
    }

    fn as_gravity(&self) -> Option<&Gravity> {
        Some(self)
    }
}

/// `EndpointForces(start_force, end_force, ramp_up_time)`:
/// ```text
/// F_0 += F_start·min(1, t/t_ramp),   F_n += F_end·min(1, t/t_ramp)
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndpointForces {
    /// Force on node 0, lab frame \[N\].
    pub start: Vec3,
    /// Force on the last node, lab frame \[N\].
    pub end: Vec3,
    /// Linear ramp time `t_ramp` \[s\] (must be positive, as in PyElastica).
    pub ramp_up_time: f64,
}

impl Forcing for EndpointForces {
    fn apply(&self, _rod: &Rod, time: f64, loads: &mut ExternalLoads) {
        let factor = (time / self.ramp_up_time).min(1.0);
        loads.forces[0] += self.start * factor;
        let n = loads.forces.len() - 1;
        loads.forces[n] += self.end * factor;
    }
}

/// `UniformTorques(torque, direction)`: the lab-frame torque `T` spread evenly over the
/// elements, `τ_k += Q_k (T/n)` (material frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UniformTorques {
    /// Total torque `T = torque·direction`, lab frame [N m].
    pub torque: Vec3,
}

impl Forcing for UniformTorques {
    fn apply(&self, rod: &Rod, _time: f64, loads: &mut ExternalLoads) {
        let n = rod.elements() as f64;
        let per = Vec3::new(self.torque[0] / n, self.torque[1] / n, self.torque[2] / n);
        for (t, q) in loads.torques.iter_mut().zip(&rod.material_from_lab) {
            *t += *q * per;
        }
    }
}
