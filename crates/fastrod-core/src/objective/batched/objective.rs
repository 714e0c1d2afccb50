//! The batched objective: per-arm constants in the lane precision, per-thread scratch, and
//! the run-time choice of the AVX2+FMA build of the kernel.

use std::ops::Range;

use crate::arm::{Arm, OrientationSource};
use crate::linalg::{Mat3, Vec3};
use crate::linear_map::LinearStrainMap;
use crate::objective::batched::kernel;
use crate::objective::batched::lanes::sealed::Sealed;
#[cfg(target_arch = "x86_64")]
use crate::objective::batched::lanes::{Avx4, Avx8};
use crate::objective::batched::lanes::{F32x8, F64x4, LaneScalar, Lanes, M3, Plain, V3};
use crate::objective::energy_weights;
use crate::objective::frame::MarkerFrame;
use crate::objective::mismatch::Objective;

/// `J = U + η/2·Φ` and `∂J/∂α` through a [`LinearStrainMap`] `ε = ε̄ + A·α` for
/// [`Lanes::LANES`] samples at once (4 in `f64`, 8 in `f32`), structure-of-arrays.
///
/// The same equations as [`Objective::value_and_gradient_coefficients`] (docs/conventions.md §4,
/// `reference/adjoint/README.md` §2, markers anywhere along the arm as in
/// `objective/adjoint.rs`), with every scalar operation of one sample replaced by one
/// lane-wise operation over the samples: `ε̄ + A·α` over the columns' spans, the forward
/// recursion, the marker terms, the energy, the reverse sweep and the pull-back `Aᵀ·∂J/∂ε`.
/// Hand-written because the training epoch (80 000 samples in ≤ 0.2 s for BR2) allows
/// ~2 µs per sample for the network and the physics together, a budget one scalar
/// evaluation per sample (~5 µs) already exceeds.
///
/// Two changes of form (not of value) against the scalar sweep:
/// ```text
/// E·μ   = μ + a·(φ × μ) + b·(φ(φ·μ) − θ²μ)        Rodrigues, E = Exp(φ), φ = D0_k κ_k
/// Jrᵀμ  = μ + b·(φ × μ) + c·(φ(φ·μ) − θ²μ)        a, b, c as in so3::rodrigues_coefficients
/// Λ_k   = R_kᵀ λ_{k+1},   Λ_{k−1} = E_{k−1}·(Λ_k + Σ_{m in element k} R_kᵀ g_x,m)
/// ```
/// so that the reverse sweep needs per element only `κ_k` and `(a, b, c)` (and `ν_k`), not
/// three stored matrices: the lever `R_kᵀ f_k = l0_k·Λ_k + Σ_m a_m·R_kᵀ g_x,m` follows from
/// `R_{k−1}ᵀ = E_{k−1}·R_kᵀ`. Per lane the results agree with the scalar path to round-off
/// (see `tests/batched.rs`).
///
/// Markers share the arm's layout in every lane; a marker that is invalid in a lane drops
/// out of that lane's `Φ` and gradient.
#[derive(Clone, Debug)]
pub struct BatchedObjective<V: Lanes> {
    pub(super) elements: usize,
    pub(super) parameters: usize,
    pub(super) l0: Vec<V::Scalar>,
    pub(super) d0: Vec<V::Scalar>,
    pub(super) base_r: [[f64; 3]; 3],
    pub(super) base_x: [f64; 3],
    /// `ε̄` of the map.
    pub(super) kappa_offset: Vec<[V::Scalar; 3]>,
    pub(super) nu_offset: Vec<[V::Scalar; 3]>,
    /// Per axis of `κ` and `ν`, the columns that can be non-zero.
    pub(super) spans: [Range<usize>; 6],
    /// Per Voronoi point `[axis][column of the axis' span]`, `kappa_stride` values.
    pub(super) kappa_columns: Vec<V::Scalar>,
    pub(super) kappa_stride: usize,
    /// Per element, likewise.
    pub(super) nu_columns: Vec<V::Scalar>,
    pub(super) nu_stride: usize,
    /// Whether any column changes `ν` (else `ν = ν̄`, the same in every lane).
    pub(super) nu_active: bool,
    /// Energy weights `D0_i·B_i` and `l0_k·S_k` of the free components (zero for fixed).
    pub(super) kappa_weight: Vec<[V::Scalar; 3]>,
    pub(super) nu_weight: Vec<[V::Scalar; 3]>,
    pub(super) kappa_rest: Vec<[V::Scalar; 3]>,
    pub(super) nu_rest: Vec<[V::Scalar; 3]>,
    /// 0/1 factors of the free components.
    pub(super) kappa_free: [V::Scalar; 3],
    pub(super) nu_free: [V::Scalar; 3],
    pub(super) want_kappa: bool,
    pub(super) want_nu: bool,
    pub(super) markers: Vec<BatchedMarker<V::Scalar>>,
    /// `1/L²`, `w_x = η/L²`, `w_R = η/8`, `η`.
    pub(super) inv_l2: f64,
    pub(super) wx: f64,
    pub(super) wr: f64,
    pub(super) eta: f64,
}

