//! The PCA strain basis: per free strain component, standardise the profiles, eigen-decompose
//! their correlation matrix, keep the leading eigenvectors.

use fastrod_core::{Arm, LinearStrainMap, Strain, StrainComponent, StrainMask};
use nalgebra::{DMatrix, SymmetricEigen};

use crate::LearnError;

/// How many basis functions to keep per free strain component.
#[derive(Clone, Debug, PartialEq)]
pub enum ComponentCount {
    /// The same count for every free component (the arm preset's `basis_functions`).
    Each(usize),
    /// One count per free component, in the order `κ1, κ2, κ3, ν1, ν2, ν3` of the free ones.
    PerComponent(Vec<usize>),
    /// Per component, the smallest count whose explained variance reaches this fraction
    /// (in `(0, 1]`).
    ExplainedVariance(f64),
    /// Per component, the smallest count (at most `max`) whose posture error on runs held
    /// out of the fit is at most `tolerance`·L ([`select_counts`](crate::basis::select_counts);
    /// needs a dataset with runs: [`StrainBasis::fit_dataset`]).
    PostureError {
        /// The largest mean centreline error allowed, as a fraction of L.
        tolerance: f64,
        /// The most functions per component.
        max: usize,
    },
}

/// Options of [`StrainBasis::fit`].
#[derive(Clone, Debug, PartialEq)]
pub struct BasisOptions {
    /// Basis functions per component.
    pub components: ComponentCount,
    /// Use every `frame_stride`-th frame of a dataset in [`StrainBasis::fit_dataset`] (the
    /// published BR2 pipeline keeps every 2nd frame). (default: `1`)
    pub frame_stride: usize,
    /// The strain components to reduce: the basis' arm is the dataset's with these free
    /// (e.g. the stretch `ν3` of BR2, whose description holds it at rest). `None`: the
    /// arm's own `free_strains`.
    pub free_strains: Option<StrainMask>,
}

/// The most functions per component the dataset-driven selection tries.
pub const MAX_SELECTED_FUNCTIONS: usize = 8;

impl BasisOptions {
    /// Fixed sizes: `reconstruction.basis_functions` per free component of the arm (for
    /// BR2 the reference publication's basis: 3 per curvature).
    #[must_use]
    pub fn for_arm(arm: &Arm) -> BasisOptions {
        BasisOptions {
            components: ComponentCount::Each(arm.spec().reconstruction.basis_functions),
            frame_stride: 1,
            free_strains: None,
        }
    }

    /// The arm's recommended basis, `fastrod reduce`'s default: its
    /// `reconstruction.basis_strains` reduced (BR2: bend, twist and the stretch `ν3`), the
    /// sizes chosen from the dataset by `reconstruction.basis_tolerance`
    /// ([`ComponentCount::PostureError`], for [`StrainBasis::fit_dataset`]); an arm without
    /// those settings gets [`for_arm`](Self::for_arm).
    #[must_use]
    pub fn recommended(arm: &Arm) -> BasisOptions {
        let rec = &arm.spec().reconstruction;
        BasisOptions {
            components: match rec.basis_tolerance {
                Some(tolerance) => ComponentCount::PostureError {
                    tolerance,
                    max: MAX_SELECTED_FUNCTIONS,
                },
                None => ComponentCount::Each(rec.basis_functions),
            },
            frame_stride: 1,
            free_strains: rec.basis_strains,
        }
    }
}

/// The basis of one strain component `i`:
/// ```text
/// ε_i(s) = mean_i(s) + std_i(s) · Σ_j α_ij φ_ij(s)
/// ```
/// `φ_ij` are orthonormal eigenvectors of the correlation matrix of the standardised
/// profiles `z = (ε_i − mean_i)/std_i` (Jolliffe, *Principal Component Analysis*, §2.3).
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentBasis {
    /// The strain component.
    pub component: StrainComponent,
    /// `mean_i(s)` per grid point (population mean over the frames).
    pub mean: Vec<f64>,
    /// `std_i(s)` per grid point (population standard deviation); `0` where the component is
    /// constant over the dataset (no division: the standardised value is taken as 0).
    pub std: Vec<f64>,
    /// The kept eigenvectors `φ_ij`, each with one value per grid point, by decreasing
    /// eigenvalue; empty for a component that is constant everywhere.
    pub functions: Vec<Vec<f64>>,
    /// Explained variance ratio `λ_j / Σ λ` of every eigenvalue, decreasing (sums to 1;
    /// empty for a constant component). The first `functions.len()` entries are kept.
    pub spectrum: Vec<f64>,
}

