//! The [`Fidelity::Fast`](crate::Fidelity) step: PyElastica's position-Verlet step
//! (docs/models.md §3.2–3.8, the same equations as [`internal_forces`](crate::internal_forces)
//! and [`Stepper`](crate::Stepper) document) restructured for speed.
//!
//! # Why it is laid out this way
//!
//! PyElastica evaluates the step as some thirty whole-array operations (lengths, tangents,
//! dilatations, σ, κ, stresses, the `Δʰ`/`Aʰ` operators, each torque term, the kick, each
//! damper, each actuator…), each a pass over memory. Here the step is seven stages, each
//! evaluating everything that lives on one grid at once, on four or eight elements per
//! instruction ([`Lanes`], chosen at run time):
//!
//! ```text
//! nodes        x += ½dt v,  clamp                                      (nodes)
//! rotations    Q ← exp(−½dt[ω]×) Q,  clamp                             (elements)
//! elements     l, t, r, e, σ, n_L, Qᵀn_L/e, ė, and the element torque terms
//!              (Qt × n_L) l0 + (Jω/e) × ω + (Jω/e) ė/e                 (elements)
//! voronoi      κ, m_L, e_v, m_L/e_v³, (κ × m_L) D0/e_v³                (Voronoi points)
//! chambers     all FREE chambers summed: f_k, c_k, Qᵀf, (ν × f) l0     (elements)
//! couples      C_i, (κ × C) D0  (the load operator is linear in (f, C): applied once
//!              to the sums)                                            (Voronoi points)
//! kick         Δʰ, Aʰ, external loads, a = F/m, α = e J⁻¹ τ, v += dt a, ω += dt α,
//!              dampers, x += ½dt v, Q ← exp(−½dt[ω]×) Q                (nodes, elements)
//! ```
//!
//! and the stages run block by block, each a few groups behind the one it reads from
//! ([`stages`]), so that the data stays in the L1 cache from stage to stage. Between
//! stages the data lives in structure-of-arrays scratch ([`soa`]); the rod's own state
//! (array-of-structures, public) is read once and written once, and the
//! [`RodFields`](crate::RodFields) are written as they are computed. Per-rod constants
//! (reciprocals of masses, inertias, lengths) are made once ([`soa::SoaConstants`]). The
//! drift rotation and the curvature use series without `sqrt`, divisions or libm
//! ([`kernels`]), and multiplications by reciprocals replace PyElastica's divisions: every
//! result differs from PyElastica's (and [`Fidelity::Exact`](crate::Fidelity)) at round-off
//! only, which the reference tests bound.
//!
//! Forcings and actuators other than gravity and the FREE chambers run through their traits
//! on the rod's array-of-structures state and fields, which are then complete at the middle
//! of the step as the traits expect: the stages before and after them run pass by pass.
//!
//! The lanes are AVX-512F (eight per value) or AVX2 + FMA (four) when the CPU has them,
//! portable `[f64; 4]` otherwise, detected once; the environment variable
//! `FASTROD_SIM_SIMD=avx2` or `=portable` selects a narrower set (for testing the
//! fallbacks, and for profilers such as valgrind, which do not run AVX-512).

pub(crate) mod kernels;
pub(crate) mod muscles;
pub(crate) mod soa;
mod stages;

use std::sync::OnceLock;

use fastrod_core::Vec3;

use crate::actuators::InternalStress;
use crate::damping::Damper;
use crate::forcing::ExternalLoads;
use crate::forcing::WaterDrag;
use crate::model::Model;
use crate::rod::Rod;
use crate::simd::{Lanes, Portable};

use soa::{Buf, Field, Scratch, with_groups};
use stages::{Acting, Stages};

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
            let avx2 = fastrod_core::cpu::has_avx2_fma();
            let avx512 = fastrod_core::cpu::has_avx512f();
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

/// Whether the vectorised kernels may use AVX2 + FMA (the muscle kernel's dispatch).
pub(crate) fn has_avx2() -> bool {
    isa() != Isa::Portable
}

/// Water drag and legacy ν damping as the fluid stage applies them.
#[derive(Clone, Debug, Default)]
pub(crate) struct FastFluid {
    /// The drag of the step, if the model has one.
    drag: Option<WaterDrag>,
    /// `(ν_k, ν_t,k)` of the legacy dampers, summed (padded), if any.
    nu: Option<(Buf, Buf)>,
}