/// Where a marker sits, in the lane precision.
#[derive(Clone, Copy, Debug)]
pub(super) struct BatchedMarker<S> {
    /// Element of its position, `x(s_m) = x_k + a·R_k·ν_k`.
    pub element: usize,
    /// `a = s_m − s_node[k]`.
    pub offset: S,
    /// `None`: the base frame; `Some(i)`: the frame `R_i·Exp(h·κ_i)` (`i = n − 1`: the tip
    /// frame, `h = 0` and no curvature).
    pub attach: Option<usize>,
    /// Whether the orientation goes through `Exp(h·κ_i)` (`Between`).
    pub between: bool,
    /// `h = s_m − c_i`.
    pub h: S,
}

/// One marker's measured pose in every lane.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct MeasuredLanes<V> {
    pub x: V3<V>,
    pub r: M3<V>,
    /// 1 where the marker is valid, 0 where not (its pose is then zero).
    pub valid: V,
}

/// Per-thread buffers of a [`BatchedObjective`]: the inputs (coefficients and measured
/// markers per lane), the outputs (`∂J/∂α` per lane) and what the reverse sweep reads back.
/// Allocated once; evaluations are allocation-free.
#[derive(Clone, Debug)]
pub struct BatchedScratch<V: Lanes> {
    /// `α_j` per lane, one lane vector per coefficient: fill before an evaluation.
    pub coefficients: Vec<V>,
    /// `∂J/∂α_j` per lane after [`BatchedObjective::value_and_gradient`].
    pub gradient: Vec<V>,
    pub(super) measured: Vec<MeasuredLanes<V>>,
    /// Per Voronoi point: `κ_i` and the Rodrigues coefficients `(a, b, c)` of `D0_i κ_i`.
    pub(super) kappa: Vec<V3<V>>,
    pub(super) coef: Vec<V3<V>>,
    /// Per element: `ν_k` (when the map changes `ν`).
    pub(super) nu: Vec<V3<V>>,
    /// Per marker: model position and frame, the frame of its position element, its
    /// `φ_m = h·κ_i` with `(a, b, c)`.
    pub(super) marker_x: Vec<V3<V>>,
    pub(super) marker_r: Vec<M3<V>>,
    pub(super) marker_frame: Vec<M3<V>>,
    pub(super) marker_phi: Vec<V3<V>>,
    pub(super) marker_coef: Vec<V3<V>>,
    /// Per marker: `R_kᵀ g_x`, `Exp(h κ)·g_R` and `h·Jr(h κ)ᵀ g_R`.
    pub(super) g_body: Vec<V3<V>>,
    pub(super) g_rot: Vec<V3<V>>,
    pub(super) g_kappa: Vec<V3<V>>,
}

/// The parts of `J` per lane.
#[derive(Clone, Copy, Debug, Default)]
pub struct BatchedTerms<V> {
    /// Elastic energy `U`.
    pub energy: V,
    /// Mismatch `Φ` over the valid markers.
    pub mismatch: V,
    /// `J = U + η/2·Φ`.
    pub value: V,
}

