//! Structure-of-arrays storage of the fast kernels: the rod's constants (made once per rod),
//! the scratch of a step, group views without bounds checks in the loops, and the transfers
//! between the rod's array-of-structures fields and lanes (with the partial last group).

use core::marker::PhantomData;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use fastrod_core::Vec3;

use crate::rod::RodConstants;
use crate::simd::{Lanes, MAX_LANES};

/// One cache line of values.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Line([f64; MAX_LANES]);

/// A padded array of values starting on a cache line, so that the group loads and stores
/// at aligned offsets do not straddle two lines (every eight-lane access would otherwise).
#[derive(Debug)]
pub(crate) struct Buf(Vec<Line>);

/// Counts the buffers made, to stagger their allocations (see [`Buf::new`]).
static BUFFERS: AtomicUsize = AtomicUsize::new(0);

impl Buf {
    /// `len` (a multiple of [`MAX_LANES`]) values `x`.
    ///
    /// Each buffer reserves 0 to 6 spare lines past its end, cycling: the arrays of a rod
    /// are otherwise allocated some multiple of 1 KiB apart, and a pass streaming thirty of
    /// them then has loads wait for stores to another array at the same address modulo
    /// 4 KiB ("4K aliasing"); staggered, that is rare (measured: a few per cent per step).
    pub(crate) fn new(len: usize, x: f64) -> Buf {
        assert_eq!(len % MAX_LANES, 0, "a whole number of lines");
        let spare = BUFFERS.fetch_add(1, Relaxed) % 7;
        let mut lines = Vec::with_capacity(len / MAX_LANES + spare);
        lines.resize(len / MAX_LANES, Line([x; MAX_LANES]));
        Buf(lines)
    }
}

impl Clone for Buf {
    /// A staggered copy (a derived clone would not keep the spare lines).
    fn clone(&self) -> Buf {
        let mut b = Buf::new(self.len(), 0.0);
        b.copy_from_slice(self);
        b
    }
}

impl core::ops::Deref for Buf {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        // SAFETY: `Line` is `MAX_LANES` consecutive `f64` (`repr(C)`, its size a multiple of
        // its alignment, so lines follow each other without gaps).
        unsafe { core::slice::from_raw_parts(self.0.as_ptr().cast(), self.0.len() * MAX_LANES) }
    }
}

impl core::ops::DerefMut for Buf {
    fn deref_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `deref`.
        unsafe {
            core::slice::from_raw_parts_mut(self.0.as_mut_ptr().cast(), self.0.len() * MAX_LANES)
        }
    }
}

/// `c` arrays of `padded` values (a 3-vector field: `c = 3`; directors: `c = 9`).
pub(crate) type Field<const C: usize> = [Buf; C];

/// The padded length of every array of an `n`-element rod: the node groups of the widest
/// lanes and two spare groups, so that the neighbour (`+1`) and shifted (`+1` storage)
/// accesses of a last group stay inside, for any lane count.
pub(crate) fn padded_len(elements: usize) -> usize {
    MAX_LANES * ((elements + 1).div_ceil(MAX_LANES) + 2)
}

pub(crate) fn field<const C: usize>(padded: usize, pad: f64) -> Field<C> {
    core::array::from_fn(|_| Buf::new(padded, pad))
}

/// An invariant lifetime: the brand that ties group indices to the views of one loop.
type Brand<'id> = PhantomData<fn(&'id ()) -> &'id ()>;

/// The group loop `0..count` of one step, `N` values per group. Its views
/// ([`Groups::view`], [`Groups::arr`], checked once when made) cover at least `count` groups
/// and its indices ([`Groups::iter`], [`Groups::range`]) are below `count`; both carry the
/// brand `'id`, unique to the loop ([`with_groups`]), so an index can only address views of
/// its own loop and the accesses need no bounds check (the `indexing` / `GhostCell`
/// pattern). This matters because a stage reads some thirty arrays per group.
#[derive(Clone, Copy)]
pub(crate) struct Groups<'id, const N: usize> {
    count: usize,
    brand: Brand<'id>,
}

/// A group index of the loop `'id` (below its count).
#[derive(Clone, Copy)]
pub(crate) struct G<'id, const N: usize> {
    g: usize,
    brand: Brand<'id>,
}

