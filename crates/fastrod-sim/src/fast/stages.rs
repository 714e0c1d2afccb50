//! The stages of the fast step, one group of `N` elements (nodes, Voronoi points) at a time,
//! and the two orders they run in ([`Stages::fused`], or [`Stages::strains_by_passes`] and
//! [`Stages::kick_by_passes`]).
//!
//! A stage reads the outputs of earlier stages at its own group and at neighbouring ones
//! (`k + 1` for the elements' nodes and the Voronoi points' elements, `k − 1` for the
//! staggered-grid operators), through the structure-of-arrays scratch. In the fused order
//! every stage runs a fixed number of groups behind the one it depends on, so that each
//! value is read a few groups after it was written, while it is still in the L1 cache: the
//! step streams its data once instead of once per pass (measured: the passes ran 20–30 %
//! faster on data already in L1; the fused order gained 7–10 % with AVX-512 and about
//! nothing with AVX2). The stages that the traits of generic forcings and actuators need
//! complete fields for run pass by pass instead.

use core::marker::PhantomData;

use fastrod_core::{Mat3, Vec3};

use super::kernels::{cross, dot, mat_t_vec, mat_vec, pow_near_one, rotate, row, theta_over_sin};
use super::soa::{
    Aos, AosMut, Arr, G, Groups, Scratch, SoaConstants, View, keep, ld, lda, lda1, sta, sta1,
};
use super::{Chamber, FastDamping, FastFluid, Translational, add3, dot_unfused, scale3, sub3};
use crate::actuators::InternalStress;
use crate::boundary::OneEndFixed;
use crate::forcing::ExternalLoads;
use crate::rod::{Rod, RodFields};
use crate::simd::Lanes;

/// What acts in a step besides the rod's elasticity, as the stages see it.
pub(super) struct Acting<'a> {
    /// The clamp.
    pub(super) bc: Option<&'a OneEndFixed>,
    /// Loads of forcings and legacy dampers (evaluated through their traits), if any.
    pub(super) loads: Option<&'a ExternalLoads>,
    /// The sum of the gravity forcings, if any.
    pub(super) gravity: Option<Vec3>,
    /// The FREE chambers with a non-zero input.
    pub(super) chambers: &'a [Chamber],
    /// The stress of other actuators (evaluated through their trait), if any.
    pub(super) stress: Option<&'a InternalStress>,
    /// The analytical dampers.
    pub(super) damping: Option<&'a FastDamping>,
    /// Whether the actuator stages run (chambers or other actuators).
    pub(super) actuated: bool,
    /// Whether the mid-step `x`, `Q` are written to the rod (for the traits).
    pub(super) mid_state: bool,
    /// Water drag and legacy ν damping, if any.
    pub(super) fluid: Option<&'a FastFluid>,
    /// Whether the scratch holds muscle loads (`muscle_force`, `muscle_couple`).
    pub(super) muscles: bool,
}

