//! The [`Fidelity::Fast`](crate::Fidelity) step: PyElastica's position-Verlet step
//! (`models.md` §3.2–3.8, the same equations as [`internal_forces`](crate::internal_forces)
//! and [`Stepper`](crate::Stepper) document) restructured for speed.
//!
//! # Why it is laid out this way
//!
//! PyElastica evaluates the step as some thirty whole-array operations (lengths, tangents,
//! dilatations, σ, κ, stresses, the `Δʰ`/`Aʰ` operators, each torque term, the kick, each
//! damper, each actuator…), each a pass over memory. Here the step is five passes, each
//! evaluating everything that lives on one grid at once, four elements per instruction
//! ([`Lanes`]: AVX2 + FMA when the CPU has them, chosen at run time, portable otherwise):
//!
//! ```text
//! 1. drift_in     nodes, elements:  x += ½dt v,  Q ← exp(−½dt[ω]×) Q,  clamp
//! 2. elements     l, t, r, e, σ, n_L, Qᵀn_L/e, ė, and the element torque terms
//!                 (Qt × n_L) l0 + (Jω/e) × ω + (Jω/e) ė/e
//!    voronoi      κ, m_L, e_v, m_L/e_v³, (κ × m_L) D0/e_v³
//! 3. actuators    all FREE chambers summed: f_k, c_k, then C_i and the load-operator terms
//!                 (linear in (f, C), so applied once to the sums)
//! 4. kick_drift   Δʰ, Aʰ, external loads, a = F/m, α = e J⁻¹ τ, v += dt a, ω += dt α,
//!                 dampers, x += ½dt v, Q ← exp(−½dt[ω]×) Q
//! ```
//!
//! Between passes the data lives in structure-of-arrays scratch ([`soa`]); the rod's own
//! fields (array-of-structures, public) are read at the start, written at the end, and the
//! [`RodFields`](crate::RodFields) are written as they are computed. Per-rod constants
//! (reciprocals of masses, inertias, lengths) are made once ([`soa::SoaConstants`]). The
//! drift rotation and the curvature use series without `sqrt`, divisions or libm
//! ([`kernels`]), and multiplications by reciprocals replace PyElastica's divisions: every
//! result differs from PyElastica's (and [`Fidelity::Exact`](crate::Fidelity)) at round-off
//! only, which the reference tests bound.
//!
//! Forcings and actuators other than the built-in FREE chambers run through their traits on
//! the rod's array-of-structures state, which is then written at the middle of the step as
//! the traits expect.
//!
//! The lanes are AVX-512F (eight per value) or AVX2 + FMA (four) when the CPU has them,
//! portable `[f64; 4]` otherwise, detected once; the environment variable
//! `FASTROD_SIM_SIMD=avx2` or `=portable` selects a narrower set (for testing the
//! fallbacks, and for profilers such as valgrind, which do not run AVX-512).

pub(crate) mod kernels;
pub(crate) mod soa;

use std::sync::OnceLock;

use fastrod_core::{Mat3, Vec3};

use crate::actuators::InternalStress;
use crate::boundary::OneEndFixed;
use crate::damping::Damper;
use crate::forcing::ExternalLoads;
use crate::model::Model;
use crate::rod::{Rod, RodFields};
use crate::simd::{Lanes, Portable};
use kernels::{cross, dot, mat_t_vec, mat_vec, pow_near_one, rotate, row, theta_over_sin};
use soa::{
    Aos, AosMut, Buf, Field, G, Scratch, SoaConstants, View, keep, ld, st, with_groups, zero_tail,
};

/// The instruction set of the fast kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Isa {
    /// AVX-512F (with AVX2, FMA): eight lanes.
    Avx512,
    /// AVX2 + FMA: four lanes.
    Avx2,
    /// Portable `[f64; 4]` arithmetic, no fusion.
    Portable,
}

/// The best instruction set of this CPU (detected once), or a narrower one named by the
/// environment variable `FASTROD_SIM_SIMD` (`avx2`, `portable`; for tests and profilers).
fn isa() -> Isa {
    static CHOICE: OnceLock<Isa> = OnceLock::new();
    *CHOICE.get_or_init(|| {
        let wanted = std::env::var("FASTROD_SIM_SIMD").unwrap_or_default();
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 =
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
            let avx512 = avx2 && std::is_x86_feature_detected!("avx512f");
            match wanted.as_str() {
                "portable" => Isa::Portable,
                "avx2" if avx2 => Isa::Avx2,
                _ if avx512 => Isa::Avx512,
                _ if avx2 => Isa::Avx2,
                _ => Isa::Portable,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = wanted;
            Isa::Portable
        }
    })
}

/// One FREE chamber at its pressure of the step.
#[derive(Clone, Copy, Debug)]
struct Chamber {
    offset: Vec3,
    force: f64,
    couple: f64,
}

/// The analytical dampers of a model combined into one per-step factor per node and per
/// element axis (in `Fast`, `c₂(c₁ v) = (c₁c₂) v` and `c₂^e (c₁^e ω) = (c₁c₂)^e ω`).
#[derive(Clone, Debug, Default)]
struct FastDamping {
    /// `v ← c v`: one value or one per node (padded).
    translational: Option<Translational>,
    /// `ω_i ← c_i^e ω_i`: `(c, ln c)`, and whether axes 0 and 1 share their coefficient.
    powered: Option<(Field<3>, Field<3>, bool)>,
    /// `ω_i ← c_i ω_i`.
    plain: Option<Field<3>>,
}

#[derive(Clone, Debug)]
enum Translational {
    Uniform(f64),
    PerNode(Buf),
}

