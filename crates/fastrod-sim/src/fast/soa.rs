//! Structure-of-arrays storage of the fast kernels: the rod's constants (made once per rod),
//! the scratch of a step, group views without bounds checks in the loops, and the transfers
//! between the rod's array-of-structures fields and lanes (with the partial last group).

use fastrod_core::{Mat3, Vec3};

use crate::rod::RodConstants;
use crate::simd::{LANES, Lanes};

/// `c` arrays of `padded` values (a 3-vector field: `c = 3`; directors: `c = 9`).
pub(crate) type Field<const C: usize> = [Vec<f64>; C];

/// Number of groups of [`LANES`] that cover `m` values.
#[inline(always)]
pub(crate) fn groups(m: usize) -> usize {
    m.div_ceil(LANES)
}

/// The padded length of every array of an `n`-element rod: the node groups and two spare
/// groups, so that the neighbour (`+1`) and shifted (`+1` storage) accesses of the last group
/// stay inside.
pub(crate) fn padded_len(elements: usize) -> usize {
    LANES * (groups(elements + 1) + 2)
}

fn field<const C: usize>(padded: usize, pad: f64) -> Field<C> {
    core::array::from_fn(|_| vec![pad; padded])
}

/// `groups` groups of `a` from index `offset` (checked once here, not in the loop).
#[inline(always)]
pub(crate) fn view(a: &[f64], offset: usize, groups: usize) -> &[[f64; LANES]] {
    let s = &a[offset..offset + LANES * groups];
    // SAFETY: `[f64; 4]` is four consecutive `f64` with the alignment of `f64`, and `s`
    // holds exactly `4·groups` of them.
    unsafe { core::slice::from_raw_parts(s.as_ptr().cast(), groups) }
}

/// [`view`], mutable.
#[inline(always)]
pub(crate) fn view_mut(a: &mut [f64], offset: usize, groups: usize) -> &mut [[f64; LANES]] {
    let s = &mut a[offset..offset + LANES * groups];
    // SAFETY: as in `view`; the borrow of `a` is carried over.
    unsafe { core::slice::from_raw_parts_mut(s.as_mut_ptr().cast(), groups) }
}

/// [`view`] of every component.
#[inline(always)]
pub(crate) fn views<const C: usize>(
    a: &Field<C>,
    offset: usize,
    groups: usize,
) -> [&[[f64; LANES]]; C] {
    core::array::from_fn(|c| view(&a[c], offset, groups))
}

/// [`view_mut`] of every component.
#[inline(always)]
pub(crate) fn views_mut<const C: usize>(
    a: &mut Field<C>,
    offset: usize,
    groups: usize,
) -> [&mut [[f64; LANES]]; C] {
    a.each_mut().map(|a| view_mut(a, offset, groups))
}

/// Lanes of group `g` of every component.
#[inline(always)]
pub(crate) fn ld<V: Lanes, const C: usize>(v: &[&[[f64; LANES]]; C], g: usize) -> [V; C] {
    core::array::from_fn(|c| V::load(&v[c][g]))
}

/// Stores lanes into group `g` of every component.
#[inline(always)]
pub(crate) fn st<V: Lanes, const C: usize>(v: &mut [&mut [[f64; LANES]]; C], g: usize, x: [V; C]) {
    for (c, x) in x.into_iter().enumerate() {
        x.store(&mut v[c][g]);
    }
}

/// Lanes `k..k + 4` of a rod field of vectors; missing ones (past the end) are `pad`.
#[inline(always)]
pub(crate) fn load_vec3<V: Lanes>(a: &[Vec3], k: usize, pad: Vec3) -> [V; 3] {
    if let Some(s) = a.get(k..k + LANES) {
        V::load_vec3(s.try_into().expect("four"))
    } else {
        let mut t = [pad; LANES];
        for (t, v) in t.iter_mut().zip(a.iter().skip(k)) {
            *t = *v;
        }
        V::load_vec3(&t)
    }
}

/// Stores lanes into `a[k..k + 4]`, the part inside `a`.
#[inline(always)]
pub(crate) fn store_vec3<V: Lanes>(a: &mut [Vec3], k: usize, x: [V; 3]) {
    if let Some(s) = a.get_mut(k..k + LANES) {
        V::store_vec3(x, s.try_into().expect("four"));
    } else {
        let mut t = [Vec3::ZERO; LANES];
        V::store_vec3(x, &mut t);
        for (a, t) in a.iter_mut().skip(k).zip(t) {
            *a = t;
        }
    }
}

/// Lanes `k..k + 4` of a rod field of matrices; missing ones are the identity.
#[inline(always)]
pub(crate) fn load_mat3<V: Lanes>(a: &[Mat3], k: usize) -> [V; 9] {
    if let Some(s) = a.get(k..k + LANES) {
        V::load_mat3(s.try_into().expect("four"))
    } else {
        let mut t = [Mat3::IDENTITY; LANES];
        for (t, v) in t.iter_mut().zip(a.iter().skip(k)) {
            *t = *v;
        }
        V::load_mat3(&t)
    }
}