/// Every array the stages of one step touch, as views of one group loop `'id` (the node
/// groups; elements and Voronoi points use the first groups of it).
pub(super) struct Stages<'a, 'id, V: Lanes<N>, const N: usize> {
    n: usize,
    groups: [usize; 3],
    h: f64,
    dt: f64,
    act: Acting<'a>,
    // the rod's state and fields (array of structures)
    pos: AosMut<'a, Vec3, N>,
    vel: AosMut<'a, Vec3, N>,
    dirs: AosMut<'a, Mat3, N>,
    omega: AosMut<'a, Vec3, N>,
    lengths: AosMut<'a, f64, N>,
    tangents: AosMut<'a, Vec3, N>,
    radius: AosMut<'a, f64, N>,
    dilatation: AosMut<'a, f64, N>,
    dilatation_rate: AosMut<'a, f64, N>,
    sigma_f: AosMut<'a, Vec3, N>,
    stress_f: AosMut<'a, Vec3, N>,
    kappa_f: AosMut<'a, Vec3, N>,
    couple_f: AosMut<'a, Vec3, N>,
    voronoi_dilatation: AosMut<'a, f64, N>,
    forces_f: AosMut<'a, Vec3, N>,
    torques_f: AosMut<'a, Vec3, N>,
    ext_forces: Option<Aos<'a, Vec3, N>>,
    ext_torques: Option<Aos<'a, Vec3, N>>,
    other_force: Option<Aos<'a, Vec3, N>>,
    other_couple: Option<Aos<'a, Vec3, N>>,
    // scratch
    x: [Arr<'a, 'id, N>; 3],
    v: [Arr<'a, 'id, N>; 3],
    q: [Arr<'a, 'id, N>; 9],
    w: [Arr<'a, 'id, N>; 3],
    l: Arr<'a, 'id, N>,
    e: Arr<'a, 'id, N>,
    sigma: [Arr<'a, 'id, N>; 3],
    lab1: [Arr<'a, 'id, N>; 3],
    te: [Arr<'a, 'id, N>; 3],
    kappa1: [Arr<'a, 'id, N>; 3],
    sc1: [Arr<'a, 'id, N>; 3],
    bt1: [Arr<'a, 'id, N>; 3],
    act_c: [Arr<'a, 'id, N>; 3],
    act_lab1: [Arr<'a, 'id, N>; 3],
    act_te: [Arr<'a, 'id, N>; 3],
    act_cv1: [Arr<'a, 'id, N>; 3],
    act_bt1: [Arr<'a, 'id, N>; 3],
    acc: [Arr<'a, 'id, N>; 3],
    alpha: [Arr<'a, 'id, N>; 3],
    fext: [Arr<'a, 'id, N>; 3],
    text: [Arr<'a, 'id, N>; 3],
    rad: Arr<'a, 'id, N>,
    mf: [Arr<'a, 'id, N>; 3],
    mc: [Arr<'a, 'id, N>; 3],
    ff1: [Arr<'a, 'id, N>; 3],
    ft: [Arr<'a, 'id, N>; 3],
    nu: Option<(View<'a, 'id, N>, View<'a, 'id, N>)>,
    // constants
    l0: View<'a, 'id, N>,
    il0: View<'a, 'id, N>,
    vpi: View<'a, 'id, N>,
    shear: [View<'a, 'id, N>; 3],
    sigma0: Option<[View<'a, 'id, N>; 3]>,
    inertia: [View<'a, 'id, N>; 3],
    inv_inertia: [View<'a, 'id, N>; 3],
    d0: View<'a, 'id, N>,
    id0: View<'a, 'id, N>,
    hid0: View<'a, 'id, N>,
    bend: [View<'a, 'id, N>; 3],
    kappa0: Option<[View<'a, 'id, N>; 3]>,
    mass: View<'a, 'id, N>,
    inv_mass: View<'a, 'id, N>,
    ct_node: Option<View<'a, 'id, N>>,
    ct_uniform: Option<f64>,
    powered: Option<([View<'a, 'id, N>; 3], [View<'a, 'id, N>; 3], bool)>,
    plain: Option<[View<'a, 'id, N>; 3]>,
    _lanes: PhantomData<V>,
}