impl FastDamping {
    fn new(dampers: &[Damper], n: usize, padded: usize) -> FastDamping {
        let mut d = FastDamping::default();
        for damper in dampers {
            let Damper::Analytical {
                translational,
                rotational,
                ln_rotational,
                dilatation_power,
            } = damper
            else {
                continue; // legacy ν damping: loads, see `Stepper`
            };
            let t = if translational.len() == 1 {
                Translational::Uniform(translational[0])
            } else {
                let mut c = Buf::new(padded, 1.0);
                c[..translational.len()].copy_from_slice(translational);
                Translational::PerNode(c)
            };
            d.translational = Some(match (d.translational.take(), t) {
                (None, t) => t,
                (Some(Translational::Uniform(a)), Translational::Uniform(b)) => {
                    Translational::Uniform(a * b)
                }
                (Some(a), b) => {
                    let per = |t: &Translational, j: usize| match t {
                        Translational::Uniform(c) => *c,
                        Translational::PerNode(c) => c[j],
                    };
                    let mut c = Buf::new(padded, 1.0);
                    for (j, c) in c.iter_mut().enumerate() {
                        *c = per(&a, j) * per(&b, j);
                    }
                    Translational::PerNode(c)
                }
            });
            let value = |k: usize, a: usize, v: &[Vec3]| v[if v.len() == 1 { 0 } else { k }][a];
            if *dilatation_power {
                let (mut c, mut l, _) = d
                    .powered
                    .take()
                    .unwrap_or_else(|| (soa::field(padded, 1.0), soa::field(padded, 0.0), true));
                for (a, (ca, la)) in c.iter_mut().zip(l.iter_mut()).enumerate() {
                    for (k, (ck, lk)) in ca.iter_mut().zip(la.iter_mut()).take(n).enumerate() {
                        *ck *= value(k, a, rotational);
                        *lk += value(k, a, ln_rotational);
                    }
                }
                let share = (0..n).all(|k| c[0][k] == c[1][k] && l[0][k] == l[1][k]);
                d.powered = Some((c, l, share));
            } else {
                let mut c = d.plain.take().unwrap_or_else(|| soa::field(padded, 1.0));
                for (a, ca) in c.iter_mut().enumerate() {
                    for (k, ck) in ca.iter_mut().take(n).enumerate() {
                        *ck *= value(k, a, rotational);
                    }
                }
                d.plain = Some(c);
            }
        }
        d
    }
}

/// The fast stepper's own state: scratch, combined dampers, the chambers of the step.
#[derive(Clone, Debug)]
pub(crate) struct FastStepper {
    scratch: Scratch,
    damping: FastDamping,
    chambers: Vec<Chamber>,
    /// Whether the last step had external loads (else they were zero).
    had_external: bool,
}

impl FastStepper {
    pub(crate) fn new(rod: &Rod, dampers: &[Damper]) -> FastStepper {
        let n = rod.elements();
        let scratch = Scratch::new(n);
        FastStepper {
            damping: FastDamping::new(dampers, n, scratch.padded),
            scratch,
            chambers: Vec::new(),
            had_external: false,
        }
    }

    /// Nodal accelerations of the last step.
    pub(crate) fn acceleration(&self, nodes: usize) -> Vec<Vec3> {
        soa::to_vec3s(&self.scratch.acceleration, nodes)
    }

    /// Angular accelerations of the last step.
    pub(crate) fn alpha(&self, elements: usize) -> Vec<Vec3> {
        soa::to_vec3s(&self.scratch.alpha, elements)
    }

    /// External loads of the last step.
    pub(crate) fn loads(&self, elements: usize) -> ExternalLoads {
        if self.had_external {
            ExternalLoads {
                forces: soa::to_vec3s(&self.scratch.ext_force, elements + 1),
                torques: soa::to_vec3s(&self.scratch.ext_torque, elements),
            }
        } else {
            ExternalLoads::zeros(elements)
        }
    }
}

/// What a step needs besides the rod and the model.
pub(crate) struct StepArgs<'a> {
    pub(crate) dt: f64,
    pub(crate) time: f64,
    /// Actuator inputs, clamped to their ranges.
    pub(crate) inputs: &'a [f64],
    /// All dampers (the legacy ν ones add loads).
    pub(crate) dampers: &'a [Damper],
    /// Scratch for the loads of forcings and legacy dampers.
    pub(crate) loads: &'a mut ExternalLoads,
    /// Scratch for the stresses of actuators other than FREE chambers.
    pub(crate) stress: &'a mut InternalStress,
}

/// One fast step; returns the new time (see [`Stepper::step`](crate::Stepper::step)).
pub(crate) fn step(fs: &mut FastStepper, rod: &mut Rod, model: &Model, args: StepArgs) -> f64 {
    #[cfg(target_arch = "x86_64")]
    match isa() {
        Isa::Avx512 => {
            #[target_feature(enable = "avx512f,avx2,fma")]
            unsafe fn avx512(
                fs: &mut FastStepper,
                rod: &mut Rod,
                model: &Model,
                args: StepArgs,
            ) -> f64 {
                step_body::<crate::simd::Avx512, 8>(fs, rod, model, args)
            }
            // SAFETY: the CPU has the features `avx512` is compiled for.
            return unsafe { avx512(fs, rod, model, args) };
        }
        Isa::Avx2 => {
            #[target_feature(enable = "avx2,fma")]
            unsafe fn avx2(
                fs: &mut FastStepper,
                rod: &mut Rod,
                model: &Model,
                args: StepArgs,
            ) -> f64 {
                step_body::<crate::simd::Avx, 4>(fs, rod, model, args)
            }
            // SAFETY: the CPU has the features `avx2` is compiled for.
            return unsafe { avx2(fs, rod, model, args) };
        }
        Isa::Portable => {}
    }
    step_body::<Portable<4>, 4>(fs, rod, model, args)
}