/// Stores lanes into `a[k..k + 4]`, the part inside `a`.
#[inline(always)]
pub(crate) fn store_mat3<V: Lanes>(a: &mut [Mat3], k: usize, m: &[V; 9]) {
    if let Some(s) = a.get_mut(k..k + LANES) {
        V::store_mat3(m, s.try_into().expect("four"));
    } else {
        let mut t = [Mat3::ZERO; LANES];
        V::store_mat3(m, &mut t);
        for (a, t) in a.iter_mut().skip(k).zip(t) {
            *a = t;
        }
    }
}

/// Stores lanes into `a[k..k + 4]`, the part inside `a`.
#[inline(always)]
pub(crate) fn store_f64<V: Lanes>(a: &mut [f64], k: usize, x: V) {
    if let Some(s) = a.get_mut(k..k + LANES) {
        x.store(s.try_into().expect("four"));
    } else {
        for (a, t) in a.iter_mut().skip(k).zip(x.to_array()) {
            *a = t;
        }
    }
}

/// `x` with the lanes from `valid` on set to zero (the padding lanes of a last group).
#[inline(always)]
pub(crate) fn keep<V: Lanes>(x: V, valid: usize) -> V {
    if valid >= LANES {
        return x;
    }
    let mut a = x.to_array();
    a[valid..].fill(0.0);
    V::from_array(a)
}

/// The rod's constants as padded arrays (PyElastica's `param_*` of [`RodConstants`] and the
/// reciprocals the fast kernels multiply by), made once per rod. Padding values are neutral
/// (unit lengths, zero stiffness, mass and inertia reciprocals), so that padding lanes stay
/// finite and inert.
#[derive(Clone, Debug)]
pub(crate) struct SoaConstants {
    /// Elements `n`.
    pub(crate) elements: usize,
    /// `l0_k`.
    pub(crate) l0: Vec<f64>,
    /// `1/l0_k`.
    pub(crate) inv_l0: Vec<f64>,
    /// `1/l0_k²`.
    pub(crate) inv_l0_sq: Vec<f64>,
    /// `V_k/π` (the radius is `√(V/(π l))`).
    pub(crate) volume_over_pi: Vec<f64>,
    /// Diagonal of `S_k`.
    pub(crate) shear: Field<3>,
    /// `σ°_k`.
    pub(crate) rest_sigma: Field<3>,
    /// Diagonal of `J_k`.
    pub(crate) inertia: Field<3>,
    /// Diagonal of `J_k⁻¹`.
    pub(crate) inv_inertia: Field<3>,
    /// `D0_i`.
    pub(crate) d0: Vec<f64>,
    /// `1/D0_i`.
    pub(crate) inv_d0: Vec<f64>,
    /// `1/(2 D0_i)` (`e_v = (l_i + l_{i+1})/(2 D0_i)`).
    pub(crate) half_inv_d0: Vec<f64>,
    /// Diagonal of `B_i`.
    pub(crate) bend: Field<3>,
    /// `κ°_i`.
    pub(crate) rest_kappa: Field<3>,
    /// `1/m_j`.
    pub(crate) inv_mass: Vec<f64>,
}

impl SoaConstants {
    /// A placeholder before [`SoaConstants::new`].
    pub(crate) fn empty() -> SoaConstants {
        let none = || core::array::from_fn(|_| Vec::new());
        SoaConstants {
            elements: 0,
            l0: Vec::new(),
            inv_l0: Vec::new(),
            inv_l0_sq: Vec::new(),
            volume_over_pi: Vec::new(),
            shear: none(),
            rest_sigma: none(),
            inertia: none(),
            inv_inertia: none(),
            d0: Vec::new(),
            inv_d0: Vec::new(),
            half_inv_d0: Vec::new(),
            bend: none(),
            rest_kappa: none(),
            inv_mass: Vec::new(),
        }
    }

    pub(crate) fn new(c: &RodConstants) -> SoaConstants {
        let n = c.rest_lengths.len();
        let p = padded_len(n);
        let scalars = |values: &[f64], pad: f64| {
            let mut v = vec![pad; p];
            v[..values.len()].copy_from_slice(values);
            v
        };
        let vectors = |values: &[Vec3], pad: f64| -> Field<3> {
            let mut f = field::<3>(p, pad);
            for (k, x) in values.iter().enumerate() {
                for a in 0..3 {
                    f[a][k] = x[a];
                }
            }
            f
        };
        let pi = std::f64::consts::PI;
        let l0 = &c.rest_lengths;
        let d0 = &c.rest_voronoi_lengths;
        SoaConstants {
            elements: n,
            l0: scalars(l0, 1.0),
            inv_l0: scalars(&c.inv_rest_lengths, 1.0),
            inv_l0_sq: scalars(
                &c.inv_rest_lengths.iter().map(|x| x * x).collect::<Vec<_>>(),
                1.0,
            ),
            volume_over_pi: scalars(&c.volume.iter().map(|v| v / pi).collect::<Vec<_>>(), 1.0),
            shear: vectors(&c.shear_matrix, 0.0),
            rest_sigma: vectors(&c.rest_sigma, 0.0),
            inertia: vectors(&c.mass_second_moment, 0.0),
            inv_inertia: vectors(&c.inv_mass_second_moment, 0.0),
            d0: scalars(d0, 1.0),
            inv_d0: scalars(&c.inv_rest_voronoi_lengths, 1.0),
            half_inv_d0: scalars(
                &c.inv_rest_voronoi_lengths
                    .iter()
                    .map(|x| 0.5 * x)
                    .collect::<Vec<_>>(),
                0.5,
            ),
            bend: vectors(&c.bend_matrix, 0.0),
            rest_kappa: vectors(&c.rest_kappa, 0.0),
            inv_mass: scalars(&c.inv_mass, 0.0),
        }
    }
}