impl<'a, 'id, V: Lanes<N>, const N: usize> Stages<'a, 'id, V, N> {
    /// The views of `rod` (its state, fields and constants) and `s` for the loop `gs` over
    /// the node groups, for a drift of `h` and a kick of `dt`.
    #[inline(always)]
    pub(super) fn new(
        gs: Groups<'id, N>,
        rod: &'a mut Rod,
        s: &'a mut Scratch,
        h: f64,
        dt: f64,
        act: Acting<'a>,
    ) -> Self {
        let Rod {
            constants,
            position,
            velocity,
            material_from_lab,
            omega,
            fields,
        } = rod;
        let c: &'a SoaConstants = &constants.soa;
        let n = c.elements;
        assert_eq!(
            gs.count(),
            (n + 1).div_ceil(N),
            "the loop over the node groups"
        );
        let RodFields {
            lengths,
            tangents,
            radius,
            dilatation,
            voronoi_dilatation,
            dilatation_rate,
            sigma,
            kappa,
            internal_stress,
            internal_couple,
            internal_forces,
            internal_torques,
            ..
        } = fields;
        let Scratch {
            x,
            v,
            q,
            w,
            l,
            e,
            sigma: sigma_s,
            lab_stress1,
            element_torque,
            kappa1,
            scaled_couple1,
            bend_twist1,
            act_couple,
            act_lab_force1,
            act_element_torque,
            act_voronoi_couple1,
            act_bend_twist1,
            acceleration,
            alpha,
            ext_force,
            ext_torque,
            radius: rad_s,
            muscle_force,
            muscle_couple,
            fluid_force1,
            fluid_torque,
            ..
        } = s;
        let damping = act.damping;
        let (ct_node, ct_uniform) = match damping.and_then(|d| d.translational.as_ref()) {
            Some(Translational::PerNode(c)) => (Some(gs.view(c, 0)), None),
            Some(Translational::Uniform(c)) => (None, Some(*c)),
            None => (None, None),
        };
        Stages {
            n,
            groups: [(n + 1).div_ceil(N), n.div_ceil(N), (n - 1).div_ceil(N)],
            h,
            dt,
            pos: AosMut::new(position, Vec3::ZERO),
            vel: AosMut::new(velocity, Vec3::ZERO),
            dirs: AosMut::new(material_from_lab, Mat3::IDENTITY),
            omega: AosMut::new(omega, Vec3::ZERO),
            lengths: AosMut::output(lengths, 0.0),
            tangents: AosMut::output(tangents, Vec3::ZERO),
            radius: AosMut::output(radius, 0.0),
            dilatation: AosMut::output(dilatation, 0.0),
            dilatation_rate: AosMut::output(dilatation_rate, 0.0),
            sigma_f: AosMut::output(sigma, Vec3::ZERO),
            stress_f: AosMut::output(internal_stress, Vec3::ZERO),
            kappa_f: AosMut::output(kappa, Vec3::ZERO),
            couple_f: AosMut::output(internal_couple, Vec3::ZERO),
            voronoi_dilatation: AosMut::output(voronoi_dilatation, 0.0),
            forces_f: AosMut::output(internal_forces, Vec3::ZERO),
            torques_f: AosMut::output(internal_torques, Vec3::ZERO),
            ext_forces: act.loads.map(|l| Aos::new(&l.forces, Vec3::ZERO)),
            ext_torques: act.loads.map(|l| Aos::new(&l.torques, Vec3::ZERO)),
            other_force: act.stress.map(|s| Aos::new(&s.force, Vec3::ZERO)),
            other_couple: act.stress.map(|s| Aos::new(&s.couple, Vec3::ZERO)),
            x: gs.arrs(x),
            v: gs.arrs(v),
            q: gs.arrs(q),
            w: gs.arrs(w),
            l: gs.arr(l),
            e: gs.arr(e),
            sigma: gs.arrs(sigma_s),
            lab1: gs.arrs(lab_stress1),
            te: gs.arrs(element_torque),
            kappa1: gs.arrs(kappa1),
            sc1: gs.arrs(scaled_couple1),
            bt1: gs.arrs(bend_twist1),
            act_c: gs.arrs(act_couple),
            act_lab1: gs.arrs(act_lab_force1),
            act_te: gs.arrs(act_element_torque),
            act_cv1: gs.arrs(act_voronoi_couple1),
            act_bt1: gs.arrs(act_bend_twist1),
            acc: gs.arrs(acceleration),
            alpha: gs.arrs(alpha),
            fext: gs.arrs(ext_force),
            text: gs.arrs(ext_torque),
            rad: gs.arr(rad_s),
            mf: gs.arrs(muscle_force),
            mc: gs.arrs(muscle_couple),
            ff1: gs.arrs(fluid_force1),
            ft: gs.arrs(fluid_torque),
            nu: act
                .fluid
                .and_then(|f| f.nu.as_ref())
                .map(|(a, b)| (gs.view(a, 0), gs.view(b, 0))),
            l0: gs.view(&c.l0, 0),
            il0: gs.view(&c.inv_l0, 0),
            vpi: gs.view(&c.volume_over_pi, 0),
            shear: gs.views(&c.shear, 0),
            sigma0: c.rest_sigma.as_ref().map(|r| gs.views(r, 0)),
            inertia: gs.views(&c.inertia, 0),
            inv_inertia: gs.views(&c.inv_inertia, 0),
            d0: gs.view(&c.d0, 0),
            id0: gs.view(&c.inv_d0, 0),
            hid0: gs.view(&c.half_inv_d0, 0),
            bend: gs.views(&c.bend, 0),
            kappa0: c.rest_kappa.as_ref().map(|r| gs.views(r, 0)),
            mass: gs.view(&c.mass, 0),
            inv_mass: gs.view(&c.inv_mass, 0),
            ct_node,
            ct_uniform,
            powered: damping
                .and_then(|d| d.powered.as_ref())
                .map(|(c, l, share)| (gs.views(c, 0), gs.views(l, 0), *share)),
            plain: damping
                .and_then(|d| d.plain.as_ref())
                .map(|c| gs.views(c, 0)),
            act,
            _lanes: PhantomData,
        }
    }

    /// Whether group `g` is one of the node (`grid` 0), element (1) or Voronoi (2) groups.
    #[inline(always)]
    fn has(&self, grid: usize, g: G<'id, N>) -> bool {
        g.index() < self.groups[grid]
    }

    /// Whether `g` is the last group of `grid`.
    #[inline(always)]
    fn last(&self, grid: usize, g: G<'id, N>) -> bool {
        g.index() + 1 == self.groups[grid]
    }

    /// The node drift (`overload_operator_kinematic_numba`, positions):
    /// ```text
    /// x_j ← x_j + h v_j,   then the clamp's constrain_values (x_0 ← x_0*)
    /// ```
    /// keeping `v` for the element and kick stages.
    #[inline(always)]
    pub(super) fn nodes(&mut self, g: G<'id, N>) {
        let x0 = V::load_vec3(self.pos.at(g));
        let v0 = V::load_vec3(self.vel.at(g));
        let hv = V::splat(self.h);
        let xm = core::array::from_fn(|a| v0[a].mul_add(hv, x0[a]));
        sta(&mut self.x, g, xm);
        sta(&mut self.v, g, v0);
        if self.act.mid_state {
            V::store_vec3(xm, self.pos.at(g));
        }
        if let (0, Some(bc)) = (g.index(), self.act.bc) {
            for a in 0..3 {
                self.x[a].set(0, bc.position[a]);
            }
            if self.act.mid_state {
                self.pos.at(g)[0] = bc.position;
            }
        }
    }