/// The muscle groups of a model as the fast step evaluates them.
#[derive(Clone, Debug)]
struct FastMuscles {
    set: muscles::MuscleSet,
    /// `(input index, group)` of every muscle group, in model order.
    inputs: Vec<usize>,
    /// Scratch for a group's `a_k = clamp(u p_k, 0, 1)` (n), handed to the muscle set.
    activation: Vec<f64>,
    /// The input each group's activation in the muscle set was made for.
    made_for: Vec<f64>,
    inv_dilatation: Vec<f64>,
    inv_voronoi_scale: Vec<f64>,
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
    fluid: FastFluid,
    muscles: Option<FastMuscles>,
    /// Whether the last step had external loads (else they were zero).
    had_external: bool,
}

impl FastStepper {
    pub(crate) fn new(rod: &Rod, dampers: &[Damper]) -> FastStepper {
        let n = rod.elements();
        let scratch = Scratch::new(n);
        let mut nu: Option<(Buf, Buf)> = None;
        for d in dampers {
            if let Damper::LegacyNu { nu: a, nu_t: b } = d {
                let (na, nb) = nu.get_or_insert_with(|| {
                    (Buf::new(scratch.padded, 0.0), Buf::new(scratch.padded, 0.0))
                });
                for k in 0..n {
                    na[k] += a[k];
                    nb[k] += b[k];
                }
            }
        }
        FastStepper {
            damping: FastDamping::new(dampers, n, scratch.padded),
            scratch,
            chambers: Vec::new(),
            fluid: FastFluid { drag: None, nu },
            muscles: None,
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
/// with the fast kernels: every field of [`RodFields`](crate::RodFields) from the rod's state.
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

#[inline(always)]
fn internal_forces_body<V: Lanes<N>, const N: usize>(rod: &mut Rod, s: &mut Scratch) {
    let nodes = rod.elements() + 1;
    let act = Acting {
        bc: None,
        loads: None,
        gravity: None,
        chambers: &[],
        stress: None,
        damping: None,
        actuated: false,
        mid_state: false,
        fluid: None,
        muscles: false,
    };
    with_groups::<N, _>(
        nodes,
        #[inline(always)]
        |gs| {
            // a drift of zero loads the state unchanged
            let mut st = Stages::<V, N>::new(gs, rod, s, 0.0, 0.0, act);
            st.strains_by_passes(gs);
            st.internal_loads_by_pass(gs);
        },
    );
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
    let mut muscle_inputs = false;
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
            None if a.as_muscle_group().is_some() => muscle_inputs |= u != 0.0,
            None => generic_actuators = true,
        }
    }
    let mut gravity = None::<Vec3>;
    let mut generic_forcings = false;
    fs.fluid.drag = None;
    for f in &model.forcings {
        if let Some(g) = f.as_gravity() {
            gravity = Some(gravity.unwrap_or(Vec3::ZERO) + g.acceleration);
        } else if let Some(d) = f.as_water_drag() {
            // the drag is linear in its coefficients: several add up to one
            fs.fluid.drag = Some(match fs.fluid.drag {
                None => *d,
                Some(e) => WaterDrag {
                    scale_per: e.scale_per + d.scale_per,
                    scale_tan: e.scale_tan + d.scale_tan,
                },
            });
        } else {
            generic_forcings = true;
        }
    }
    let fluid = fs.fluid.drag.is_some() || fs.fluid.nu.is_some();
    let generic_loads = generic_forcings;
    let mid_state = generic_forcings || generic_actuators;
    let actuated = !fs.chambers.is_empty() || generic_actuators || muscle_inputs;
    let n = rod.elements();
    if muscle_inputs && fs.muscles.is_none() {
        let groups = model.muscle_groups();
        fs.muscles = Some(FastMuscles {
            set: muscles::MuscleSet::new(&groups, n, true),
            inputs: model
                .actuators
                .iter()
                .enumerate()
                .filter(|(_, a)| a.as_muscle_group().is_some())
                .map(|(i, _)| i)
                .collect(),
            activation: vec![0.0; n],
            made_for: vec![f64::NAN; groups.len()],
            inv_dilatation: vec![0.0; n],
            inv_voronoi_scale: vec![0.0; n - 1],
        });
    }

    let nodes = rod.elements() + 1;
    let bc = model.boundary.as_ref();
    let act = |loads, stress| Acting {
        bc,
        loads,
        gravity,
        chambers: &fs.chambers,
        stress,
        damping: Some(&fs.damping),
        actuated,
        mid_state,
        fluid: fluid.then_some(&fs.fluid),
        muscles: muscle_inputs,
    };
    let s = &mut fs.scratch;
    if muscle_inputs {
        // the muscles read complete strains: drifts and strains, the muscle kernel, kick
        with_groups::<N, _>(
            nodes,
            #[inline(always)]
            |gs| Stages::<V, N>::new(gs, rod, s, half, dt, act(None, None)).strains_by_passes(gs),
        );
        let m = fs.muscles.as_mut().expect("made above");
        for (g, &i) in m.inputs.iter().enumerate() {
            let u = inputs[i];
            if m.made_for[g] != u {
                let group = model.actuators[i]
                    .as_muscle_group()
                    .expect("a muscle group");
                for (a, p) in m.activation.iter_mut().zip(&group.activation) {
                    *a = (u * p).clamp(0.0, 1.0);
                }
                m.set.set_activation(g, &m.activation);
                m.made_for[g] = u;
            }
        }
        let d0 = rod.rest_voronoi_lengths();
        for (ie, e) in m.inv_dilatation.iter_mut().zip(&s.e[..n]) {
            *ie = 1.0 / e;
        }
        for ((iv, d), ev) in m
            .inv_voronoi_scale
            .iter_mut()
            .zip(d0)
            .zip(&rod.fields.voronoi_dilatation)
        {
            *iv = 1.0 / (d * ev);
        }
        for a in 0..3 {
            s.muscle_force[a][..n].fill(0.0);
            s.muscle_couple[a][..n].fill(0.0);
        }
        let soa::Scratch {
            sigma,
            kappa1,
            radius,
            muscle_force,
            muscle_couple,
            ..
        } = &mut *s;
        let geo = muscles::SoaGeometry {
            sigma: sigma.each_ref().map(|v| &v[..n]),
            kappa: kappa1.each_ref().map(|v| &v[1..n]),
            radius: &radius[..n],
            inv_dilatation: &m.inv_dilatation,
            inv_voronoi_scale: &m.inv_voronoi_scale,
        };
        m.set.add_loads(
            &geo,
            muscle_force.each_mut().map(|v| &mut v[..]),
            muscle_couple.each_mut().map(|v| &mut v[..]),
        );
    }
    if muscle_inputs && !generic_loads && !generic_actuators {
        with_groups::<N, _>(
            nodes,
            #[inline(always)]
            |gs| Stages::<V, N>::new(gs, rod, s, half, dt, act(None, None)).kick_by_passes(gs),
        );
    } else if !generic_loads && !generic_actuators {
        // everything in one loop over the groups (see `stages`)
        with_groups::<N, _>(
            nodes,
            #[inline(always)]
            |gs| Stages::<V, N>::new(gs, rod, s, half, dt, act(None, None)).fused(gs),
        );
    } else {
        // the traits see the rod's fields (and, if `mid_state`, its mid-step pose) complete
        if !muscle_inputs {
            with_groups::<N, _>(
                nodes,
                #[inline(always)]
                |gs| {
                    Stages::<V, N>::new(gs, rod, s, half, dt, act(None, None)).strains_by_passes(gs)
                },
            );
        }
        if generic_loads {
            loads.clear();
            for forcing in &model.forcings {
                if forcing.as_gravity().is_none() && forcing.as_water_drag().is_none() {
                    forcing.apply(rod, t_mid, loads);
                }
            }
        }
        if generic_actuators {
            stress.clear();
            for (a, &u) in model.actuators.iter().zip(inputs) {
                if a.as_free_chamber().is_none() && a.as_muscle_group().is_none() {
                    a.add_internal_stress(rod, u, stress);
                }
            }
        }
        let (l, st) = (
            generic_loads.then_some(&*loads),
            generic_actuators.then_some(&*stress),
        );
        with_groups::<N, _>(
            nodes,
            #[inline(always)]
            |gs| Stages::<V, N>::new(gs, rod, s, half, dt, act(l, st)).kick_by_passes(gs),
        );
    }
    fs.had_external = generic_loads || actuated || fluid || gravity.is_some();
    let _ = dampers; // legacy ν dampers act in the fluid stage
    if let Some(bc) = bc {
        // constrain_rates before the dampers and the drift, which then leave v_0 = ω_0 = 0
        // and x_0, Q_0 unchanged: the same as constraining at the end
        rod.velocity[0] = Vec3::ZERO;
        rod.omega[0] = Vec3::ZERO;
        bc.constrain_values(rod);
    }
    t_mid + half
}

#[cfg(test)]
mod tests {
    use fastrod_core::arm::{ArmSpec, BaseSpec, CrossSectionSpec, MarkersSpec, MaterialSpec};
    use fastrod_core::{Arm, StrainMask, Vec3};