impl ComponentBasis {
    /// The explained variance ratios of the kept functions.
    #[must_use]
    pub fn explained(&self) -> &[f64] {
        &self.spectrum[..self.functions.len()]
    }

    /// Whether the component is constant over the dataset (it contributes its mean only).
    #[must_use]
    pub fn is_constant(&self) -> bool {
        self.spectrum.is_empty()
    }
}

/// A PCA strain basis of a dataset on one arm, as the linear map `ε = ε̄ + A·α`
/// (ε̄: the dataset mean on the free components, the rest strain on the others; column
/// `j` of `A`: `std_i(s)·φ_ij(s)` on component `i`).
///
/// Also keeps the dataset's own coefficients' mean and covariance, which the sampler
/// draws training coefficients from.
#[derive(Clone, Debug, PartialEq)]
pub struct StrainBasis {
    pub(crate) arm: Arm,
    pub(crate) components: Vec<ComponentBasis>,
    pub(crate) coefficient_mean: Vec<f64>,
    /// Row-major `P × P`.
    pub(crate) coefficient_covariance: Vec<f64>,
    pub(crate) frames: usize,
    pub(crate) map: LinearStrainMap,
    /// The frame-to-frame statistics of the dataset's coefficients (from
    /// [`fit_dataset`](Self::fit_dataset); `None` for bases fitted on frames without time,
    /// and in files written before fastrod stored them).
    pub(crate) temporal: Option<crate::basis::TemporalStatistics>,
}

/// A standard deviation below `STD_TOLERANCE·(1 + |mean|)` is taken as a constant profile.
pub const STD_TOLERANCE: f64 = 1e-10;

impl StrainBasis {
    /// Fits the basis to the strains of a dataset (one [`Strain`] per frame).
    ///
    /// Per free component `i`, with the profiles `ε_i^t(s)` of the `T` frames:
    /// ```text
    /// mean_i(s) = 1/T Σ_t ε_i^t(s),   std_i(s)² = 1/T Σ_t (ε_i^t(s) − mean_i(s))²
    /// z^t(s)    = (ε_i^t(s) − mean_i(s)) / std_i(s)      (0 where std_i(s) ≈ 0)
    /// C         = 1/T Σ_t z^t z^tᵀ = Φ Λ Φᵀ             (correlation matrix, eigenpairs)
    /// α_ij^t    = φ_ijᵀ z^t                              (the frame's coefficients)
    /// ```
    ///
    /// # Errors
    /// [`LearnError::TooFewFrames`] when `T − 1` is less than a requested count,
    /// [`LearnError::Dataset`] for a frame on another grid or with NaN,
    /// [`LearnError::ComponentCounts`] / [`LearnError::Option`] for bad counts.
    pub fn fit(
        arm: &Arm,
        strains: &[Strain],
        opts: &BasisOptions,
    ) -> Result<StrainBasis, LearnError> {
        let freed;
        let arm = match opts.free_strains {
            Some(mask) if mask != arm.free_strains() => {
                freed = arm
                    .with_free_strains(mask)
                    .map_err(|e| LearnError::Option {
                        option: "--free-strains",
                        problem: e.to_string(),
                    })?;
                &freed
            }
            _ => arm,
        };
        let n = arm.elements();
        let t = strains.len();
        for (f, s) in strains.iter().enumerate() {
            if s.elements() != n || s.kappa.len() + 1 != n {
                return Err(LearnError::Dataset {
                    frame: f,
                    problem: format!(
                        "the strain has {} elements but the arm `{}` has {n}; use the arm the dataset was made for",
                        s.elements(),
                        arm.name()
                    ),
                });
            }
            if !s.is_finite() {
                return Err(LearnError::Dataset {
                    frame: f,
                    problem: "the strain holds NaN or infinity; drop or repair the frame".into(),
                });
            }
        }
        let free: Vec<StrainComponent> = arm.free_strains().components().collect();
        if free.is_empty() {
            return Err(LearnError::Option {
                option: "the arm",
                problem: format!(
                    "`{}` has no free strain components; set `free_strains` in the arm description",
                    arm.name()
                ),
            });
        }
        let counts = requested_counts(arm, &free, &opts.components)?;
        if t < 2 {
            let requested = counts
                .iter()
                .map(|k| match k {
                    Keep::Count(k) => *k,
                    Keep::Variance(_) => 1,
                })
                .max()
                .unwrap_or(1);
            return Err(LearnError::TooFewFrames {
                component: free[0],
                frames: t,
                available: 0,
                requested,
            });
        }
        let mut components = Vec::with_capacity(free.len());
        let mut coefficients: Vec<Vec<f64>> = vec![Vec::new(); t];
        for (c, count) in free.iter().zip(&counts) {
            let (basis, coeffs) = fit_component(*c, strains, n, count)?;
            for (row, a) in coefficients.iter_mut().zip(coeffs) {
                row.extend(a);
            }
            components.push(basis);
        }
        let p: usize = components.iter().map(|c| c.functions.len()).sum();
        let mut mean = vec![0.0; p];
        for row in &coefficients {
            for (m, a) in mean.iter_mut().zip(row) {
                *m += a / t as f64;
            }
        }
        let mut cov = vec![0.0; p * p];
        for row in &coefficients {
            for i in 0..p {
                for j in 0..p {
                    cov[i * p + j] += (row[i] - mean[i]) * (row[j] - mean[j]) / t as f64;
                }
            }
        }
        StrainBasis::from_parts(arm.clone(), components, mean, cov, t)
    }

