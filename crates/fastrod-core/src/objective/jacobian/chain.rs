//! The closed-form ("geometric") Jacobian of a serial chain: the marker poses with respect
//! to every free strain of the arm, one column per variable (`reference/adjoint/README.md`
//! §4), the counterpart of the [tangent sweep](super::tangent) for the full strain field.
//!
//! A change `δκ_i` turns everything beyond frame `i+1` about node `x_{i+1}` by the spatial
//! vector `ω = W_i·δκ_i`, `W_i = D0_i·R_{i+1}·Jr(D0_i κ_i)`; a change `δν_k` moves every
//! later node by `l0_k·R_k·δν_k`:
//! ```text
//! ∂φ(s_m)/∂κ_i = W_i               (frames past the marker's span; h·R(s)·Jr(hκ_i) on it)
//! ∂x(s_m)/∂κ_i = W_i × (x(s_m) − x_{i+1})   (elements before the marker's)
//! ∂x(s_m)/∂ν_k = l0_k·R_k          (a_m·R_k in the marker's own element)
//! ```
//! (The tangent sweep sums the same columns through a basis: `J_basis = J_chain·A`, which
//! the tests check together with finite differences of both.) A marker's columns vanish
//! beyond its place on the arm, so its rows are written only up to its
//! [`extent`](ChainJacobian::marker_rows): that is what keeps `lm-full`'s solve `O(n·m²)`.

use crate::arm::{Arm, OrientationSource};
use crate::kinematics::Posture;
use crate::linalg::{Mat3, Vec3};
use crate::se3::Pose;
use crate::so3;
use crate::strain::{Strain, StrainComponent};

/// One free strain: component `axis` of `κ` on Voronoi point `grid` (`nu == false`) or of
/// `ν` on element `grid`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StrainVariable {
    /// Whether it is a shear/stretch `ν` (else a curvature `κ`).
    pub nu: bool,
    /// The grid point: the Voronoi point of `κ`, the element of `ν`.
    pub grid: usize,
    /// The component's axis (0, 1, 2).
    pub axis: usize,
}

impl StrainVariable {
    /// Its value in `strain`.
    #[inline]
    #[must_use]
    pub fn get(&self, strain: &Strain) -> f64 {
        if self.nu {
            strain.nu[self.grid].0[self.axis]
        } else {
            strain.kappa[self.grid].0[self.axis]
        }
    }

    /// Its place in `strain`.
    #[inline]
    pub fn get_mut<'s>(&self, strain: &'s mut Strain) -> &'s mut f64 {
        if self.nu {
            &mut strain.nu[self.grid].0[self.axis]
        } else {
            &mut strain.kappa[self.grid].0[self.axis]
        }
    }

    /// The strain component.
    #[must_use]
    pub fn component(&self) -> StrainComponent {
        StrainComponent::ALL[self.axis + if self.nu { 3 } else { 0 }]
    }
}

/// The free strains of an arm as variables, grid point by grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct StrainVariables {
    vars: Vec<StrainVariable>,
    /// Per grid point `g`, the number of variables at grid points `≤ g`.
    grid_end: Vec<usize>,
}

impl StrainVariables {
    /// The variables of `arm` in the order of [`layout`](Self::layout).
    #[must_use]
    pub fn new(arm: &Arm) -> StrainVariables {
        let n = arm.elements();
        let vars: Vec<StrainVariable> = StrainVariables::layout(arm)
            .into_iter()
            .map(|(c, grid)| StrainVariable {
                nu: !c.is_curvature(),
                grid,
                axis: c.axis(),
            })
            .collect();
        // the variables up to grid point g are a prefix (the order within a point does not
        // matter, the prefix does)
        let mut grid_end = vec![0; n];
        for (i, v) in vars.iter().enumerate() {
            grid_end[v.grid] = i + 1;
        }
        for g in 1..n {
            grid_end[g] = grid_end[g].max(grid_end[g - 1]);
        }
        StrainVariables { vars, grid_end }
    }

    /// The order of the variables, `(component, grid point)` each: grid point by grid
    /// point (`g = 0, 1, …, n − 1`), at each the arm's free components in
    /// [`StrainComponent::ALL`] order (`κ₁ κ₂ κ₃ ν₁ ν₂ ν₃`; the curvatures, on the `n − 1`
    /// Voronoi points, are absent at `g = n − 1`).
    #[must_use]
    pub fn layout(arm: &Arm) -> Vec<(StrainComponent, usize)> {
        let n = arm.elements();
        let free = arm.free_strains();
        (0..n)
            .flat_map(|g| {
                free.components()
                    .filter(move |c| !(c.is_curvature() && g + 1 >= n))
                    .map(move |c| (c, g))
            })
            .collect()
    }

