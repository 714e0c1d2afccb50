//! Linear strain parametrisations `ε = ε̄ + A·c` (a PCA basis, a network's output layer,
//! strain-rate variables), with the chain rule `∂J/∂c = Aᵀ·∂J/∂ε`.

use thiserror::Error;

use crate::arm::Arm;
use crate::dense::{axpy, dot};
use crate::objective::energy_weights;
use crate::strain::{Strain, StrainComponent};

/// Why a linear strain map could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum LinearMapError {
    /// A column or the offset has another grid than the others.
    #[error(
        "{what} has {got} elements but the map is for {expected}; build every column on the arm's grid"
    )]
    Grid {
        /// Which array.
        what: String,
        /// The map's elements.
        expected: usize,
        /// The array's elements.
        got: usize,
    },
    /// A profile has the wrong number of grid points for its component.
    #[error(
        "column {column} ({component}) has {got} values but {component} has {expected} grid points"
    )]
    ProfileLength {
        /// Column index.
        column: usize,
        /// Its component.
        component: StrainComponent,
        /// Grid points of the component.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// NaN or infinity in the offset or a column.
    #[error("{what} holds NaN or infinity")]
    NonFinite {
        /// Which array.
        what: String,
    },
}

/// `ε = ε̄ + A·c`: an offset strain field and `p` columns, each a strain field.
///
/// Stored column-minor (`[grid point][axis][column]`) so that applying the map, pulling a
/// gradient back and the forward-mode Jacobian all run over contiguous columns.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearStrainMap {
    elements: usize,
    parameters: usize,
    offset: Strain,
    /// `A_κ[(i·3 + a)·p + j]`, `(n−1)·3·p` values.
    kappa_columns: Vec<f64>,
    /// `A_ν[(k·3 + a)·p + j]`, `n·3·p` values.
    nu_columns: Vec<f64>,
    kappa_active: bool,
    nu_active: bool,
    /// Per axis of `κ` and of `ν`, the span of columns that are non-zero anywhere: a PCA
    /// basis changes one component per column, so most of each row is zero.
    spans: [std::ops::Range<usize>; 6],
}

/// The smallest column range holding every non-zero of `columns[(i·3 + axis)·p + j]`.
fn column_span(columns: &[f64], p: usize, axis: usize) -> std::ops::Range<usize> {
    let (mut lo, mut hi) = (p, 0);
    for row in columns.chunks_exact(p).skip(axis).step_by(3) {
        for (j, v) in row.iter().enumerate() {
            if *v != 0.0 {
                lo = lo.min(j);
                hi = hi.max(j + 1);
            }
        }
    }
    if lo >= hi { 0..0 } else { lo..hi }
}

impl LinearStrainMap {
    /// A map from an offset and full strain-field columns.
    ///
    /// # Errors
    /// [`LinearMapError`] when grids differ or values are not finite.
    pub fn new(offset: Strain, columns: &[Strain]) -> Result<LinearStrainMap, LinearMapError> {
        let n = offset.elements();
        if offset.kappa.len() + 1 != n {
            return Err(LinearMapError::Grid {
                what: "offset kappa".into(),
                expected: n,
                got: offset.kappa.len() + 1,
            });
        }
        if !offset.is_finite() {
            return Err(LinearMapError::NonFinite {
                what: "offset".into(),
            });
        }
        let p = columns.len();
        let mut kappa_columns = vec![0.0; (n - 1) * 3 * p];
        let mut nu_columns = vec![0.0; n * 3 * p];
        for (j, col) in columns.iter().enumerate() {
            if col.elements() != n || col.kappa.len() + 1 != n {
                return Err(LinearMapError::Grid {
                    what: format!("column {j}"),
                    expected: n,
                    got: col.elements(),
                });
            }
            if !col.is_finite() {
                return Err(LinearMapError::NonFinite {
                    what: format!("column {j}"),
                });
            }
            for i in 0..n - 1 {
                for a in 0..3 {
                    kappa_columns[(i * 3 + a) * p + j] = col.kappa[i][a];
                }
            }
            for k in 0..n {
                for a in 0..3 {
                    nu_columns[(k * 3 + a) * p + j] = col.nu[k][a];
                }
            }
        }
        let kappa_active = kappa_columns.iter().any(|v| *v != 0.0);
        let nu_active = nu_columns.iter().any(|v| *v != 0.0);
        let spans = core::array::from_fn(|c| {
            if p == 0 {
                0..0
            } else if c < 3 {
                column_span(&kappa_columns, p, c)
            } else {
                column_span(&nu_columns, p, c - 3)
            }
        });
        Ok(LinearStrainMap {
            elements: n,
            parameters: p,
            offset,
            kappa_columns,
            nu_columns,
            kappa_active,
            nu_active,
            spans,
        })
    }