    /// The director drift (`overload_operator_kinematic_numba`, directors):
    /// ```text
    /// Q_k ← exp(−h [ω_k]×) Q_k,   then the clamp's constrain_values (Q_0 ← Q_0*)
    /// ```
    /// keeping `ω` for the element and kick stages.
    #[inline(always)]
    pub(super) fn rotations(&mut self, g: G<'id, N>) {
        let w0 = V::load_vec3(self.omega.at(g));
        let qm = rotate(self.h, w0, &V::load_mat3(self.dirs.at(g)));
        sta(&mut self.q, g, qm);
        sta(&mut self.w, g, w0);
        if self.act.mid_state {
            V::store_mat3(&qm, self.dirs.at(g));
        }
        if let (0, Some(bc)) = (g.index(), self.act.bc) {
            for e in 0..9 {
                self.q[e].set(0, bc.material_from_lab.0[e / 3][e % 3]);
            }
            if self.act.mid_state {
                self.dirs.at(g)[0] = bc.material_from_lab;
            }
        }
    }

    /// Everything on elements (`_compute_geometry_from_state`, `_compute_all_dilatations`,
    /// `_compute_dilatation_rate`, `_compute_shear_stretch_strains`,
    /// `_compute_internal_shear_stretch_stresses_from_model`, the element terms of
    /// `_compute_internal_torques`; docs/models.md §3.2–3.4):
    /// ```text
    /// l = |x_{k+1} − x_k| + 1e-14,  t = (x_{k+1} − x_k)/l,  r = √(V/(π l)),  e = l/l0
    /// σ = e Q t − e3,  n_L = S (σ − σ°),  Qᵀ n_L / e
    /// ė = (x_{k+1} − x_k)·(v_{k+1} − v_k)/(l l0)
    /// (Q t × n_L) l0 + (J ω/e) × ω + (J ω/e) ė/e
    /// ```
    /// (`ė` as one difference of differences: PyElastica's four dot products are the same
    /// sum, with their cancellation error.) Writes the element fields of the rod.
    #[inline(always)]
    pub(super) fn elements(&mut self, g: G<'id, N>) {
        let one = V::splat(1.0);
        let d = sub3(lda1::<V, 3, N>(&self.x, g), lda(&self.x, g));
        let dd = dot(d, d);
        let l = dd.sqrt() + V::splat(1e-14);
        let il = one / l;
        let t = scale3(d, il);
        let r = (self.vpi.ld::<V>(g) * il).sqrt();
        let (l0, il0) = (self.l0.ld::<V>(g), self.il0.ld::<V>(g));
        let e = l * il0;
        let ie = l0 * il;
        let qk = lda::<V, 9, N>(&self.q, g);
        let qt = mat_vec(&qk, t);
        let sigma = [e * qt[0], e * qt[1], e.mul_sub(qt[2], one)];
        let sh = ld::<V, 3, N>(&self.shear, g);
        let strain = match &self.sigma0 {
            Some(s0) => sub3(sigma, ld(s0, g)),
            None => sigma,
        };
        let nl: [V; 3] = core::array::from_fn(|a| sh[a] * strain[a]);
        let lab = scale3(mat_t_vec(&qk, nl), ie);
        let dv = sub3(lda1::<V, 3, N>(&self.v, g), lda(&self.v, g));
        let edot = dot(d, dv) * (ie * il0 * il0);
        let wk = lda::<V, 3, N>(&self.w, g);
        let j = ld::<V, 3, N>(&self.inertia, g);
        let jw: [V; 3] = core::array::from_fn(|a| j[a] * wk[a] * ie);
        let shear_couple = scale3(cross(qt, nl), l0);
        let transport = cross(jw, wk);
        let unsteady = edot * ie;
        let torque =
            core::array::from_fn(|a| jw[a].mul_add(unsteady, shear_couple[a] + transport[a]));

        self.l.st(g, l);
        self.e.st(g, e);
        self.rad.st(g, r);
        if self.act.actuated {
            sta(&mut self.sigma, g, sigma);
        }
        sta1(&mut self.lab1, g, lab);
        sta(&mut self.te, g, torque);
        l.store(self.lengths.at(g));
        V::store_vec3(t, self.tangents.at(g));
        r.store(self.radius.at(g));
        e.store(self.dilatation.at(g));
        edot.store(self.dilatation_rate.at(g));
        V::store_vec3(sigma, self.sigma_f.at(g));
        V::store_vec3(nl, self.stress_f.at(g));
        if self.last(1, g) {
            // padding lanes: e = 1 (inert in the damper power), Qᵀn/e past the last
            // element = 0 (Δʰ)
            self.e.fill_from(self.n, 1.0);
            for a in &mut self.lab1 {
                a.fill_from(self.n + 1, 0.0);
            }
        }
    }