    /// [`fit`](Self::fit) on every `opts.frame_stride`-th frame of a strain dataset, with
    /// the frame-to-frame statistics of the coefficients over all its frames
    /// ([`TemporalStatistics`](crate::basis::TemporalStatistics)).
    ///
    /// # Errors
    /// As [`fit`](Self::fit); [`LearnError::Option`] for a zero stride.
    pub fn fit_dataset(
        dataset: &fastrod_io::StrainDataset,
        opts: &BasisOptions,
    ) -> Result<StrainBasis, LearnError> {
        if opts.frame_stride == 0 {
            return Err(LearnError::Option {
                option: "BasisOptions::frame_stride",
                problem: "is 0; keep every frame with 1, every 2nd with 2".into(),
            });
        }
        let strains: Vec<Strain> = dataset
            .frames
            .iter()
            .step_by(opts.frame_stride)
            .map(|f| f.strain.clone())
            .collect();
        let mut basis = match opts.components {
            ComponentCount::PostureError { tolerance, max } => {
                let chosen = crate::basis::select_counts(
                    dataset,
                    opts.free_strains,
                    opts.frame_stride,
                    tolerance,
                    max,
                )?;
                let counts =
                    ComponentCount::PerComponent(chosen.iter().map(|c| c.chosen).collect());
                StrainBasis::fit(
                    &dataset.arm,
                    &strains,
                    &BasisOptions {
                        components: counts,
                        ..opts.clone()
                    },
                )?
            }
            _ => StrainBasis::fit(&dataset.arm, &strains, opts)?,
        };
        // the motion statistics on every frame (not only the strided ones)
        let frames: Vec<(f64, i64, &Strain)> = dataset
            .frames
            .iter()
            .map(|f| (f.time, f.run, &f.strain))
            .collect();
        basis.temporal = crate::basis::TemporalStatistics::estimate(&basis, &frames);
        Ok(basis)
    }

    /// The frame-to-frame statistics of the dataset's coefficients (the process noise of
    /// the temporal filter), when the basis was fitted on a dataset with runs and times.
    #[must_use]
    pub fn temporal(&self) -> Option<&crate::basis::TemporalStatistics> {
        self.temporal.as_ref()
    }

    /// Assembles a basis and its linear map from its parts (checked).
    pub(crate) fn from_parts(
        arm: Arm,
        components: Vec<ComponentBasis>,
        coefficient_mean: Vec<f64>,
        coefficient_covariance: Vec<f64>,
        frames: usize,
    ) -> Result<StrainBasis, LearnError> {
        let n = arm.elements();
        let mut offset = arm.rest_strain().clone();
        let mut columns = Vec::new();
        for cb in &components {
            for (i, m) in cb.mean.iter().enumerate() {
                *offset.get_mut(cb.component, i) = *m;
            }
            for phi in &cb.functions {
                let profile: Vec<f64> = phi.iter().zip(&cb.std).map(|(f, s)| f * s).collect();
                columns.push((cb.component, profile));
            }
        }
        debug_assert_eq!(offset.elements(), n);
        let map = LinearStrainMap::from_component_profiles(offset, &columns).map_err(|e| {
            LearnError::Dataset {
                frame: 0,
                problem: format!("the basis cannot be built: {e}"),
            }
        })?;
        Ok(StrainBasis {
            arm,
            components,
            coefficient_mean,
            coefficient_covariance,
            frames,
            map,
            temporal: None,
        })
    }