/// [`compute_internal_forces_and_torques`](crate::internal_forces::compute_internal_forces_and_torques)
/// with the fast kernels: every field of [`RodFields`] from the rod's state.
pub(crate) fn internal_forces(rod: &mut Rod) {
    let mut s = Scratch::new(rod.elements());
    #[cfg(target_arch = "x86_64")]
    match isa() {
        Isa::Avx512 => {
            #[target_feature(enable = "avx512f,avx2,fma")]
            unsafe fn avx512(rod: &mut Rod, s: &mut Scratch) {
                internal_forces_body::<crate::simd::Avx512, 8>(rod, s);
            }
            // SAFETY: the CPU has the features `avx512` is compiled for.
            unsafe { avx512(rod, &mut s) };
            return;
        }
        Isa::Avx2 => {
            #[target_feature(enable = "avx2,fma")]
            unsafe fn avx2(rod: &mut Rod, s: &mut Scratch) {
                internal_forces_body::<crate::simd::Avx, 4>(rod, s);
            }
            // SAFETY: the CPU has the features `avx2` is compiled for.
            unsafe { avx2(rod, &mut s) };
            return;
        }
        Isa::Portable => {}
    }
    internal_forces_body::<Portable<4>, 4>(rod, &mut s);
}

#[inline(always)]
fn internal_forces_body<V: Lanes<N>, const N: usize>(rod: &mut Rod, s: &mut Scratch) {
    drift_in::<V, N>(0.0, rod, s, false, None);
    element_pass::<V, N>(&rod.constants.soa, s, &mut rod.fields, false);
    voronoi_pass::<V, N>(&rod.constants.soa, s, &mut rod.fields, false);
    let n = rod.elements();
    with_groups::<N, _>(
        n + 1,
        #[inline(always)]
        |gs| {
            let lab = Shifted::new(gs.views(&s.lab_stress1, 1), gs.views(&s.lab_stress1, 0));
            let sc = Shifted::new(
                gs.views(&s.scaled_couple1, 1),
                gs.views(&s.scaled_couple1, 0),
            );
            let bt = Shifted::new(gs.views(&s.bend_twist1, 1), gs.views(&s.bend_twist1, 0));
            let te = gs.views(&s.element_torque, 0);
            let mut forces = AosMut::new(&mut rod.fields.internal_forces, Vec3::ZERO);
            let mut torques = AosMut::new(&mut rod.fields.internal_torques, Vec3::ZERO);
            for g in gs.iter() {
                V::store_vec3(lab.difference(g), forces.at(g));
                if g.first() < n {
                    let tint = add3(sc.difference(g), bt.trapezoid(g));
                    V::store_vec3(add3(tint, ld(&te, g)), torques.at(g));
                }
            }
        },
    );
}