    /// The variables.
    #[must_use]
    pub fn as_slice(&self) -> &[StrainVariable] {
        &self.vars
    }

    /// Number of variables `N`.
    #[must_use]
    pub fn len(&self) -> usize {
        self.vars.len()
    }

    /// Whether the arm has no free strain.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }

    /// The number of variables at grid points `≤ grid`: the columns that can move a
    /// point of the arm up to there.
    #[must_use]
    pub fn prefix(&self, grid: usize) -> usize {
        self.grid_end[grid]
    }
}

/// The per-element rotation columns `W_i` of the closed-form Jacobian at one posture, and
/// each marker's rows from them (allocation-free once made).
#[derive(Clone, Debug)]
pub struct ChainJacobian {
    /// `W_i = D0_i·R_{i+1}·Jr(D0_i κ_i)` per Voronoi point.
    rotation_columns: Vec<Mat3>,
}

impl ChainJacobian {
    /// Scratch space for `arm`.
    #[must_use]
    pub fn new(arm: &Arm) -> ChainJacobian {
        ChainJacobian {
            rotation_columns: vec![Mat3::ZERO; arm.elements().saturating_sub(1)],
        }
    }

    /// Prepares the columns at `strain` and its `posture`:
    /// `W_i = D0_i·R_{i+1}·Jr(D0_i κ_i)`.
    pub fn prepare(&mut self, arm: &Arm, strain: &Strain, posture: &Posture) {
        let d0 = arm.rest_voronoi_lengths();
        for (i, w) in self.rotation_columns.iter_mut().enumerate() {
            *w = posture.lab_from_material[i + 1]
                * so3::right_jacobian(strain.kappa[i] * d0[i])
                * d0[i];
        }
    }

    /// The rows of marker `m` (at model pose `pose`, from the posture of the last
    /// [`prepare`](Self::prepare)): `scale.0·∂x(s_m)/∂z` into the three rows of `position`
    /// and `scale.1·∂φ(s_m)/∂z` (spatial, `δR = hat(δφ)·R`) into the three rows of
    /// `rotation`, row `a` at `[a·stride..]`, for the variables `z` that move the marker;
    /// returns their number, the marker's extent (the entries past it are not written:
    /// they are zero).
    ///
    /// # Panics
    /// If a buffer is shorter than `2·stride + extent`, or `stride < extent`.
    #[allow(clippy::too_many_arguments)]
    pub fn marker_rows(
        &self,
        arm: &Arm,
        vars: &StrainVariables,
        strain: &Strain,
        posture: &Posture,
        pose: &Pose,
        m: usize,
        scale: (f64, f64),
        position: &mut [f64],
        rotation: &mut [f64],
        stride: usize,
    ) -> usize {
        let n = arm.elements();
        let l0 = arm.rest_lengths();
        let loc = &arm.markers()[m];
        let (sx, sr) = scale;
        let k_m = loc.element;
        // the last grid point any of the marker's rows depends on
        let (span, partial) = match loc.orientation {
            OrientationSource::Base => (0, None),
            OrientationSource::Tip => (n - 1, None),
            OrientationSource::Between { voronoi, h } => (voronoi, Some((voronoi, h))),
        };
        let last = k_m.max(span.min(n.saturating_sub(2)));
        let extent = vars.prefix(last);
        assert!(extent <= stride, "row stride {stride} < extent {extent}");
        let partial_rotation = partial
            .map(|(j, h)| pose.lab_from_material * so3::right_jacobian(strain.kappa[j] * h) * h);
        for (j, var) in vars.vars[..extent].iter().enumerate() {
            let (dx, dphi) = if var.nu {
                let k = var.grid;
                let a = if k < k_m {
                    l0[k]
                } else if k == k_m {
                    loc.offset
                } else {
                    0.0
                };
                (
                    posture.lab_from_material[k].column(var.axis) * a,
                    Vec3::ZERO,
                )
            } else {
                let i = var.grid;
                let w = self.rotation_columns[i].column(var.axis);
                let dphi = match loc.orientation {
                    OrientationSource::Base => Vec3::ZERO,
                    OrientationSource::Tip => w,
                    OrientationSource::Between { voronoi, .. } => {
                        if i < voronoi {
                            w
                        } else if i == voronoi {
                            partial_rotation.expect("between centres").column(var.axis)
                        } else {
                            Vec3::ZERO
                        }
                    }
                };
                let dx = if i < k_m {
                    w.cross(pose.position - posture.position[i + 1])
                } else {
                    Vec3::ZERO
                };
                (dx, dphi)
            };
            for a in 0..3 {
                position[a * stride + j] = sx * dx.0[a];
                rotation[a * stride + j] = sr * dphi.0[a];
            }
        }
        extent
    }
}