    /// The arm the basis was fitted on.
    #[must_use]
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// `ε = ε̄ + A·α`, ready for `Objective::value_and_gradient_coefficients`.
    #[must_use]
    pub fn map(&self) -> &LinearStrainMap {
        &self.map
    }

    /// Number of coefficients `P` (basis functions over all components).
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.map.parameters()
    }

    /// Per free component, its basis (mean, std, functions, spectrum).
    #[must_use]
    pub fn components(&self) -> &[ComponentBasis] {
        &self.components
    }

    /// Per free component, the explained variance ratio of each kept function.
    #[must_use]
    pub fn explained_variance(&self) -> Vec<(StrainComponent, Vec<f64>)> {
        self.components
            .iter()
            .map(|c| (c.component, c.explained().to_vec()))
            .collect()
    }

    /// Mean of the dataset's own coefficients (≈ 0 by construction).
    #[must_use]
    pub fn coefficient_mean(&self) -> &[f64] {
        &self.coefficient_mean
    }

    /// Covariance of the dataset's own coefficients, row-major `P × P` (diagonal `λ_j`).
    #[must_use]
    pub fn coefficient_covariance(&self) -> &[f64] {
        &self.coefficient_covariance
    }

    /// Standard deviation of each coefficient over the dataset.
    #[must_use]
    pub fn coefficient_std(&self) -> Vec<f64> {
        let p = self.parameters();
        (0..p)
            .map(|j| self.coefficient_covariance[j * p + j].max(0.0).sqrt())
            .collect()
    }

    /// Number of frames the basis was fitted on.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The strain field of coefficients `α`.
    ///
    /// # Panics
    /// If `alpha` does not have [`parameters`](Self::parameters) entries.
    #[must_use]
    pub fn strain(&self, alpha: &[f64]) -> Strain {
        self.map.apply(alpha)
    }

    /// The coefficients of a strain field: its projection `α_ij = φ_ijᵀ z` onto the basis.
    ///
    /// # Panics
    /// If the strain is on another grid.
    #[must_use]
    pub fn project(&self, strain: &Strain) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.parameters());
        for cb in &self.components {
            for phi in &cb.functions {
                let mut a = 0.0;
                for (i, f) in phi.iter().enumerate() {
                    if cb.std[i] > 0.0 {
                        a += f * (strain.get(cb.component, i) - cb.mean[i]) / cb.std[i];
                    }
                }
                out.push(a);
            }
        }
        out
    }

    /// A short text table: per component, the explained variance of each kept function
    /// and their sum.
    #[must_use]
    pub fn variance_table(&self) -> String {
        let mut s =
            String::from("component  functions  explained variance (per function)  total\n");
        for cb in &self.components {
            if cb.is_constant() {
                s.push_str(&format!(
                    "{:<9}  {:>9}  constant over the dataset (mean only)\n",
                    cb.component.name(),
                    0
                ));
                continue;
            }
            let per: Vec<String> = cb.explained().iter().map(|v| format!("{v:.4}")).collect();
            let total: f64 = cb.explained().iter().sum();
            s.push_str(&format!(
                "{:<9}  {:>9}  {:<33}  {:.6}\n",
                cb.component.name(),
                cb.functions.len(),
                per.join(" "),
                total
            ));
        }
        s
    }
}

/// What to keep of one component.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Keep {
    Count(usize),
    Variance(f64),
}