/// The scratch of one fast step, all arrays [`SoaConstants::padded`] long. Arrays named
/// `…1` hold the value of index `i` at `i + 1`, with zeros at `0` and past the last value:
/// the operators `Δʰ`, `Aʰ` then read `in_j`, `in_{j−1}` at `j + 1`, `j` without end cases.
#[derive(Clone, Debug)]
pub(crate) struct Scratch {
    pub(crate) padded: usize,
    /// Mid-step positions (nodes).
    pub(crate) x: Field<3>,
    /// Velocities at the start of the step (nodes).
    pub(crate) v: Field<3>,
    /// Mid-step directors, row-major `Q_k` (elements).
    pub(crate) q: Field<9>,
    /// Angular velocities at the start of the step (elements).
    pub(crate) w: Field<3>,
    /// `l_k`.
    pub(crate) l: Vec<f64>,
    /// `e_k` (1 in padding lanes).
    pub(crate) e: Vec<f64>,
    /// `σ_k`.
    pub(crate) sigma: Field<3>,
    /// `Q_kᵀ n_L,k / e_k`, shifted.
    pub(crate) lab_stress1: Field<3>,
    /// `(Q t × n_L) l0 + (Jω/e) × ω + (Jω/e) ė/e` per element.
    pub(crate) element_torque: Field<3>,
    /// `κ_i`, shifted.
    pub(crate) kappa1: Field<3>,
    /// `m_L,i / e_v,i³`, shifted.
    pub(crate) scaled_couple1: Field<3>,
    /// `(κ_i × m_L,i) D0_i / e_v,i³`, shifted.
    pub(crate) bend_twist1: Field<3>,
    /// Actuators: element couples `c_k` (before the move to the Voronoi points).
    pub(crate) act_couple: Field<3>,
    /// Actuators: `Q_kᵀ f_k`, shifted.
    pub(crate) act_lab_force1: Field<3>,
    /// Actuators: `(ν_k × f_k) l0_k`.
    pub(crate) act_element_torque: Field<3>,
    /// Actuators: `C_i`, shifted.
    pub(crate) act_voronoi_couple1: Field<3>,
    /// Actuators: `(κ_i × C_i) D0_i`, shifted.
    pub(crate) act_bend_twist1: Field<3>,
    /// Nodal accelerations of the step.
    pub(crate) acceleration: Field<3>,
    /// Angular accelerations of the step.
    pub(crate) alpha: Field<3>,
    /// External forces of the step (when there are any).
    pub(crate) ext_force: Field<3>,
    /// External torques of the step (when there are any).
    pub(crate) ext_torque: Field<3>,
}

impl Scratch {
    pub(crate) fn new(elements: usize) -> Scratch {
        let p = padded_len(elements);
        Scratch {
            padded: p,
            x: field(p, 0.0),
            v: field(p, 0.0),
            q: field(p, 0.0),
            w: field(p, 0.0),
            l: vec![1.0; p],
            e: vec![1.0; p],
            sigma: field(p, 0.0),
            lab_stress1: field(p, 0.0),
            element_torque: field(p, 0.0),
            kappa1: field(p, 0.0),
            scaled_couple1: field(p, 0.0),
            bend_twist1: field(p, 0.0),
            act_couple: field(p, 0.0),
            act_lab_force1: field(p, 0.0),
            act_element_torque: field(p, 0.0),
            act_voronoi_couple1: field(p, 0.0),
            act_bend_twist1: field(p, 0.0),
            acceleration: field(p, 0.0),
            alpha: field(p, 0.0),
            ext_force: field(p, 0.0),
            ext_torque: field(p, 0.0),
        }
    }
}

/// Sets `a[c][from..]` to zero for every component (the end padding of a shifted array).
pub(crate) fn zero_tail<const C: usize>(a: &mut Field<C>, from: usize) {
    for a in a.iter_mut() {
        a[from..].fill(0.0);
    }
}

/// The first `m` values of a field as vectors.
pub(crate) fn to_vec3s(a: &Field<3>, m: usize) -> Vec<Vec3> {
    (0..m)
        .map(|k| Vec3::new(a[0][k], a[1][k], a[2][k]))
        .collect()
}