impl<const N: usize> G<'_, N> {
    /// The group's number.
    #[inline(always)]
    pub(crate) fn index(self) -> usize {
        self.g
    }

    /// The index of the group's first value, `N·g`.
    #[inline(always)]
    pub(crate) fn first(self) -> usize {
        N * self.g
    }
}

/// `count` groups of `N` values, read-only (see [`Groups`]).
pub(crate) struct View<'a, 'id, const N: usize> {
    ptr: *const [f64; N],
    _data: PhantomData<&'a [f64]>,
    brand: Brand<'id>,
}

/// Runs `f` with the loop over the groups of `N` that cover `values` values, under a fresh
/// brand.
#[inline(always)]
pub(crate) fn with_groups<const N: usize, R>(
    values: usize,
    f: impl for<'id> FnOnce(Groups<'id, N>) -> R,
) -> R {
    f(Groups {
        count: values.div_ceil(N),
        brand: PhantomData,
    })
}

impl<'id, const N: usize> Groups<'id, N> {
    /// The number of groups.
    #[inline(always)]
    pub(crate) fn count(self) -> usize {
        self.count
    }

    /// The indices `lo..hi` (`hi` clamped to the count).
    #[inline(always)]
    pub(crate) fn range(self, lo: usize, hi: usize) -> impl Iterator<Item = G<'id, N>> {
        (lo..hi.min(self.count)).map(move |g| G {
            g,
            brand: self.brand,
        })
    }

    /// The indices `0..count`.
    #[inline(always)]
    pub(crate) fn iter(self) -> impl Iterator<Item = G<'id, N>> {
        (0..self.count).map(move |g| G {
            g,
            brand: self.brand,
        })
    }

    /// `count` groups of `a` from index `offset`.
    ///
    /// # Panics
    /// If `a` has fewer than `offset + N·count` values.
    #[inline(always)]
    pub(crate) fn view<'a>(self, a: &'a [f64], offset: usize) -> View<'a, 'id, N> {
        let s = &a[offset..offset + N * self.count];
        View {
            ptr: s.as_ptr().cast(),
            _data: PhantomData,
            brand: self.brand,
        }
    }

    /// [`Groups::view`] of every component.
    #[inline(always)]
    pub(crate) fn views<'a, const C: usize>(
        self,
        a: &'a Field<C>,
        offset: usize,
    ) -> [View<'a, 'id, N>; C] {
        a.each_ref().map(|a| self.view(a, offset))
    }
}

impl<'a, 'id, const N: usize> View<'a, 'id, N> {
    /// Group `g`.
    #[inline(always)]
    pub(crate) fn get(&self, g: G<'id, N>) -> &'a [f64; N] {
        // SAFETY: `g < count` and the view covers `count` groups of a slice borrowed for
        // `'a` (both by the brand `'id`, see `Groups`).
        unsafe { &*self.ptr.add(g.g) }
    }

    /// The lanes of group `g`.
    #[inline(always)]
    pub(crate) fn ld<V: Lanes<N>>(&self, g: G<'id, N>) -> V {
        V::load(self.get(g))
    }
}

/// A scratch array read and written by the stages of one loop (see [`Groups`]): group `g`
/// at offset 0 (`N·g..`) or, for the neighbour and the shifted storage, at offset 1
/// (`N·g + 1..`), through one borrow.
pub(crate) struct Arr<'a, 'id, const N: usize> {
    ptr: *mut f64,
    len: usize,
    _data: PhantomData<&'a mut [f64]>,
    brand: Brand<'id>,
}

impl<'id, const N: usize> Groups<'id, N> {
    /// `a` as an [`Arr`] of this loop.
    ///
    /// # Panics
    /// If `a` has fewer than `N·count + 1` values (the offset-1 access of the last group).
    #[inline(always)]
    pub(crate) fn arr<'a>(self, a: &'a mut [f64]) -> Arr<'a, 'id, N> {
        assert!(a.len() > N * self.count, "room for the shifted access");
        Arr {
            ptr: a.as_mut_ptr(),
            len: a.len(),
            _data: PhantomData,
            brand: self.brand,
        }
    }

    /// [`Groups::arr`] of every component.
    #[inline(always)]
    pub(crate) fn arrs<'a, const C: usize>(self, a: &'a mut Field<C>) -> [Arr<'a, 'id, N>; C] {
        a.each_mut().map(|a| self.arr(a))
    }
}