fn requested_counts(
    arm: &Arm,
    free: &[StrainComponent],
    counts: &ComponentCount,
) -> Result<Vec<Keep>, LearnError> {
    match counts {
        ComponentCount::Each(k) => Ok(vec![Keep::Count(*k); free.len()]),
        ComponentCount::PerComponent(v) => {
            if v.len() != free.len() {
                return Err(LearnError::ComponentCounts {
                    arm: arm.name().to_string(),
                    expected: free.len(),
                    got: v.len(),
                    names: free.iter().map(|c| c.name()).collect::<Vec<_>>().join(", "),
                });
            }
            Ok(v.iter().map(|k| Keep::Count(*k)).collect())
        }
        ComponentCount::ExplainedVariance(f) => {
            if !(f.is_finite() && *f > 0.0 && *f <= 1.0) {
                return Err(LearnError::Option {
                    option: "BasisOptions::components",
                    problem: format!("is {f}; give a fraction in (0, 1], e.g. 0.99"),
                });
            }
            Ok(vec![Keep::Variance(*f); free.len()])
        }
        ComponentCount::PostureError { .. } => Err(LearnError::Option {
            option: "--posture-tolerance",
            problem: "chooses the counts from held-out runs, which plain strain frames do not have; fit on a dataset (StrainBasis::fit_dataset)".into(),
        }),
    }
}

/// Fits one component; returns its basis and the coefficients of every frame.
pub(crate) fn fit_component(
    c: StrainComponent,
    strains: &[Strain],
    n: usize,
    count: &Keep,
) -> Result<(ComponentBasis, Vec<Vec<f64>>), LearnError> {
    let t = strains.len();
    let g = c.grid_len(n);
    let tf = t as f64;
    let mut mean = vec![0.0; g];
    for s in strains {
        for (i, m) in mean.iter_mut().enumerate() {
            *m += s.get(c, i) / tf;
        }
    }
    let mut std = vec![0.0; g];
    for s in strains {
        for (i, sd) in std.iter_mut().enumerate() {
            let d = s.get(c, i) - mean[i];
            *sd += d * d / tf;
        }
    }
    for (sd, m) in std.iter_mut().zip(&mean) {
        *sd = sd.sqrt();
        if *sd <= STD_TOLERANCE * (1.0 + m.abs()) {
            *sd = 0.0;
        }
    }
    // standardised profiles, T × G
    let mut z = vec![0.0; t * g];
    for (f, s) in strains.iter().enumerate() {
        for i in 0..g {
            if std[i] > 0.0 {
                z[f * g + i] = (s.get(c, i) - mean[i]) / std[i];
            }
        }
    }
    let zm = DMatrix::from_row_slice(t, g, &z);
    let corr = (zm.transpose() * &zm) / tf;
    let eig = SymmetricEigen::new(corr);
    let mut order: Vec<usize> = (0..g).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let lambda: Vec<f64> = order.iter().map(|&j| eig.eigenvalues[j].max(0.0)).collect();
    let total: f64 = lambda.iter().sum();
    let constant = std.iter().all(|s| *s == 0.0) || total <= 0.0;
    let spectrum: Vec<f64> = if constant {
        Vec::new()
    } else {
        lambda.iter().map(|l| l / total).collect()
    };
    let keep = if constant {
        0
    } else {
        match count {
            Keep::Count(k) => *k,
            Keep::Variance(target) => {
                let target = *target;
                let mut acc = 0.0;
                let mut k = 0;
                while k < spectrum.len() && acc < target - 1e-12 {
                    acc += spectrum[k];
                    k += 1;
                }
                k.max(1)
            }
        }
    };
    let available = (t - 1).min(g);
    if keep > available {
        return Err(LearnError::TooFewFrames {
            component: c,
            frames: t,
            available,
            requested: keep,
        });
    }
    let mut functions = Vec::with_capacity(keep);
    for &j in order.iter().take(keep) {
        let mut phi: Vec<f64> = eig.eigenvectors.column(j).iter().copied().collect();
        // a deterministic sign: the largest entry is positive
        let big = phi
            .iter()
            .copied()
            .max_by(|a, b| a.abs().total_cmp(&b.abs()))
            .unwrap_or(1.0);
        if big < 0.0 {
            phi.iter_mut().for_each(|v| *v = -*v);
        }
        functions.push(phi);
    }
    let coeffs = (0..t)
        .map(|f| {
            let zf = &z[f * g..(f + 1) * g];
            functions
                .iter()
                .map(|phi| phi.iter().zip(zf).map(|(a, b)| a * b).sum())
                .collect()
        })
        .collect();
    Ok((
        ComponentBasis {
            component: c,
            mean,
            std,
            functions,
            spectrum,
        },
        coeffs,
    ))
}