    use crate::{
        Damping, Fidelity, Gravity, Model, OneEndFixed, Rod, Stepper, UniformInternalCouple,
        br2_chambers,
    };

    fn arm(n: usize) -> Arm {
        Arm::from_spec(ArmSpec {
            name: "test".into(),
            elements: n,
            length: 0.05 * n as f64,
            rest_lengths: None,
            cross_section: CrossSectionSpec {
                radius: Some(0.01),
                ..Default::default()
            },
            material: MaterialSpec {
                youngs_modulus: 1e6,
                shear_modulus: 1e6 / 3.0,
                density: 1000.0,
                shear_factor: 27.0 / 28.0,
            },
            stiffness: None,
            rest_strain: None,
            base: BaseSpec {
                position: Vec3::ZERO,
                d1: Vec3::X,
                d3: Vec3::new(0.0, 0.0, -1.0),
            },
            markers: MarkersSpec {
                arc_lengths: vec![0.05 * n as f64],
            },
            free_strains: StrainMask::ALL,
            reconstruction: Default::default(),
        })
        .expect("valid arm")
    }

    /// The fast step against the exact one on rods whose element, node and Voronoi counts
    /// leave partial last groups of every size, in both stage orders (fused; pass by pass
    /// for a generic actuator), with gravity, the old-protocol damper and chambers.
    #[test]
    fn fast_step_follows_the_exact_one_for_any_rod_size() {
        for n in [2, 3, 4, 5, 6, 7, 8, 9, 12, 15, 16, 17] {
            for generic in [false, true] {
                let mut rod = Rod::new(&arm(n));
                for (k, w) in rod.omega.iter_mut().enumerate() {
                    *w = Vec3::new(3.0 * (k as f64 + 1.0).sin(), 2.0, -1.5);
                }
                for (j, v) in rod.velocity.iter_mut().enumerate() {
                    *v = Vec3::new(0.1 * j as f64, -0.05, 0.02);
                }
                let mut actuators: Vec<Box<dyn crate::Actuator>> = br2_chambers()
                    .into_iter()
                    .map(|c| Box::new(c) as Box<dyn crate::Actuator>)
                    .collect();
                if generic {
                    actuators.push(Box::new(UniformInternalCouple {
                        name: "couple".into(),
                        couple: Vec3::new(1e-4, -2e-4, 5e-5),
                    }));
                }
                let inputs: Vec<f64> = (0..actuators.len()).map(|i| 5.0 + i as f64).collect();
                let model = Model {
                    boundary: Some(OneEndFixed::at_base_of(&rod)),
                    forcings: vec![Box::new(Gravity {
                        acceleration: Vec3::new(0.0, 0.0, -9.80665),
                    })],
                    dampers: vec![Damping::DampingConstant {
                        damping_constant: 0.05,
                    }],
                    actuators,
                };
                let (mut fast, mut exact) = (rod.clone(), rod.clone());
                let mut sf = Stepper::new(&fast, &model, 1e-5);
                let mut se = Stepper::new(&exact, &model, 1e-5).with_fidelity(Fidelity::Exact);
                let (mut tf, mut te) = (0.0, 0.0);
                for _ in 0..300 {
                    tf = sf.step(&mut fast, &model, &inputs, tf);
                    te = se.step(&mut exact, &model, &inputs, te);
                }
                assert_eq!(tf, te);
                let scale = 0.05 * n as f64;
                let moved = fast
                    .position
                    .iter()
                    .zip(&rod.position)
                    .map(|(a, b)| (*a - *b).max_abs())
                    .fold(0.0, f64::max);
                assert!(moved > 1e-6 * scale, "n = {n}: the rod moves ({moved:e} m)");
                let off = fast
                    .position
                    .iter()
                    .zip(&exact.position)
                    .map(|(a, b)| (*a - *b).max_abs())
                    .fold(0.0, f64::max);
                println!(
                    "n = {n:2}, generic = {generic}: moved {moved:.1e} m, fast − exact {off:.1e} m"
                );
                for (a, b) in fast.position.iter().zip(&exact.position) {
                    assert!(
                        (*a - *b).max_abs() < 1e-12 * scale,
                        "n = {n}, generic = {generic}: {a:?} vs {b:?}"
                    );
                }
                for (a, b) in fast.omega.iter().zip(&exact.omega) {
                    let s = b.max_abs().max(1.0);
                    assert!((*a - *b).max_abs() < 1e-9 * s, "n = {n}: ω {a:?} vs {b:?}");
                }
                let fields = [
                    (&fast.fields.kappa, &exact.fields.kappa),
                    (
                        &fast.fields.internal_torques,
                        &exact.fields.internal_torques,
                    ),
                    (&fast.fields.internal_forces, &exact.fields.internal_forces),
                ];
                for (f, e) in fields {
                    let s = e.iter().map(|v| v.max_abs()).fold(1e-12, f64::max);
                    for (a, b) in f.iter().zip(e) {
                        assert!((*a - *b).max_abs() < 1e-8 * s, "n = {n}: {a:?} vs {b:?}");
                    }
                }
                let (la, le) = (sf.loads(), se.loads());
                for (a, b) in la.forces.iter().zip(&le.forces) {
                    assert!((*a - *b).max_abs() < 1e-9, "n = {n}: loads {a:?} vs {b:?}");
                }
            }
        }
    }
}