impl<V: Lanes> BatchedObjective<V> {
    /// The batched form of `objective` on `arm` through `map`.
    ///
    /// # Panics
    /// If the map is on another grid than the arm.
    #[must_use]
    pub fn new(objective: &Objective, arm: &Arm, map: &LinearStrainMap) -> BatchedObjective<V> {
        let n = arm.elements();
        assert_eq!(map.elements(), n, "map and arm on different grids");
        let s = |v: f64| V::Scalar::from_f64(v);
        let s3 = |v: Vec3| [s(v[0]), s(v[1]), s(v[2])];
        let p = map.parameters();
        let spans: [Range<usize>; 6] =
            core::array::from_fn(|c| map.span(crate::strain::StrainComponent::ALL[c]));
        let kappa_stride: usize = spans[..3].iter().map(ExactSizeIterator::len).sum();
        let nu_stride: usize = spans[3..].iter().map(ExactSizeIterator::len).sum();
        let mut kappa_columns = Vec::with_capacity((n - 1) * kappa_stride);
        for i in 0..n - 1 {
            let block = map.kappa_block(i);
            for (a, span) in spans[..3].iter().enumerate() {
                kappa_columns.extend(span.clone().map(|j| s(block[a * p + j])));
            }
        }
        let mut nu_columns = Vec::with_capacity(n * nu_stride);
        for k in 0..n {
            let block = map.nu_block(k);
            for (a, span) in spans[3..].iter().enumerate() {
                nu_columns.extend(span.clone().map(|j| s(block[a * p + j])));
            }
        }
        let w = energy_weights(arm);
        let mask = objective.free_strains();
        let free = |nu: bool| {
            let f = mask.factors(nu);
            [s(f[0]), s(f[1]), s(f[2])]
        };
        let markers = arm
            .markers()
            .iter()
            .map(|loc| {
                let (attach, between, h) = match loc.orientation {
                    OrientationSource::Base => (None, false, 0.0),
                    OrientationSource::Between { voronoi, h } => (Some(voronoi), true, h),
                    OrientationSource::Tip => (Some(n - 1), false, 0.0),
                };
                BatchedMarker {
                    element: loc.element,
                    offset: s(loc.offset),
                    attach,
                    between,
                    h: s(h),
                }
            })
            .collect();
        let length = arm.length();
        let base = arm.base();
        BatchedObjective {
            elements: n,
            parameters: p,
            l0: arm.rest_lengths().iter().map(|v| s(*v)).collect(),
            d0: arm.rest_voronoi_lengths().iter().map(|v| s(*v)).collect(),
            base_r: base.lab_from_material.0,
            base_x: base.position.0,
            kappa_offset: map.offset().kappa.iter().map(|v| s3(*v)).collect(),
            nu_offset: map.offset().nu.iter().map(|v| s3(*v)).collect(),
            nu_active: map.changes().1 && nu_stride > 0,
            spans,
            kappa_columns,
            kappa_stride,
            nu_columns,
            nu_stride,
            kappa_weight: w.kappa.iter().map(|v| s3(*v)).collect(),
            nu_weight: w.nu.iter().map(|v| s3(*v)).collect(),
            kappa_rest: arm.rest_strain().kappa.iter().map(|v| s3(*v)).collect(),
            nu_rest: arm.rest_strain().nu.iter().map(|v| s3(*v)).collect(),
            kappa_free: free(false),
            nu_free: free(true),
            want_kappa: mask.any_kappa(),
            want_nu: mask.any_nu(),
            markers,
            inv_l2: 1.0 / (length * length),
            wx: objective.position_weight(),
            wr: objective.rotation_weight(),
            eta: objective.eta(),
        }
    }

    /// Number of coefficients `P`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.parameters
    }

    /// Number of markers.
    #[must_use]
    pub fn markers(&self) -> usize {
        self.markers.len()
    }

    /// Buffers for one thread.
    #[must_use]
    pub fn scratch(&self) -> BatchedScratch<V> {
        let n = self.elements;
        let m = self.markers.len();
        let z3 = [V::zero(); 3];
        let z33 = [z3; 3];
        BatchedScratch {
            coefficients: vec![V::zero(); self.parameters],
            gradient: vec![V::zero(); self.parameters],
            measured: vec![MeasuredLanes::default(); m],
            kappa: vec![z3; n - 1],
            coef: vec![z3; n - 1],
            nu: vec![z3; if self.nu_active { n } else { 0 }],
            marker_x: vec![z3; m],
            marker_r: vec![z33; m],
            marker_frame: vec![z33; m],
            marker_phi: vec![z3; m],
            marker_coef: vec![z3; m],
            g_body: vec![z3; m],
            g_rot: vec![z3; m],
            g_kappa: vec![z3; m],
        }
    }

    /// `J` per lane at `scratch.coefficients` against the measured markers of each lane.
    /// Allocation-free.
    ///
    /// # Panics
    /// If the scratch was made for another objective.
    pub fn value(&self, scratch: &mut BatchedScratch<V>) -> BatchedTerms<V> {
        self.check(scratch);
        V::evaluate::<false>(self, scratch, false)
    }

    /// `J` per lane and `∂J/∂α` per lane (into `scratch.gradient`), by one forward and one
    /// reverse sweep over the lanes. Entries of components the arm holds fixed do not
    /// contribute. Allocation-free.
    ///
    /// # Panics
    /// If the scratch was made for another objective.
    pub fn value_and_gradient(&self, scratch: &mut BatchedScratch<V>) -> BatchedTerms<V> {
        self.check(scratch);
        V::evaluate::<true>(self, scratch, false)
    }

    /// [`value_and_gradient`](Self::value_and_gradient) on the portable build even where
    /// the CPU has AVX2 and FMA (for tests of that build).
    #[doc(hidden)]
    pub fn value_and_gradient_portable(&self, scratch: &mut BatchedScratch<V>) -> BatchedTerms<V> {
        self.check(scratch);
        V::evaluate::<true>(self, scratch, true)
    }

    fn check(&self, scratch: &BatchedScratch<V>) {
        assert!(
            scratch.coefficients.len() == self.parameters
                && scratch.gradient.len() == self.parameters
                && scratch.measured.len() == self.markers.len()
                && scratch.kappa.len() + 1 == self.elements,
            "scratch made for another batched objective"
        );
    }
}