    /// Everything on Voronoi points (`_compute_bending_twist_strains`,
    /// `_compute_internal_bending_twist_stresses_from_model`, the Voronoi terms of
    /// `_compute_internal_torques`; docs/models.md §3.2, §3.4):
    /// ```text
    /// v = (R₂₁ − R₁₂, R₀₂ − R₂₀, R₁₀ − R₀₁),  R = Q_{i+1} Q_iᵀ,  s² = (3 − tr R)/4 = sin²(θ/2)
    /// κ = −θ/(2 sin θ) v / D0,   m_L = B (κ − κ°),   e_v = (l_i + l_{i+1})/(2 D0)
    /// m_L/e_v³,   (κ × m_L) D0/e_v³
    /// ```
    /// with `θ/sin θ` from [`theta_over_sin`]. `v` is the difference of nearly equal
    /// products, whose round-off, relative to `κ`, is amplified by `1/θ`: its products are
    /// summed unfused in PyElastica's order, so that `κ` follows PyElastica's to round-off
    /// also on nearly straight rods (case d2). Writes the Voronoi fields of the rod.
    #[inline(always)]
    pub(super) fn voronoi(&mut self, g: G<'id, N>) {
        let a = lda1::<V, 9, N>(&self.q, g); // Q_{i+1}
        let b = lda::<V, 9, N>(&self.q, g); // Q_i
        let (a0, a1, a2) = (row(&a, 0), row(&a, 1), row(&a, 2));
        let (b0, b1, b2) = (row(&b, 0), row(&b, 1), row(&b, 2));
        let v = [
            dot_unfused(a2, b1) - dot_unfused(a1, b2),
            dot_unfused(a0, b2) - dot_unfused(a2, b0),
            dot_unfused(a1, b0) - dot_unfused(a0, b1),
        ];
        let trace = dot_unfused(a0, b0) + dot_unfused(a1, b1) + dot_unfused(a2, b2);
        // padding lanes (past the last Voronoi point) do not pick the series
        let s2 = keep(
            (V::splat(3.0) - trace) * V::splat(0.25),
            self.n - 1 - g.first(),
        );
        let factor = theta_over_sin(s2, trace) * (V::splat(-0.5) * self.id0.ld::<V>(g));
        let kappa = scale3(v, factor);
        let bk = ld::<V, 3, N>(&self.bend, g);
        let strain = match &self.kappa0 {
            Some(k0) => sub3(kappa, ld(k0, g)),
            None => kappa,
        };
        let m: [V; 3] = core::array::from_fn(|a| bk[a] * strain[a]);
        let ev = (self.l.ld::<V>(g) + self.l.ld1::<V>(g)) * self.hid0.ld::<V>(g);
        let inv_cube = V::splat(1.0) / (ev * ev * ev);
        let sc = scale3(m, inv_cube);
        let bt = scale3(cross(kappa, m), self.d0.ld::<V>(g) * inv_cube);

        if self.act.actuated {
            sta1(&mut self.kappa1, g, kappa);
        }
        sta1(&mut self.sc1, g, sc);
        sta1(&mut self.bt1, g, bt);
        V::store_vec3(kappa, self.kappa_f.at(g));
        V::store_vec3(m, self.couple_f.at(g));
        ev.store(self.voronoi_dilatation.at(g));
        if self.last(2, g) {
            // Δʰ and Aʰ read zeros before the first and past the last Voronoi point
            for a in self
                .kappa1
                .iter_mut()
                .chain(&mut self.sc1)
                .chain(&mut self.bt1)
            {
                a.fill_from(self.n, 0.0);
            }
        }
    }