impl<'id, const N: usize> Arr<'_, 'id, N> {
    /// The `N` values from `N·g + offset`, `offset` 0 or 1.
    #[inline(always)]
    fn at(&self, g: G<'id, N>, offset: usize) -> *mut [f64; N] {
        debug_assert!(offset <= 1);
        // SAFETY: `g < count`, and the array holds more than `N·count` values (checked when
        // made), so `N·g + offset + N ≤ N·count + 1 ≤ len`.
        unsafe { self.ptr.add(N * g.g + offset.min(1)).cast() }
    }

    /// Lanes of group `g` (offset 0).
    #[inline(always)]
    pub(crate) fn ld<V: Lanes<N>>(&self, g: G<'id, N>) -> V {
        // SAFETY: in bounds (see `at`); the array is borrowed by this view only.
        V::load(unsafe { &*self.at(g, 0) })
    }

    /// Lanes of group `g` shifted by one value (`N·g + 1..`).
    #[inline(always)]
    pub(crate) fn ld1<V: Lanes<N>>(&self, g: G<'id, N>) -> V {
        // SAFETY: as in `ld`.
        V::load(unsafe { &*self.at(g, 1) })
    }

    /// Stores lanes into group `g` (offset 0).
    #[inline(always)]
    pub(crate) fn st<V: Lanes<N>>(&mut self, g: G<'id, N>, x: V) {
        // SAFETY: as in `ld`, mutably.
        x.store(unsafe { &mut *self.at(g, 0) });
    }

    /// Stores lanes into group `g` shifted by one value.
    #[inline(always)]
    pub(crate) fn st1<V: Lanes<N>>(&mut self, g: G<'id, N>, x: V) {
        // SAFETY: as in `ld`, mutably.
        x.store(unsafe { &mut *self.at(g, 1) });
    }

    /// Sets value `i`.
    ///
    /// # Panics
    /// If `i` is past the array.
    #[inline(always)]
    pub(crate) fn set(&mut self, i: usize, x: f64) {
        assert!(i < self.len);
        // SAFETY: in bounds.
        unsafe { *self.ptr.add(i) = x };
    }

    /// Sets the values from `i` on to `x` (the neutral end padding).
    #[inline(always)]
    pub(crate) fn fill_from(&mut self, i: usize, x: f64) {
        for j in i..self.len {
            // SAFETY: in bounds.
            unsafe { *self.ptr.add(j) = x };
        }
    }
}

/// [`Arr::ld`] of every component.
#[inline(always)]
pub(crate) fn lda<'id, V: Lanes<N>, const C: usize, const N: usize>(
    v: &[Arr<'_, 'id, N>; C],
    g: G<'id, N>,
) -> [V; C] {
    core::array::from_fn(|c| v[c].ld(g))
}

/// [`Arr::ld1`] of every component.
#[inline(always)]
pub(crate) fn lda1<'id, V: Lanes<N>, const C: usize, const N: usize>(
    v: &[Arr<'_, 'id, N>; C],
    g: G<'id, N>,
) -> [V; C] {
    core::array::from_fn(|c| v[c].ld1(g))
}

/// [`Arr::st`] of every component.
#[inline(always)]
pub(crate) fn sta<'id, V: Lanes<N>, const C: usize, const N: usize>(
    v: &mut [Arr<'_, 'id, N>; C],
    g: G<'id, N>,
    x: [V; C],
) {
    for (v, x) in v.iter_mut().zip(x) {
        v.st(g, x);
    }
}

/// [`Arr::st1`] of every component.
#[inline(always)]
pub(crate) fn sta1<'id, V: Lanes<N>, const C: usize, const N: usize>(
    v: &mut [Arr<'_, 'id, N>; C],
    g: G<'id, N>,
    x: [V; C],
) {
    for (v, x) in v.iter_mut().zip(x) {
        v.st1(g, x);
    }
}

/// Lanes of group `g` of every component.
#[inline(always)]
pub(crate) fn ld<'id, V: Lanes<N>, const C: usize, const N: usize>(
    v: &[View<'_, 'id, N>; C],
    g: G<'id, N>,
) -> [V; C] {
    core::array::from_fn(|c| v[c].ld(g))
}