/// `a·b` as PyElastica sums it, `(a0 b0 + a1 b1) + a2 b2`, unfused.
#[inline(always)]
fn dot_unfused<V: Lanes<N>, const N: usize>(a: [V; 3], b: [V; 3]) -> V {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn add3<V: Lanes<N>, const N: usize>(a: [V; 3], b: [V; 3]) -> [V; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn sub3<V: Lanes<N>, const N: usize>(a: [V; 3], b: [V; 3]) -> [V; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn scale3<V: Lanes<N>, const N: usize>(a: [V; 3], s: V) -> [V; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// A shifted array (value `i` stored at `i + 1`, zeros around) read at `j + 1` and `j`: the
/// two inputs of the staggered-grid operators at output point `j`.
struct Shifted<'a, 'id, const N: usize> {
    at: [View<'a, 'id, N>; 3],
    before: [View<'a, 'id, N>; 3],
}

impl<'a, 'id, const N: usize> Shifted<'a, 'id, N> {
    #[inline(always)]
    fn new(at: [View<'a, 'id, N>; 3], before: [View<'a, 'id, N>; 3]) -> Self {
        Shifted { at, before }
    }

    /// `Δʰ(in)_j = in_j − in_{j−1}` (`operators::difference`, ends included by the zeros).
    #[inline(always)]
    fn difference<V: Lanes<N>>(&self, g: G<'id, N>) -> [V; 3] {
        sub3(ld(&self.at, g), ld(&self.before, g))
    }

    /// `Aʰ(in)_j = ½(in_j + in_{j−1})` (`operators::trapezoid`).
    #[inline(always)]
    fn trapezoid<V: Lanes<N>>(&self, g: G<'id, N>) -> [V; 3] {
        scale3(add3(ld(&self.at, g), ld(&self.before, g)), V::splat(0.5))
    }
}

#[inline(always)]
fn step_body<V: Lanes<N>, const N: usize>(
    fs: &mut FastStepper,
    rod: &mut Rod,
    model: &Model,
    args: StepArgs,
) -> f64 {
    let StepArgs {
        dt,
        time,
        inputs,
        dampers,
        loads,
        stress,
    } = args;
    let half = 0.5 * dt;
    let t_mid = time + half;

    // what acts besides the rod's elasticity
    fs.chambers.clear();
    let mut generic_actuators = false;
    for (a, &u) in model.actuators.iter().zip(inputs) {
        match a.as_free_chamber() {
            Some(c) => {
                let (force, couple) = (c.force_per_psi * u, c.couple_per_psi * u);
                if force != 0.0 || couple != 0.0 {
                    fs.chambers.push(Chamber {
                        offset: c.offset,
                        force,
                        couple,
                    });
                }
            }
            None => generic_actuators = true,
        }
    }
    let mut gravity = None::<Vec3>;
    let mut generic_forcings = false;
    for f in &model.forcings {
        match f.as_gravity() {
            Some(g) => gravity = Some(gravity.unwrap_or(Vec3::ZERO) + g.acceleration),
            None => generic_forcings = true,
        }
    }
    let legacy = dampers.iter().any(|d| matches!(d, Damper::LegacyNu { .. }));
    let generic_loads = generic_forcings || legacy;
    let mid_state = generic_forcings || generic_actuators;
    let actuated = !fs.chambers.is_empty() || generic_actuators;

    let s = &mut fs.scratch;
    drift_in::<V, N>(half, rod, s, mid_state, model.boundary.as_ref());
    // σ, κ are kept in the scratch only for the actuators
    element_pass::<V, N>(&rod.constants.soa, s, &mut rod.fields, actuated);
    voronoi_pass::<V, N>(&rod.constants.soa, s, &mut rod.fields, actuated);

    if generic_loads {
        loads.clear();
        for forcing in &model.forcings {
            if forcing.as_gravity().is_none() {
                forcing.apply(rod, t_mid, loads);
            }
        }
        for d in dampers {
            d.apply_loads(rod, loads);
        }
    }
    if generic_actuators {
        stress.clear();
        for (a, &u) in model.actuators.iter().zip(inputs) {
            if a.as_free_chamber().is_none() {
                a.add_internal_stress(rod, u, stress);
            }
        }
    }
    if actuated {
        actuator_pass::<V, N>(
            &rod.constants.soa,
            s,
            &fs.chambers,
            generic_actuators.then_some(&*stress),
        );
    }
    fs.had_external = generic_loads || actuated || gravity.is_some();
    kick_drift::<V, N>(
        rod,
        s,
        &fs.damping,
        Kick {
            dt,
            half,
            loads: generic_loads.then_some(&*loads),
            gravity,
            actuated,
        },
    );
    if let Some(bc) = &model.boundary {
        // constrain_rates before the dampers and the drift, which then leave v_0 = ω_0 = 0
        // and x_0, Q_0 unchanged: the same as constraining at the end
        rod.velocity[0] = Vec3::ZERO;
        rod.omega[0] = Vec3::ZERO;
        bc.constrain_values(rod);
    }
    t_mid + half
}

/// Pass 1, the kinematic half step into the scratch (`overload_operator_kinematic_numba`):
/// ```text
/// x_j += h v_j,   Q_k ← exp(−h [ω_k]×) Q_k,   then the clamp's constrain_values
/// ```
/// keeping `v`, `ω` for the later passes. `mid_state`: also writes the mid-step `x`, `Q`
/// to the rod, for forcings and actuators that read them through their traits.
#[inline(always)]
fn drift_in<V: Lanes<N>, const N: usize>(
    h: f64,
    rod: &mut Rod,
    s: &mut Scratch,
    mid_state: bool,
    bc: Option<&OneEndFixed>,
) {
    let n = rod.elements();
    with_groups::<N, _>(
        n + 1,
        #[inline(always)]
        |gs| {
            let mut x = gs.views_mut(&mut s.x, 0);
            let mut v = gs.views_mut(&mut s.v, 0);
            let mut pos = AosMut::new(&mut rod.position, Vec3::ZERO);
            let vel = Aos::new(&rod.velocity, Vec3::ZERO);
            let hv = V::splat(h);
            for g in gs.iter() {
                let x0 = V::load_vec3(pos.at(g));
                let v0 = V::load_vec3(vel.at(g));
                let xm = core::array::from_fn(|a| v0[a].mul_add(hv, x0[a]));
                st(&mut x, g, xm);
                st(&mut v, g, v0);
                if mid_state {
                    V::store_vec3(xm, pos.at(g));
                }
            }
        },
    );
    with_groups::<N, _>(
        n,
        #[inline(always)]
        |gs| {
            let mut q = gs.views_mut(&mut s.q, 0);
            let mut w = gs.views_mut(&mut s.w, 0);
            let mut dirs = AosMut::new(&mut rod.material_from_lab, Mat3::IDENTITY);
            let omega = Aos::new(&rod.omega, Vec3::ZERO);
            for g in gs.iter() {
                let w0 = V::load_vec3(omega.at(g));
                let qm = rotate(h, w0, &V::load_mat3(dirs.at(g)));
                st(&mut q, g, qm);
                st(&mut w, g, w0);
                if mid_state {
                    V::store_mat3(&qm, dirs.at(g));
                }
            }
        },
    );
    if let Some(bc) = bc {
        for a in 0..3 {
            s.x[a][0] = bc.position[a];
        }
        for e in 0..9 {
            s.q[e][0] = bc.material_from_lab.0[e / 3][e % 3];
        }
        if mid_state {
            bc.constrain_values(rod);
        }
    }
}

/// Pass 2a, everything on elements (`_compute_geometry_from_state`, `_compute_all_dilatations`,
/// `_compute_dilatation_rate`, `_compute_shear_stretch_strains`,
/// `_compute_internal_shear_stretch_stresses_from_model`, the element terms of
/// `_compute_internal_torques`; `models.md` §3.2–3.4):
/// ```text
/// l = |x_{k+1} − x_k| + 1e-14,  t = (x_{k+1} − x_k)/l,  r = √(V/(π l)),  e = l/l0
/// σ = e Q t − e3,  n_L = S (σ − σ°),  Qᵀ n_L / e
/// ė = (x_{k+1} − x_k)·(v_{k+1} − v_k)/(l l0)
/// (Q t × n_L) l0 + (J ω/e) × ω + (J ω/e) ė/e
/// ```
/// (`ė` as one difference of differences: PyElastica's four dot products are the same sum,
/// with their cancellation error.) Writes the element fields of the rod.
#[inline(always)]
fn element_pass<V: Lanes<N>, const N: usize>(
    c: &SoaConstants,
    s: &mut Scratch,
    f: &mut RodFields,
    keep_strains: bool,
) {
    let n = c.elements;
    with_groups::<N, _>(
        n,
        #[inline(always)]
        |gs| {
            let (x0, x1) = (gs.views(&s.x, 0), gs.views(&s.x, 1));
            let (v0, v1) = (gs.views(&s.v, 0), gs.views(&s.v, 1));
            let q = gs.views(&s.q, 0);
            let w = gs.views(&s.w, 0);
            let l0 = gs.view(&c.l0, 0);
            let il0 = gs.view(&c.inv_l0, 0);

            let vpi = gs.view(&c.volume_over_pi, 0);
            let shear = gs.views(&c.shear, 0);
            let sigma0 = c.rest_sigma.as_ref().map(|r| gs.views(r, 0));
            let inertia = gs.views(&c.inertia, 0);
            let mut l_out = gs.view_mut(&mut s.l, 0);
            let mut e_out = gs.view_mut(&mut s.e, 0);
            let mut sigma_out = gs.views_mut(&mut s.sigma, 0);
            let mut lab_out = gs.views_mut(&mut s.lab_stress1, 1);
            let mut torque_out = gs.views_mut(&mut s.element_torque, 0);
            let mut lengths = AosMut::new(&mut f.lengths, 0.0);
            let mut tangents = AosMut::new(&mut f.tangents, Vec3::ZERO);
            let mut radius = AosMut::new(&mut f.radius, 0.0);
            let mut dilatation = AosMut::new(&mut f.dilatation, 0.0);
            let mut dilatation_rate = AosMut::new(&mut f.dilatation_rate, 0.0);
            let mut sigma_f = AosMut::new(&mut f.sigma, Vec3::ZERO);
            let mut stress_f = AosMut::new(&mut f.internal_stress, Vec3::ZERO);
            let one = V::splat(1.0);
            for g in gs.iter() {
                let d = sub3(ld::<V, 3, N>(&x1, g), ld(&x0, g));
                let dd = dot(d, d);
                let l = dd.sqrt() + V::splat(1e-14);
                let il = one / l;
                let t = scale3(d, il);
                let r = (vpi.ld::<V>(g) * il).sqrt();
                let (l0, il0) = (l0.ld::<V>(g), il0.ld::<V>(g));
                let e = l * il0;
                let ie = l0 * il;
                let qk = ld::<V, 9, N>(&q, g);
                let qt = mat_vec(&qk, t);
                let sigma = [e * qt[0], e * qt[1], e.mul_sub(qt[2], one)];
                let sh = ld::<V, 3, N>(&shear, g);
                let strain = match &sigma0 {
                    Some(s0) => sub3(sigma, ld(s0, g)),
                    None => sigma,
                };
                let nl: [V; 3] = core::array::from_fn(|a| sh[a] * strain[a]);
                let lab = scale3(mat_t_vec(&qk, nl), ie);
                let dv = sub3(ld::<V, 3, N>(&v1, g), ld(&v0, g));
                let edot = dot(d, dv) * (ie * il0 * il0);
                let wk = ld::<V, 3, N>(&w, g);
                let j = ld::<V, 3, N>(&inertia, g);
                let jw: [V; 3] = core::array::from_fn(|a| j[a] * wk[a] * ie);
                let shear_couple = scale3(cross(qt, nl), l0);
                let transport = cross(jw, wk);
                let unsteady = edot * ie;
                let torque = core::array::from_fn(|a| {
                    jw[a].mul_add(unsteady, shear_couple[a] + transport[a])
                });

                l_out.st(g, l);
                e_out.st(g, e);
                if keep_strains {
                    st(&mut sigma_out, g, sigma);
                }
                st(&mut lab_out, g, lab);
                st(&mut torque_out, g, torque);
                l.store(lengths.at(g));
                V::store_vec3(t, tangents.at(g));
                r.store(radius.at(g));
                e.store(dilatation.at(g));
                edot.store(dilatation_rate.at(g));
                V::store_vec3(sigma, sigma_f.at(g));
                V::store_vec3(nl, stress_f.at(g));
            }
        },
    );
    // padding lanes: e = 1 (inert in the damper power), Qᵀn/e past the last element = 0 (Δʰ)
    s.e[n..].fill(1.0);
    zero_tail(&mut s.lab_stress1, n + 1);
}

/// Pass 2b, everything on Voronoi points (`_compute_bending_twist_strains`,
/// `_compute_internal_bending_twist_stresses_from_model`, the Voronoi terms of
/// `_compute_internal_torques`; `models.md` §3.2, §3.4):
/// ```text
/// v = (R₂₁ − R₁₂, R₀₂ − R₂₀, R₁₀ − R₀₁),  R = Q_{i+1} Q_iᵀ,  s² = (3 − tr R)/4 = sin²(θ/2)
/// κ = −θ/(2 sin θ) v / D0,   m_L = B (κ − κ°),   e_v = (l_i + l_{i+1})/(2 D0)
/// m_L/e_v³,   (κ × m_L) D0/e_v³
/// ```
/// with `θ/sin θ` from [`theta_over_sin`]. `v` is the difference of nearly equal products,
/// whose round-off, relative to `κ`, is amplified by `1/θ`: its products are summed
/// unfused in PyElastica's order, so that `κ` follows PyElastica's to round-off also on
/// nearly straight rods (case d2). Writes the Voronoi fields of the rod.
#[inline(always)]
fn voronoi_pass<V: Lanes<N>, const N: usize>(
    c: &SoaConstants,
    s: &mut Scratch,
    f: &mut RodFields,
    keep_strains: bool,
) {
    let nv = c.elements - 1;
    with_groups::<N, _>(
        nv,
        #[inline(always)]
        |gs| {
            let (qb, qa) = (gs.views(&s.q, 0), gs.views(&s.q, 1));
            let (la, lb) = (gs.view(&s.l, 0), gs.view(&s.l, 1));
            let d0 = gs.view(&c.d0, 0);
            let id0 = gs.view(&c.inv_d0, 0);
            let hid0 = gs.view(&c.half_inv_d0, 0);
            let bend = gs.views(&c.bend, 0);
            let kappa0 = c.rest_kappa.as_ref().map(|r| gs.views(r, 0));
            let mut kappa_out = gs.views_mut(&mut s.kappa1, 1);
            let mut sc_out = gs.views_mut(&mut s.scaled_couple1, 1);
            let mut bt_out = gs.views_mut(&mut s.bend_twist1, 1);
            let mut kappa_f = AosMut::new(&mut f.kappa, Vec3::ZERO);
            let mut couple_f = AosMut::new(&mut f.internal_couple, Vec3::ZERO);
            let mut ev_f = AosMut::new(&mut f.voronoi_dilatation, 0.0);
            let one = V::splat(1.0);
            for g in gs.iter() {
                let a = ld::<V, 9, N>(&qa, g); // Q_{i+1}
                let b = ld::<V, 9, N>(&qb, g); // Q_i
                let (a0, a1, a2) = (row(&a, 0), row(&a, 1), row(&a, 2));
                let (b0, b1, b2) = (row(&b, 0), row(&b, 1), row(&b, 2));
                let v = [
                    dot_unfused(a2, b1) - dot_unfused(a1, b2),
                    dot_unfused(a0, b2) - dot_unfused(a2, b0),
                    dot_unfused(a1, b0) - dot_unfused(a0, b1),
                ];
                let trace = dot_unfused(a0, b0) + dot_unfused(a1, b1) + dot_unfused(a2, b2);
                // padding lanes (past the last Voronoi point) do not pick the series
                let s2 = keep((V::splat(3.0) - trace) * V::splat(0.25), nv - g.first());
                let factor = theta_over_sin(s2, trace) * (V::splat(-0.5) * id0.ld::<V>(g));
                let kappa = scale3(v, factor);
                let bk = ld::<V, 3, N>(&bend, g);
                let strain = match &kappa0 {
                    Some(k0) => sub3(kappa, ld(k0, g)),
                    None => kappa,
                };
                let m: [V; 3] = core::array::from_fn(|a| bk[a] * strain[a]);
                let ev = (la.ld::<V>(g) + lb.ld::<V>(g)) * hid0.ld::<V>(g);
                let inv_cube = one / (ev * ev * ev);
                let sc = scale3(m, inv_cube);
                let bt = scale3(cross(kappa, m), d0.ld::<V>(g) * inv_cube);

                if keep_strains {
                    st(&mut kappa_out, g, kappa);
                }
                st(&mut sc_out, g, sc);
                st(&mut bt_out, g, bt);
                V::store_vec3(kappa, kappa_f.at(g));
                V::store_vec3(m, couple_f.at(g));
                ev.store(ev_f.at(g));
            }
        },
    );
    // Δʰ and Aʰ read zeros before the first and past the last Voronoi point
    zero_tail(&mut s.kappa1, nv + 1);
    zero_tail(&mut s.scaled_couple1, nv + 1);
    zero_tail(&mut s.bend_twist1, nv + 1);
}

/// Pass 3, the actuators' internal stress and its load-operator terms (`models.md` §1.2,
/// §3.6; [`FreeChamber`](crate::FreeChamber),
/// [`add_internal_stress_loads`](crate::actuators::add_internal_stress_loads)):
/// ```text
/// per chamber a:  ν_a,k = ν_k + ½(κ_{k−1} + κ_k) × r_a,  t_a = ν_a/|ν_a|
///                 f_k += k_f t_a,   c_k += r_a × (k_f t_a) + (0, 0, k_c t_a·e3)
/// C_i = ½(c_i + c_{i+1})  (+ other actuators' f, C)
/// then, once for the sums:  Qᵀ f,  (ν × f) l0,  C,  (κ × C) D0
/// ```
/// (`κ_{−1} = κ_{n−1} = 0`). The load operator is linear in `(f, C)`, so summing the
/// chambers first applies it once instead of once per chamber.
#[inline(always)]
fn actuator_pass<V: Lanes<N>, const N: usize>(
    c: &SoaConstants,
    s: &mut Scratch,
    chambers: &[Chamber],
    other: Option<&InternalStress>,
) {
    let n = c.elements;
    with_groups::<N, _>(
        n,
        #[inline(always)]
        |gs| {
            let sigma = gs.views(&s.sigma, 0);
            let kappa = Shifted::new(gs.views(&s.kappa1, 1), gs.views(&s.kappa1, 0));
            let q = gs.views(&s.q, 0);
            let l0 = gs.view(&c.l0, 0);
            let mut couple_out = gs.views_mut(&mut s.act_couple, 0);
            let mut lab_out = gs.views_mut(&mut s.act_lab_force1, 1);
            let mut torque_out = gs.views_mut(&mut s.act_element_torque, 0);
            let (zero, one, half) = (V::splat(0.0), V::splat(1.0), V::splat(0.5));
            let other_force = other.map(|o| Aos::new(&o.force, Vec3::ZERO));
            for g in gs.iter() {
                let sg = ld::<V, 3, N>(&sigma, g);
                let nu = [sg[0], sg[1], sg[2] + one];
                // (κ_{k−1} + κ_k) × r_a = 2 Aʰ(κ × r_a)_k
                let ks = add3(ld::<V, 3, N>(&kappa.at, g), ld(&kappa.before, g));
                let mut f = [zero; 3];
                let mut cpl = [zero; 3];
                for ch in chambers {
                    let r = [0, 1, 2].map(|a| V::splat(ch.offset[a]));
                    let qa = cross(ks, r);
                    let na: [V; 3] = core::array::from_fn(|a| qa[a].mul_add(half, nu[a]));
                    let inv = one / dot(na, na).sqrt();
                    let ta = scale3(na, inv);
                    if ch.force != 0.0 {
                        let fa = scale3(ta, V::splat(ch.force));
                        f = add3(f, fa);
                        cpl = add3(cpl, cross(r, fa));
                    }
                    if ch.couple != 0.0 {
                        cpl[2] = ta[2].mul_add(V::splat(ch.couple), cpl[2]);
                    }
                }
                if let Some(o) = &other_force {
                    f = add3(f, V::load_vec3(o.at(g)));
                }
                let qk = ld::<V, 9, N>(&q, g);
                st(&mut lab_out, g, mat_t_vec(&qk, f));
                st(&mut torque_out, g, scale3(cross(nu, f), l0.ld(g)));
                st(&mut couple_out, g, cpl);
            }
        },
    );
    zero_tail(&mut s.act_lab_force1, n + 1);
    let nv = n - 1;
    with_groups::<N, _>(
        nv,
        #[inline(always)]
        |gs| {
            let (c0, c1) = (gs.views(&s.act_couple, 0), gs.views(&s.act_couple, 1));
            let kappa = gs.views(&s.kappa1, 1);
            let d0 = gs.view(&c.d0, 0);
            let mut cv_out = gs.views_mut(&mut s.act_voronoi_couple1, 1);
            let mut bt_out = gs.views_mut(&mut s.act_bend_twist1, 1);
            let half = V::splat(0.5);
            let other_couple = other.map(|o| Aos::new(&o.couple, Vec3::ZERO));
            for g in gs.iter() {
                let mut cv = scale3(add3(ld::<V, 3, N>(&c0, g), ld(&c1, g)), half);
                if let Some(o) = &other_couple {
                    cv = add3(cv, V::load_vec3(o.at(g)));
                }
                let bt = scale3(cross(ld::<V, 3, N>(&kappa, g), cv), d0.ld(g));
                st(&mut cv_out, g, cv);
                st(&mut bt_out, g, bt);
            }
        },
    );
    zero_tail(&mut s.act_voronoi_couple1, nv + 1);
    zero_tail(&mut s.act_bend_twist1, nv + 1);
}

struct Kick<'a> {
    dt: f64,
    half: f64,
    /// Loads of forcings and legacy dampers, if any.
    loads: Option<&'a ExternalLoads>,
    /// The sum of the model's gravity forcings, if any (`F_j += m_j g`).
    gravity: Option<Vec3>,
    /// Whether the actuator pass ran.
    actuated: bool,
}

/// Pass 4, assembly, kick, dampers and the second half drift (`_compute_internal_forces`,
/// `_compute_internal_torques`, `_update_accelerations`, `overload_operator_dynamic_numba`,
/// `AnalyticalLinearDamper`, `overload_operator_kinematic_numba`; `models.md` §3.3–3.8):
/// ```text
/// F_int = Δʰ(Qᵀ n_L/e),   τ_int = Δʰ(m_L/e_v³) + Aʰ((κ × m_L) D0/e_v³) + element terms
/// F_ext = m g + forcings + Δʰ(Qᵀ f),   τ_ext = forcings + Δʰ(C) + Aʰ((κ × C) D0) + (ν × f) l0
/// a = (F_int + F_ext)/m,   α = e J⁻¹(τ_int + τ_ext)
/// v ← c_t (v + dt a),   ω ← c_r^e (ω + dt α),   x ← x + ½dt v,   Q ← exp(−½dt [ω]×) Q
/// ```
/// node `j` and element `k = j` in the same group, so that the state is read and written
/// once. Writes the rod's state and `internal_forces`, `internal_torques`.
#[inline(always)]
fn kick_drift<V: Lanes<N>, const N: usize>(
    rod: &mut Rod,
    s: &mut Scratch,
    damping: &FastDamping,
    kick: Kick,
) {
    let n = rod.elements();
    let c = &rod.constants.soa;
    let f = &mut rod.fields;
    with_groups::<N, _>(
        n + 1,
        #[inline(always)]
        |gs| {
            let lab = Shifted::new(gs.views(&s.lab_stress1, 1), gs.views(&s.lab_stress1, 0));
            let sc = Shifted::new(
                gs.views(&s.scaled_couple1, 1),
                gs.views(&s.scaled_couple1, 0),
            );
            let bt = Shifted::new(gs.views(&s.bend_twist1, 1), gs.views(&s.bend_twist1, 0));
            let te = gs.views(&s.element_torque, 0);
            let alab = Shifted::new(
                gs.views(&s.act_lab_force1, 1),
                gs.views(&s.act_lab_force1, 0),
            );
            let acv = Shifted::new(
                gs.views(&s.act_voronoi_couple1, 1),
                gs.views(&s.act_voronoi_couple1, 0),
            );
            let abt = Shifted::new(
                gs.views(&s.act_bend_twist1, 1),
                gs.views(&s.act_bend_twist1, 0),
            );
            let ate = gs.views(&s.act_element_torque, 0);
            let (xm, vs) = (gs.views(&s.x, 0), gs.views(&s.v, 0));
            let (qm, ws) = (gs.views(&s.q, 0), gs.views(&s.w, 0));
            let e = gs.view(&s.e, 0);
            let im = gs.view(&c.inv_mass, 0);
            let mass = gs.view(&c.mass, 0);
            let gravity = kick.gravity.map(|g| g.0.map(V::splat));
            let ij = gs.views(&c.inv_inertia, 0);
            let mut acc = gs.views_mut(&mut s.acceleration, 0);
            let mut alpha = gs.views_mut(&mut s.alpha, 0);
            let mut fext_out = gs.views_mut(&mut s.ext_force, 0);
            let mut text_out = gs.views_mut(&mut s.ext_torque, 0);
            let external = kick.loads.is_some() || kick.actuated || kick.gravity.is_some();
            let ct_node = match &damping.translational {
                Some(Translational::PerNode(c)) => Some(gs.view(c, 0)),
                _ => None,
            };
            let ct_uniform = match damping.translational {
                Some(Translational::Uniform(c)) => Some(V::splat(c)),
                _ => None,
            };
            let powered = damping
                .powered
                .as_ref()
                .map(|(c, l, share)| (gs.views(c, 0), gs.views(l, 0), *share));
            let plain = damping.plain.as_ref().map(|c| gs.views(c, 0));
            let (dt, half) = (V::splat(kick.dt), V::splat(kick.half));
            let zero = V::splat(0.0);
            let mut forces_f = AosMut::new(&mut f.internal_forces, Vec3::ZERO);
            let mut torques_f = AosMut::new(&mut f.internal_torques, Vec3::ZERO);
            let mut pos = AosMut::new(&mut rod.position, Vec3::ZERO);
            let mut vel = AosMut::new(&mut rod.velocity, Vec3::ZERO);
            let mut omega = AosMut::new(&mut rod.omega, Vec3::ZERO);
            let mut dirs = AosMut::new(&mut rod.material_from_lab, Mat3::IDENTITY);
            let ext_forces = kick.loads.map(|l| Aos::new(&l.forces, Vec3::ZERO));
            let ext_torques = kick.loads.map(|l| Aos::new(&l.torques, Vec3::ZERO));
            for g in gs.iter() {
                // nodes
                let fint = lab.difference::<V>(g);
                V::store_vec3(fint, forces_f.at(g));
                let mut fext = [zero; 3];
                if let Some(l) = &ext_forces {
                    fext = V::load_vec3(l.at(g));
                }
                if kick.actuated {
                    fext = add3(fext, alab.difference(g));
                }
                if let Some(grav) = gravity {
                    let m = mass.ld::<V>(g);
                    fext = core::array::from_fn(|a| grav[a].mul_add(m, fext[a]));
                }
                if external {
                    st(&mut fext_out, g, fext);
                }
                let a = scale3(add3(fint, fext), im.ld(g));
                st(&mut acc, g, a);
                let v0 = ld::<V, 3, N>(&vs, g);
                let mut v: [V; 3] = core::array::from_fn(|i| a[i].mul_add(dt, v0[i]));
                if let Some(c) = ct_uniform {
                    v = scale3(v, c);
                }
                if let Some(c) = &ct_node {
                    v = scale3(v, c.ld(g));
                }
                let x0 = ld::<V, 3, N>(&xm, g);
                let x = core::array::from_fn(|i| v[i].mul_add(half, x0[i]));
                V::store_vec3(v, vel.at(g));
                V::store_vec3(x, pos.at(g));
                if g.first() >= n {
                    continue;
                }
                // elements
                let tint = add3(add3(sc.difference(g), bt.trapezoid(g)), ld(&te, g));
                V::store_vec3(tint, torques_f.at(g));
                let mut text = [zero; 3];
                if let Some(l) = &ext_torques {
                    text = V::load_vec3(l.at(g));
                }
                if kick.actuated {
                    let act = add3(add3(acv.difference(g), abt.trapezoid(g)), ld(&ate, g));
                    text = add3(text, act);
                }
                if external {
                    st(&mut text_out, g, text);
                }
                let ek = e.ld::<V>(g);
                let ijk = ld::<V, 3, N>(&ij, g);
                let tau = add3(tint, text);
                let al: [V; 3] = core::array::from_fn(|i| ijk[i] * tau[i] * ek);
                st(&mut alpha, g, al);
                let w0 = ld::<V, 3, N>(&ws, g);
                let mut w: [V; 3] = core::array::from_fn(|i| al[i].mul_add(dt, w0[i]));
                if let Some((c, l, share)) = &powered {
                    // (padding lanes have e = 1: inert)
                    let (c, l) = (ld::<V, 3, N>(c, g), ld::<V, 3, N>(l, g));
                    let f0 = pow_near_one(c[0], l[0], ek);
                    // the two bending axes of a round section share their coefficient
                    let f1 = if *share {
                        f0
                    } else {
                        pow_near_one(c[1], l[1], ek)
                    };
                    let f2 = pow_near_one(c[2], l[2], ek);
                    w = [w[0] * f0, w[1] * f1, w[2] * f2];
                }
                if let Some(c) = &plain {
                    let c = ld::<V, 3, N>(c, g);
                    w = [w[0] * c[0], w[1] * c[1], w[2] * c[2]];
                }
                let q = rotate(kick.half, w, &ld::<V, 9, N>(&qm, g));
                V::store_vec3(w, omega.at(g));
                V::store_mat3(&q, dirs.at(g));
            }
        },
    );
}