    /// The actuators' internal stress per element and its element load terms (docs/models.md
    /// §1.2, §3.6; [`FreeChamber`](crate::FreeChamber),
    /// [`add_internal_stress_loads`](crate::actuators::add_internal_stress_loads)):
    /// ```text
    /// per chamber a:  ν_a,k = ν_k + ½(κ_{k−1} + κ_k) × r_a,  t_a = ν_a/|ν_a|
    ///                 f_k += k_f t_a,   c_k += r_a × (k_f t_a) + (0, 0, k_c t_a·e3)
    /// (+ other actuators' f);   then Qᵀ f,  (ν × f) l0
    /// ```
    /// (`κ_{−1} = κ_{n−1} = 0`). The load operator is linear in `(f, C)`, so summing the
    /// chambers first applies it once instead of once per chamber.
    #[inline(always)]
    pub(super) fn chambers(&mut self, g: G<'id, N>) {
        let (zero, one, half) = (V::splat(0.0), V::splat(1.0), V::splat(0.5));
        let sg = lda::<V, 3, N>(&self.sigma, g);
        let nu = [sg[0], sg[1], sg[2] + one];
        // (κ_{k−1} + κ_k) × r_a = 2 Aʰ(κ × r_a)_k
        let ks = add3(lda1::<V, 3, N>(&self.kappa1, g), lda(&self.kappa1, g));
        let mut f = [zero; 3];
        let mut cpl = [zero; 3];
        for ch in self.act.chambers {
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
        if let Some(o) = &self.other_force {
            f = add3(f, V::load_vec3(o.at(g)));
        }
        if self.act.muscles {
            f = add3(f, lda(&self.mf, g));
            cpl = add3(cpl, lda(&self.mc, g));
        }
        let qk = lda::<V, 9, N>(&self.q, g);
        sta1(&mut self.act_lab1, g, mat_t_vec(&qk, f));
        sta(&mut self.act_te, g, scale3(cross(nu, f), self.l0.ld(g)));
        sta(&mut self.act_c, g, cpl);
        if self.last(1, g) {
            for a in &mut self.act_lab1 {
                a.fill_from(self.n + 1, 0.0);
            }
        }
    }

    /// Water drag ([`WaterDrag`](crate::WaterDrag)) and PyElastica 0.2's legacy ν damping
    /// ([`Damping::LegacyNu`](crate::Damping)) per element, from the velocities at the
    /// start of the step and the mid-step pose (docs/models.md §2.1, §3.8):
    /// ```text
    /// v̄ = ½(v_k + v_{k+1}),  v_m = Q v̄,  P = 2 r l
    /// E_k = Qᵀ(−c⊥P|v_m1|v_m1, −c⊥P|v_m2|v_m2, −c∥πP|v_m3|v_m3) − ν_k v̄ l    (lab; Aʰ to the nodes)
    /// τ_k = −ν_t,k ω_k l                                                      (material)
    /// ```
    #[inline(always)]
    pub(super) fn fluid(&mut self, g: G<'id, N>) {
        let Some(fl) = self.act.fluid else {
            return;
        };
        let (zero, half) = (V::splat(0.0), V::splat(0.5));
        let vbar = scale3(add3(lda(&self.v, g), lda1::<V, 3, N>(&self.v, g)), half);
        let l = self.l.ld::<V>(g);
        let mut force = [zero; 3];
        if let Some(d) = fl.drag {
            let qk = lda::<V, 9, N>(&self.q, g);
            let vm = mat_vec(&qk, vbar);
            let pa = V::splat(2.0) * self.rad.ld::<V>(g) * l;
            let per = V::splat(d.scale_per) * pa;
            let tan = V::splat(d.scale_tan) * (pa * V::splat(core::f64::consts::PI));
            let fm = [
                -(per * (vm[0].abs() * vm[0])),
                -(per * (vm[1].abs() * vm[1])),
                -(tan * (vm[2].abs() * vm[2])),
            ];
            force = mat_t_vec(&qk, fm);
        }
        let mut torque = [zero; 3];
        if let Some((nu, nut)) = &self.nu {
            let c = nu.ld::<V>(g) * l;
            force = sub3(force, scale3(vbar, c));
            let w = lda::<V, 3, N>(&self.w, g);
            torque = scale3(w, -(nut.ld::<V>(g) * l));
        }
        sta1(&mut self.ff1, g, force);
        sta(&mut self.ft, g, torque);
        if self.last(1, g) {
            for a in &mut self.ff1 {
                a.fill_from(self.n + 1, 0.0);
            }
        }
    }

    /// The actuators' couples moved to the Voronoi points and their bend-twist term:
    /// ```text
    /// C_i = ½(c_i + c_{i+1})  (+ other actuators' C),   (κ_i × C_i) D0_i
    /// ```
    #[inline(always)]
    pub(super) fn couples(&mut self, g: G<'id, N>) {
        let mut cv = scale3(
            add3(lda::<V, 3, N>(&self.act_c, g), lda1(&self.act_c, g)),
            V::splat(0.5),
        );
        if let Some(o) = &self.other_couple {
            cv = add3(cv, V::load_vec3(o.at(g)));
        }
        let bt = scale3(cross(lda1::<V, 3, N>(&self.kappa1, g), cv), self.d0.ld(g));
        sta1(&mut self.act_cv1, g, cv);
        sta1(&mut self.act_bt1, g, bt);
        if self.last(2, g) {
            for a in self.act_cv1.iter_mut().chain(&mut self.act_bt1) {
                a.fill_from(self.n, 0.0);
            }
        }
    }

    /// `Δʰ(in)_j = in_j − in_{j−1}` of a shifted array (`operators::difference`; the zeros
    /// around it give the ends).
    #[inline(always)]
    fn difference(a: &[Arr<'a, 'id, N>; 3], g: G<'id, N>) -> [V; 3] {
        sub3(lda1(a, g), lda(a, g))
    }

    /// `Aʰ(in)_j = ½(in_j + in_{j−1})` of a shifted array (`operators::trapezoid`).
    #[inline(always)]
    fn trapezoid(a: &[Arr<'a, 'id, N>; 3], g: G<'id, N>) -> [V; 3] {
        scale3(add3(lda1(a, g), lda(a, g)), V::splat(0.5))
    }

    /// The internal loads only (no kick): `F_int = Δʰ(Qᵀ n_L/e)` and `τ_int` into the rod's
    /// fields.
    #[inline(always)]
    pub(super) fn internal_loads(&mut self, g: G<'id, N>) {
        V::store_vec3(Self::difference(&self.lab1, g), self.forces_f.at(g));
        if g.first() < self.n {
            let tint = add3(
                add3(
                    Self::difference(&self.sc1, g),
                    Self::trapezoid(&self.bt1, g),
                ),
                lda(&self.te, g),
            );
            V::store_vec3(tint, self.torques_f.at(g));
        }
    }

    /// Assembly, kick, dampers and the second half drift (`_compute_internal_forces`,
    /// `_compute_internal_torques`, `_update_accelerations`,
    /// `overload_operator_dynamic_numba`, `AnalyticalLinearDamper`,
    /// `overload_operator_kinematic_numba`; docs/models.md §3.3–3.8):
    /// ```text
    /// F_int = Δʰ(Qᵀ n_L/e),   τ_int = Δʰ(m_L/e_v³) + Aʰ((κ × m_L) D0/e_v³) + element terms
    /// F_ext = m g + forcings + Δʰ(Qᵀ f),   τ_ext = forcings + Δʰ(C) + Aʰ((κ × C) D0) + (ν × f) l0
    /// a = (F_int + F_ext)/m,   α = e J⁻¹(τ_int + τ_ext)
    /// v ← c_t (v + dt a),   ω ← c_r^e (ω + dt α),   x ← x + ½dt v,   Q ← exp(−½dt [ω]×) Q
    /// ```
    /// node `j` and element `k = j` of the group together, so that the state is read and
    /// written once. Writes the rod's state and `internal_forces`, `internal_torques`.
    #[inline(always)]
    pub(super) fn kick(&mut self, g: G<'id, N>) {
        let (dt, half, zero) = (V::splat(self.dt), V::splat(self.h), V::splat(0.0));
        let actuated = self.act.actuated;
        let fluid = self.act.fluid.is_some();
        let external = self.act.loads.is_some() || actuated || fluid || self.act.gravity.is_some();
        // nodes
        let fint = Self::difference(&self.lab1, g);
        V::store_vec3(fint, self.forces_f.at(g));
        let mut fext = [zero; 3];
        if let Some(l) = &self.ext_forces {
            fext = V::load_vec3(l.at(g));
        }
        if actuated {
            fext = add3(fext, Self::difference(&self.act_lab1, g));
        }
        if fluid {
            fext = add3(fext, Self::trapezoid(&self.ff1, g));
        }
        if let Some(grav) = self.act.gravity {
            let m = self.mass.ld::<V>(g);
            fext = core::array::from_fn(|a| V::splat(grav[a]).mul_add(m, fext[a]));
        }
        if external {
            sta(&mut self.fext, g, fext);
        }
        let a = scale3(add3(fint, fext), self.inv_mass.ld(g));
        sta(&mut self.acc, g, a);
        let v0 = lda::<V, 3, N>(&self.v, g);
        let mut v: [V; 3] = core::array::from_fn(|i| a[i].mul_add(dt, v0[i]));
        if let Some(c) = self.ct_uniform {
            v = scale3(v, V::splat(c));
        }
        if let Some(c) = &self.ct_node {
            v = scale3(v, c.ld(g));
        }
        let x0 = lda::<V, 3, N>(&self.x, g);
        let x = core::array::from_fn(|i| v[i].mul_add(half, x0[i]));
        V::store_vec3(v, self.vel.at(g));
        V::store_vec3(x, self.pos.at(g));
        if !self.has(1, g) {
            return;
        }
        // elements
        let tint = add3(
            add3(
                Self::difference(&self.sc1, g),
                Self::trapezoid(&self.bt1, g),
            ),
            lda(&self.te, g),
        );
        V::store_vec3(tint, self.torques_f.at(g));
        let mut text = [zero; 3];
        if let Some(l) = &self.ext_torques {
            text = V::load_vec3(l.at(g));
        }
        if actuated {
            let act = add3(
                add3(
                    Self::difference(&self.act_cv1, g),
                    Self::trapezoid(&self.act_bt1, g),
                ),
                lda(&self.act_te, g),
            );
            text = add3(text, act);
        }
        if fluid {
            text = add3(text, lda(&self.ft, g));
        }
        if external {
            sta(&mut self.text, g, text);
        }
        let ek = self.e.ld::<V>(g);
        let ij = ld::<V, 3, N>(&self.inv_inertia, g);
        let tau = add3(tint, text);
        let al: [V; 3] = core::array::from_fn(|i| ij[i] * tau[i] * ek);
        sta(&mut self.alpha, g, al);
        let w0 = lda::<V, 3, N>(&self.w, g);
        let mut w: [V; 3] = core::array::from_fn(|i| al[i].mul_add(dt, w0[i]));
        if let Some((c, l, share)) = &self.powered {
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
        if let Some(c) = &self.plain {
            let c = ld::<V, 3, N>(c, g);
            w = [w[0] * c[0], w[1] * c[1], w[2] * c[2]];
        }
        let q = rotate(self.h, w, &lda::<V, 9, N>(&self.q, g));
        V::store_vec3(w, self.omega.at(g));
        V::store_mat3(&q, self.dirs.at(g));
    }

    /// The whole step block by block: for the groups `t` of a block (about 32 elements),
    /// the drifts of `t`, then the elements of `t − 1`, the Voronoi points and chambers of
    /// `t − 2`, the couples and the kick of `t − 3` — each stage one group behind the last
    /// group it reads (the elements read the nodes `k + 1`, the Voronoi points the elements
    /// `i + 1`, the couples the chambers `i + 1`; the kick reads everything at `k − 1` and
    /// `k`). A block's data stays in the L1 cache from stage to stage, and each stage runs
    /// as its own short loop, whose code fits the decoded-instruction cache (one loop over
    /// all stages at once does not, and is slower than separate passes).
    #[inline(always)]
    pub(super) fn fused(&mut self, gs: Groups<'id, N>) {
        let [gn, ge, _] = self.groups;
        let actuated = self.act.actuated;
        let block = (32 / N).max(1);
        for start in (0..gn + 3).step_by(block) {
            // the groups of stage lag `l` in this block, below `end`
            let at = |l: usize, end: usize| {
                gs.range(
                    start.saturating_sub(l),
                    (start + block).saturating_sub(l).min(end),
                )
            };
            // stages of the same lag share a loop
            for g in at(0, gn) {
                self.nodes(g);
                if self.has(1, g) {
                    self.rotations(g);
                }
            }
            for g in at(1, ge) {
                self.elements(g);
            }
            for g in at(2, ge) {
                if self.has(2, g) {
                    self.voronoi(g);
                }
                if actuated {
                    self.chambers(g);
                }
                self.fluid(g);
            }
            for g in at(3, gn) {
                if actuated && self.has(2, g) {
                    self.couples(g);
                }
                self.kick(g);
            }
        }
    }

    /// The drifts, elements and Voronoi points, each over all groups (before forcings and
    /// actuators that need the complete fields).
    #[inline(always)]
    pub(super) fn strains_by_passes(&mut self, gs: Groups<'id, N>) {
        let [_, ge, gv] = self.groups;
        for g in gs.iter() {
            self.nodes(g);
        }
        for g in gs.iter().take(ge) {
            self.rotations(g);
        }
        for g in gs.iter().take(ge) {
            self.elements(g);
        }
        for g in gs.iter().take(gv) {
            self.voronoi(g);
        }
    }

    /// The actuator stages and the kick, each over all groups (after
    /// [`strains_by_passes`](Stages::strains_by_passes)).
    #[inline(always)]
    pub(super) fn kick_by_passes(&mut self, gs: Groups<'id, N>) {
        let [_, ge, gv] = self.groups;
        if self.act.actuated {
            for g in gs.iter().take(ge) {
                self.chambers(g);
            }
            for g in gs.iter().take(gv) {
                self.couples(g);
            }
        }
        if self.act.fluid.is_some() {
            for g in gs.iter().take(ge) {
                self.fluid(g);
            }
        }
        for g in gs.iter() {
            self.kick(g);
        }
    }

    /// The internal loads of the strains of [`strains_by_passes`](Stages::strains_by_passes).
    #[inline(always)]
    pub(super) fn internal_loads_by_pass(&mut self, gs: Groups<'id, N>) {
        for g in gs.iter() {
            self.internal_loads(g);
        }
    }
}