/// `a` as its full groups of `N` and the rest.
fn split_groups<T, const N: usize>(a: &[T]) -> (&[[T; N]], &[T]) {
    let full = a.len() / N;
    let (g, rest) = a.split_at(full * N);
    // SAFETY: `[T; N]` is `N` consecutive `T` with the alignment of `T`, and `g` holds
    // exactly `N·full` of them.
    (
        unsafe { core::slice::from_raw_parts(g.as_ptr().cast(), full) },
        rest,
    )
}

/// [`split_groups`], mutable.
fn split_groups_mut<T, const N: usize>(a: &mut [T]) -> (&mut [[T; N]], &mut [T]) {
    let full = a.len() / N;
    let (g, rest) = a.split_at_mut(full * N);
    // SAFETY: as in `split_groups`; the borrow of `a` is carried over.
    (
        unsafe { core::slice::from_raw_parts_mut(g.as_mut_ptr().cast(), full) },
        rest,
    )
}

/// A rod field (array of structures, read-only) as groups of `N`: the full groups in place,
/// the last partial one as a copy padded with a neutral value. Hoists the field's pointer and
/// length out of the loops and replaces a range check per access by one comparison.
pub(crate) struct Aos<'a, T: Copy, const N: usize> {
    full: &'a [[T; N]],
    tail: [T; N],
}

impl<'a, T: Copy, const N: usize> Aos<'a, T, N> {
    pub(crate) fn new(a: &'a [T], pad: T) -> Self {
        let (full, rest) = split_groups(a);
        let mut tail = [pad; N];
        tail[..rest.len()].copy_from_slice(rest);
        Aos { full, tail }
    }

    /// Group `g` (`Ng..Ng + N`); past the full groups, the padded copy.
    #[inline(always)]
    pub(crate) fn at(&self, g: G<'_, N>) -> &[T; N] {
        match self.full.get(g.index()) {
            Some(x) => x,
            None => &self.tail,
        }
    }
}

/// [`Aos`] for reading and writing: the padded last group, if it was used, is written back
/// when this is dropped (the padding lanes are discarded).
pub(crate) struct AosMut<'a, T: Copy, const N: usize> {
    full: &'a mut [[T; N]],
    rest: &'a mut [T],
    tail: [T; N],
    /// Whether the padded copy was handed out (and is written back).
    used: bool,
}

impl<'a, T: Copy, const N: usize> AosMut<'a, T, N> {
    /// For fields that are only written: the padded copy starts as `pad` (the rod's values
    /// of the last group need not be copied in).
    pub(crate) fn output(a: &'a mut [T], pad: T) -> Self {
        let (full, rest) = split_groups_mut(a);
        AosMut {
            full,
            rest,
            tail: [pad; N],
            used: false,
        }
    }

    pub(crate) fn new(a: &'a mut [T], pad: T) -> Self {
        let (full, rest) = split_groups_mut(a);
        let mut tail = [pad; N];
        tail[..rest.len()].copy_from_slice(rest);
        AosMut {
            full,
            rest,
            tail,
            used: false,
        }
    }

    /// Group `g` (`Ng..Ng + N`); past the full groups, the padded copy.
    #[inline(always)]
    pub(crate) fn at(&mut self, g: G<'_, N>) -> &mut [T; N] {
        match self.full.get_mut(g.index()) {
            Some(x) => x,
            None => {
                self.used = true;
                &mut self.tail
            }
        }
    }
}

impl<T: Copy, const N: usize> Drop for AosMut<'_, T, N> {
    fn drop(&mut self) {
        if self.used {
            let m = self.rest.len();
            self.rest.copy_from_slice(&self.tail[..m]);
        }
    }
}