impl<V: Lanes> BatchedScratch<V> {
    /// Sets the measured pose of marker `m` in `lane`; an invalid marker drops out of that
    /// lane's `Φ` (its pose is not looked at, so it may hold NaN).
    ///
    /// # Panics
    /// If `m` or `lane` is out of range.
    pub fn set_marker(&mut self, lane: usize, m: usize, position: Vec3, r: &Mat3, valid: bool) {
        let [r0, r1, r2] = r.0;
        let [x0, x1, x2] = position.0;
        self.set_pose(
            lane,
            m,
            &[
                x0, x1, x2, r0[0], r0[1], r0[2], r1[0], r1[1], r1[2], r2[0], r2[1], r2[2],
            ],
            valid,
        );
    }

    /// [`set_marker`](Self::set_marker) from 12 numbers: the position, then `R` row by row.
    ///
    /// # Panics
    /// If `m` or `lane` is out of range.
    #[inline]
    pub fn set_pose(&mut self, lane: usize, m: usize, pose: &[f64; 12], valid: bool) {
        assert!(lane < V::LANES, "lane {lane} of {}", V::LANES);
        let d = &mut self.measured[m];
        let (zero, one) = (V::Scalar::ZERO, V::Scalar::ONE);
        if !valid {
            for i in 0..3 {
                d.x[i].set_lane(lane, zero);
                for j in 0..3 {
                    d.r[i][j].set_lane(lane, zero);
                }
            }
            d.valid.set_lane(lane, zero);
            return;
        }
        let s = V::Scalar::from_f64;
        for i in 0..3 {
            d.x[i].set_lane(lane, s(pose[i]));
            for j in 0..3 {
                d.r[i][j].set_lane(lane, s(pose[3 + 3 * i + j]));
            }
        }
        d.valid.set_lane(lane, one);
    }

    /// Sets every marker of `lane` from `frame` (valid flags included).
    ///
    /// # Panics
    /// If the frame has another number of markers than the arm.
    pub fn set_frame(&mut self, lane: usize, frame: &MarkerFrame) {
        assert_eq!(
            frame.len(),
            self.measured.len(),
            "frame and arm have different marker counts"
        );
        for m in 0..frame.len() {
            self.set_marker(
                lane,
                m,
                frame.position[m],
                &frame.lab_from_material[m],
                frame.valid[m],
            );
        }
    }

    /// Sets the coefficients of `lane`.
    ///
    /// # Panics
    /// If `alpha` has another length than the coefficients.
    pub fn set_coefficients(&mut self, lane: usize, alpha: &[f64]) {
        assert_eq!(alpha.len(), self.coefficients.len(), "coefficient count");
        for (c, a) in self.coefficients.iter_mut().zip(alpha) {
            c.set_lane(lane, V::Scalar::from_f64(*a));
        }
    }
}

macro_rules! dispatch {
    ($store:ident, $avx:ident, $fused:ident) => {
        impl Sealed for $store {
            #[inline]
            fn evaluate<const GRAD: bool>(
                o: &BatchedObjective<$store>,
                s: &mut BatchedScratch<$store>,
                portable: bool,
            ) -> BatchedTerms<$store> {
                #[cfg(target_arch = "x86_64")]
                if !portable && crate::cpu::has_avx2_fma() {
                    // SAFETY: the CPU has the features `$fused` is compiled for.
                    return unsafe { $fused::<GRAD>(o, s) };
                }
                let _ = portable;
                kernel::evaluate::<Plain<$store>, GRAD>(o, s)
            }
        }

        /// The kernel on AVX registers with fused multiply–add.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn $fused<const GRAD: bool>(
            o: &BatchedObjective<$store>,
            s: &mut BatchedScratch<$store>,
        ) -> BatchedTerms<$store> {
            kernel::evaluate::<$avx, GRAD>(o, s)
        }
    };
}

dispatch!(F32x8, Avx8, evaluate_avx8);
dispatch!(F64x4, Avx4, evaluate_avx4);