    /// A map whose every column changes one component only (the form of a PCA basis):
    /// column `j` adds `c_j·profile_j(s)` to component `component_j`.
    ///
    /// # Errors
    /// [`LinearMapError`] when a profile has the wrong length or is not finite.
    pub fn from_component_profiles(
        offset: Strain,
        columns: &[(StrainComponent, Vec<f64>)],
    ) -> Result<LinearStrainMap, LinearMapError> {
        let n = offset.elements();
        let mut full = Vec::with_capacity(columns.len());
        for (j, (c, profile)) in columns.iter().enumerate() {
            let expected = c.grid_len(n);
            if profile.len() != expected {
                return Err(LinearMapError::ProfileLength {
                    column: j,
                    component: *c,
                    expected,
                    got: profile.len(),
                });
            }
            let mut col = Strain::zeros(n);
            for (i, v) in profile.iter().enumerate() {
                *col.get_mut(*c, i) = *v;
            }
            full.push(col);
        }
        LinearStrainMap::new(offset, &full)
    }

    /// Number of parameters `p`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.parameters
    }

    /// Number of elements of the grid.
    #[must_use]
    pub fn elements(&self) -> usize {
        self.elements
    }

    /// The offset `ε̄`.
    #[must_use]
    pub fn offset(&self) -> &Strain {
        &self.offset
    }

    /// Whether any column changes `κ` / `ν`.
    #[must_use]
    pub fn changes(&self) -> (bool, bool) {
        (self.kappa_active, self.nu_active)
    }

    /// The columns that can change component `c` (all others are zero in its rows).
    #[must_use]
    pub fn span(&self, c: StrainComponent) -> std::ops::Range<usize> {
        self.spans[c.index()].clone()
    }

    /// `A_κ` entries of Voronoi point `i`: `[axis][column]`, `3·p` values.
    #[inline]
    #[must_use]
    pub fn kappa_block(&self, i: usize) -> &[f64] {
        let p = self.parameters;
        &self.kappa_columns[i * 3 * p..(i + 1) * 3 * p]
    }

    /// `A_ν` entries of element `k`: `[axis][column]`, `3·p` values.
    #[inline]
    #[must_use]
    pub fn nu_block(&self, k: usize) -> &[f64] {
        let p = self.parameters;
        &self.nu_columns[k * 3 * p..(k + 1) * 3 * p]
    }

    /// Column `j` as a strain field.
    #[must_use]
    pub fn column(&self, j: usize) -> Strain {
        let n = self.elements;
        let p = self.parameters;
        let mut s = Strain::zeros(n);
        for i in 0..n - 1 {
            for a in 0..3 {
                s.kappa[i][a] = self.kappa_columns[(i * 3 + a) * p + j];
            }
        }
        for k in 0..n {
            for a in 0..3 {
                s.nu[k][a] = self.nu_columns[(k * 3 + a) * p + j];
            }
        }
        s
    }

    /// `ε = ε̄ + A·c` into `out`. Allocation-free.
    ///
    /// # Panics
    /// If `c` has another length than [`parameters`](Self::parameters) or `out` another grid.
    pub fn apply_into(&self, c: &[f64], out: &mut Strain) {
        let p = self.parameters;
        assert_eq!(c.len(), p, "expected {p} coefficients");
        assert_eq!(
            out.elements(),
            self.elements,
            "strain buffer on another grid"
        );
        if self.kappa_active {
            for (i, (o, off)) in out.kappa.iter_mut().zip(&self.offset.kappa).enumerate() {
                let block = &self.kappa_columns[i * 3 * p..(i + 1) * 3 * p];
                for a in 0..3 {
                    let r = self.spans[a].clone();
                    o[a] = off[a] + dot(&block[a * p + r.start..a * p + r.end], &c[r]);
                }
            }
        } else {
            out.kappa.copy_from_slice(&self.offset.kappa);
        }
        if self.nu_active {
            for (k, (o, off)) in out.nu.iter_mut().zip(&self.offset.nu).enumerate() {
                let block = &self.nu_columns[k * 3 * p..(k + 1) * 3 * p];
                for a in 0..3 {
                    let r = self.spans[3 + a].clone();
                    o[a] = off[a] + dot(&block[a * p + r.start..a * p + r.end], &c[r]);
                }
            }
        } else {
            out.nu.copy_from_slice(&self.offset.nu);
        }
    }

    /// `ε̄ + A·c` as a new strain field.
    #[must_use]
    pub fn apply(&self, c: &[f64]) -> Strain {
        let mut s = Strain::zeros(self.elements);
        self.apply_into(c, &mut s);
        s
    }

    /// The chain rule `out = Aᵀ·g` for a gradient `g = ∂J/∂ε`. Allocation-free.
    ///
    /// # Panics
    /// If `out` has another length than [`parameters`](Self::parameters).
    pub fn pull_back(&self, g: &Strain, out: &mut [f64]) {
        let p = self.parameters;
        assert_eq!(out.len(), p, "expected {p} outputs");
        out.fill(0.0);
        if self.kappa_active {
            for (i, gi) in g.kappa.iter().enumerate() {
                let block = &self.kappa_columns[i * 3 * p..(i + 1) * 3 * p];
                for a in 0..3 {
                    let r = self.spans[a].clone();
                    axpy(
                        &mut out[r.clone()],
                        gi[a],
                        &block[a * p + r.start..a * p + r.end],
                    );
                }
            }
        }
        if self.nu_active {
            for (k, gk) in g.nu.iter().enumerate() {
                let block = &self.nu_columns[k * 3 * p..(k + 1) * 3 * p];
                for a in 0..3 {
                    let r = self.spans[3 + a].clone();
                    axpy(
                        &mut out[r.clone()],
                        gk[a],
                        &block[a * p + r.start..a * p + r.end],
                    );
                }
            }
        }
    }

    /// The energy as a quadratic in the coefficients,
    /// `U(c) = u0 + bᵀc + ½cᵀHc` with `H = AᵀWA`, `b = AᵀW(ε̄ − ε°)`,
    /// `u0 = ½(ε̄ − ε°)ᵀW(ε̄ − ε°)` and `W` the energy weights of `arm` (free components only).
    ///
    /// # Panics
    /// If the arm has another grid.
    #[must_use]
    pub fn energy_quadratic(&self, arm: &Arm) -> EnergyQuadratic {
        assert_eq!(
            arm.elements(),
            self.elements,
            "map and arm on different grids"
        );
        let p = self.parameters;
        let w = energy_weights(arm);
        let rest = arm.rest_strain();
        let mut h = vec![0.0; p * p];
        let mut b = vec![0.0; p];
        let mut u0 = 0.0;
        let mut accumulate = |block: &[f64], weight: f64, d: f64| {
            if weight == 0.0 {
                return;
            }
            u0 += 0.5 * weight * d * d;
            for j in 0..p {
                let aj = block[j];
                if aj == 0.0 {
                    continue;
                }
                b[j] += weight * aj * d;
                for l in 0..p {
                    h[j * p + l] += weight * aj * block[l];
                }
            }
        };
        for i in 0..self.elements - 1 {
            let block = self.kappa_block(i);
            for a in 0..3 {
                let d = self.offset.kappa[i][a] - rest.kappa[i][a];
                accumulate(&block[a * p..(a + 1) * p], w.kappa[i][a], d);
            }
        }
        for k in 0..self.elements {
            let block = self.nu_block(k);
            for a in 0..3 {
                let d = self.offset.nu[k][a] - rest.nu[k][a];
                accumulate(&block[a * p..(a + 1) * p], w.nu[k][a], d);
            }
        }
        EnergyQuadratic {
            hessian: h,
            linear: b,
            constant: u0,
        }
    }
}

/// `U(c) = constant + linearᵀc + ½cᵀ·hessian·c` (see [`LinearStrainMap::energy_quadratic`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyQuadratic {
    /// `AᵀWA`, row-major `p × p`.
    pub hessian: Vec<f64>,
    /// `AᵀW(ε̄ − ε°)`.
    pub linear: Vec<f64>,
    /// `½(ε̄ − ε°)ᵀW(ε̄ − ε°)`.
    pub constant: f64,
}

impl EnergyQuadratic {
    /// `U(c)`.
    #[must_use]
    pub fn value(&self, c: &[f64]) -> f64 {
        let p = c.len();
        let mut u = self.constant + dot(&self.linear, c);
        for j in 0..p {
            u += 0.5 * c[j] * dot(&self.hessian[j * p..(j + 1) * p], c);
        }
        u
    }
}