/// `x` with the lanes from `valid` on set to zero (the padding lanes of a last group).
#[inline(always)]
pub(crate) fn keep<V: Lanes<N>, const N: usize>(x: V, valid: usize) -> V {
    if valid >= N {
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
    pub(crate) l0: Buf,
    /// `1/l0_k`.
    pub(crate) inv_l0: Buf,

    /// `V_k/π` (the radius is `√(V/(π l))`).
    pub(crate) volume_over_pi: Buf,
    /// Diagonal of `S_k`.
    pub(crate) shear: Field<3>,
    /// `σ°_k`, unless all zero (a straight rest shape: the kernels then skip them).
    pub(crate) rest_sigma: Option<Field<3>>,
    /// Diagonal of `J_k`.
    pub(crate) inertia: Field<3>,
    /// Diagonal of `J_k⁻¹`.
    pub(crate) inv_inertia: Field<3>,
    /// `D0_i`.
    pub(crate) d0: Buf,
    /// `1/D0_i`.
    pub(crate) inv_d0: Buf,
    /// `1/(2 D0_i)` (`e_v = (l_i + l_{i+1})/(2 D0_i)`).
    pub(crate) half_inv_d0: Buf,
    /// Diagonal of `B_i`.
    pub(crate) bend: Field<3>,
    /// `κ°_i`, unless all zero.
    pub(crate) rest_kappa: Option<Field<3>>,
    /// `m_j`.
    pub(crate) mass: Buf,
    /// `1/m_j`.
    pub(crate) inv_mass: Buf,
}

impl SoaConstants {
    /// A placeholder before [`SoaConstants::new`].
    pub(crate) fn empty() -> SoaConstants {
        let none = || core::array::from_fn(|_| Buf(Vec::new()));
        SoaConstants {
            elements: 0,
            l0: Buf(Vec::new()),
            inv_l0: Buf(Vec::new()),

            volume_over_pi: Buf(Vec::new()),
            shear: none(),
            rest_sigma: None,
            inertia: none(),
            inv_inertia: none(),
            d0: Buf(Vec::new()),
            inv_d0: Buf(Vec::new()),
            half_inv_d0: Buf(Vec::new()),
            bend: none(),
            rest_kappa: None,
            mass: Buf(Vec::new()),
            inv_mass: Buf(Vec::new()),
        }
    }

    pub(crate) fn new(c: &RodConstants) -> SoaConstants {
        let n = c.rest_lengths.len();
        let p = padded_len(n);
        let scalars = |values: &[f64], pad: f64| {
            let mut v = Buf::new(p, pad);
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
        let nonzero = |v: &[Vec3]| v.iter().any(|x| *x != Vec3::ZERO);
        let pi = std::f64::consts::PI;
        let l0 = &c.rest_lengths;
        let d0 = &c.rest_voronoi_lengths;
        SoaConstants {
            elements: n,
            l0: scalars(l0, 1.0),
            inv_l0: scalars(&c.inv_rest_lengths, 1.0),

            volume_over_pi: scalars(&c.volume.iter().map(|v| v / pi).collect::<Vec<_>>(), 1.0),
            shear: vectors(&c.shear_matrix, 0.0),
            rest_sigma: nonzero(&c.rest_sigma).then(|| vectors(&c.rest_sigma, 0.0)),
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
            rest_kappa: nonzero(&c.rest_kappa).then(|| vectors(&c.rest_kappa, 0.0)),
            mass: scalars(&c.mass, 0.0),
            inv_mass: scalars(&c.inv_mass, 0.0),
        }
    }
}

/// The scratch of one fast step, all arrays [`padded_len`] long. Arrays named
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
    pub(crate) l: Buf,
    /// `e_k` (1 in padding lanes).
    pub(crate) e: Buf,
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
    /// Current radius `r_k`.
    pub(crate) radius: Buf,
    /// Muscles: force `f_k` per element (material).
    pub(crate) muscle_force: Field<3>,
    /// Muscles: couple density `c_k = r_m × f` per element (material).
    pub(crate) muscle_couple: Field<3>,
    /// Drag and legacy ν damping: the element force (lab) that goes half to each node,
    /// shifted.
    pub(crate) fluid_force1: Field<3>,
    /// Legacy ν damping: element torque (material).
    pub(crate) fluid_torque: Field<3>,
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
            l: Buf::new(p, 1.0),
            e: Buf::new(p, 1.0),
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
            radius: Buf::new(p, 1.0),
            muscle_force: field(p, 0.0),
            muscle_couple: field(p, 0.0),
            fluid_force1: field(p, 0.0),
            fluid_torque: field(p, 0.0),
        }
    }
}

/// The first `m` values of a field as vectors.
pub(crate) fn to_vec3s(a: &Field<3>, m: usize) -> Vec<Vec3> {
    (0..m)
        .map(|k| Vec3::new(a[0][k], a[1][k], a[2][k]))
        .collect()
}
