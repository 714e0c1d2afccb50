//! The basis file: a NumPy `.npz` with the arm embedded.
//!
//! Arrays (every one `f64` unless said; `<c>` is a free component name, `kappa1` … `nu3`):
//!
//! | array | shape | meaning |
//! |---|---|---|
//! | `format` | () string | `fastrod-basis 1` |
//! | `arm` | () string | the arm description as JSON |
//! | `frames` | () | frames the basis was fitted on |
//! | `mean_<c>` | (G) | `mean_i(s)`, G = n−1 for κ, n for ν |
//! | `std_<c>` | (G) | `std_i(s)` (0 where constant) |
//! | `components_<c>` | (N_b, G) | the kept eigenvectors `φ_ij` (standardised space) |
//! | `explained_variance_<c>` | (G) or (0,) | every eigenvalue's explained variance ratio, decreasing (the first N_b are kept) |
//! | `coefficient_mean`, `coefficient_covariance` | (P), (P, P) | of the dataset's own coefficients |
//! | `process_random_walk`, `process_acceleration` | (P, P), (P, P) | optional: the process noise of the coefficients from frame to frame ([`TemporalStatistics`](crate::basis::TemporalStatistics)) |
//! | `process_frame_interval`, `process_increments` | (), () | optional: the dataset's frame interval \[s\] and the number of frame pairs |
//! | `offset_kappa`, `offset_nu` | (3, n−1), (3, n) | `ε̄` (for NumPy users) |
//! | `columns_kappa`, `columns_nu` | (P, 3, n−1), (P, 3, n) | the columns of `A`: `ε = ε̄ + Σ_j α_j A_j` |
//!
//! Coefficients are ordered component by component (free components in the order
//! `κ1, κ2, κ3, ν1, ν2, ν3`), by decreasing eigenvalue within a component.

use std::path::Path;

use fastrod_core::{Arm, StrainComponent};
use fastrod_io::npz::{NpzIn, NpzOut};

use crate::LearnError;
use crate::basis::{ComponentBasis, StrainBasis};

/// The `format` tag of a basis file.
pub const BASIS_FORMAT: &str = "fastrod-basis 1";

/// Looks up an array by name: its shape and row-major data.
pub(crate) type ArrayLookup<'a> = dyn Fn(&str) -> Option<(Vec<usize>, Vec<f64>)> + 'a;

/// A named `f64` array (row-major).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct NamedArray {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

fn array(name: impl Into<String>, shape: Vec<usize>, data: Vec<f64>) -> NamedArray {
    NamedArray {
        name: name.into(),
        shape,
        data,
    }
}

impl StrainBasis {
    /// The numeric arrays of the basis (names as in the basis file).
    pub(crate) fn arrays(&self) -> Vec<NamedArray> {
        let n = self.arm.elements();
        let p = self.parameters();
        let mut out = vec![array("frames", vec![], vec![self.frames as f64])];
        for cb in &self.components {
            let name = cb.component.name();
            let g = cb.mean.len();
            out.push(array(format!("mean_{name}"), vec![g], cb.mean.clone()));
            out.push(array(format!("std_{name}"), vec![g], cb.std.clone()));
            out.push(array(
                format!("components_{name}"),
                vec![cb.functions.len(), g],
                cb.functions.concat(),
            ));
            out.push(array(
                format!("explained_variance_{name}"),
                vec![cb.spectrum.len()],
                cb.spectrum.clone(),
            ));
        }
        out.push(array(
            "coefficient_mean",
            vec![p],
            self.coefficient_mean.clone(),
        ));
        out.push(array(
            "coefficient_covariance",
            vec![p, p],
            self.coefficient_covariance.clone(),
        ));
        let off = self.map.offset();
        let axis_major = |v: &[fastrod_core::Vec3]| -> Vec<f64> {
            (0..3).flat_map(|a| v.iter().map(move |x| x[a])).collect()
        };
        out.push(array(
            "offset_kappa",
            vec![3, n - 1],
            axis_major(&off.kappa),
        ));
        out.push(array("offset_nu", vec![3, n], axis_major(&off.nu)));
        let (mut ck, mut cn) = (Vec::new(), Vec::new());
        for j in 0..p {
            let col = self.map.column(j);
            ck.extend(axis_major(&col.kappa));
            cn.extend(axis_major(&col.nu));
        }
        out.push(array("columns_kappa", vec![p, 3, n - 1], ck));
        out.push(array("columns_nu", vec![p, 3, n], cn));
        if let Some(t) = &self.temporal {
            out.push(array(
                "process_random_walk",
                vec![p, p],
                t.random_walk.clone(),
            ));
            out.push(array(
                "process_acceleration",
                vec![p, p],
                t.acceleration.clone(),
            ));
            out.push(array(
                "process_frame_interval",
                vec![],
                vec![t.frame_interval],
            ));
            out.push(array(
                "process_increments",
                vec![],
                vec![t.increments as f64],
            ));
        }
        out
    }

    /// Rebuilds a basis from its arrays; `get` returns an array's shape and data.
    pub(crate) fn from_arrays(
        arm: Arm,
        path: &str,
        get: &ArrayLookup<'_>,
    ) -> Result<StrainBasis, LearnError> {
        let bad = |problem: String| LearnError::File {
            path: path.to_string(),
            problem,
        };
        let need = |name: &str, shape: Option<&[usize]>| -> Result<Vec<f64>, LearnError> {
            let (s, d) = get(name).ok_or_else(|| {
                bad(format!(
                    "array `{name}` is missing; is this a basis written by `fastrod reduce`?"
                ))
            })?;
            if let Some(expected) = shape
                && s != expected
            {
                return Err(bad(format!(
                    "array `{name}` has shape {s:?}, expected {expected:?}"
                )));
            }
            if d.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("array `{name}` holds NaN or infinity")));
            }
            Ok(d)
        };
        let n = arm.elements();
        let frames = need("frames", Some(&[]))?[0];
        let mut components = Vec::new();
        for c in arm.free_strains().components() {
            let name = c.name();
            let g = c.grid_len(n);
            let mean = need(&format!("mean_{name}"), Some(&[g]))?;
            let std = need(&format!("std_{name}"), Some(&[g]))?;
            if std.iter().any(|s| *s < 0.0) {
                return Err(bad(format!("array `std_{name}` has negative entries")));
            }
            let fname = format!("components_{name}");
            let (shape, _) = get(&fname).unwrap_or((vec![0, g], Vec::new()));
            if shape.len() != 2 || shape[1] != g {
                return Err(bad(format!(
                    "array `{fname}` has shape {shape:?}, expected (N_b, {g})"
                )));
            }
            let flat = if shape[0] == 0 {
                Vec::new()
            } else {
                need(&fname, None)?
            };
            let functions: Vec<Vec<f64>> = flat.chunks_exact(g).map(<[f64]>::to_vec).collect();
            let sname = format!("explained_variance_{name}");
            let spectrum = match get(&sname) {
                Some((s, _)) if s.len() == 1 && s[0] == 0 => Vec::new(),
                Some(_) => need(&sname, None)?,
                None => Vec::new(),
            };
            if spectrum.len() < functions.len() {
                return Err(bad(format!(
                    "array `{sname}` has {} entries but {} functions are kept",
                    spectrum.len(),
                    functions.len()
                )));
            }
            components.push(ComponentBasis {
                component: c,
                mean,
                std,
                functions,
                spectrum,
            });
        }
        let p: usize = components.iter().map(|c| c.functions.len()).sum();
        let mean = need("coefficient_mean", Some(&[p]))?;
        let cov = need("coefficient_covariance", Some(&[p, p]))?;
        let mut basis = StrainBasis::from_parts(arm, components, mean, cov, frames as usize)?;
        // optional (files written before fastrod stored them have none)
        if get("process_random_walk").is_some() {
            let random_walk = need("process_random_walk", Some(&[p, p]))?;
            let acceleration = need("process_acceleration", Some(&[p, p]))?;
            let frame_interval = need("process_frame_interval", Some(&[]))?[0];
            let increments = need("process_increments", Some(&[]))?[0];
            if frame_interval.is_nan() || frame_interval <= 0.0 {
                return Err(bad(format!(
                    "array `process_frame_interval` is {frame_interval}, not a positive time"
                )));
            }
            basis.temporal = Some(crate::basis::TemporalStatistics {
                random_walk,
                acceleration,
                frame_interval,
                increments: increments as usize,
            });
        }
        Ok(basis)
    }

    /// Writes the arm and the basis arrays into an open archive (not the format tag).
    pub(crate) fn write_into(&self, out: &mut NpzOut) -> Result<(), LearnError> {
        out.string("arm", &self.arm.to_json_string())?;
        for a in self.arrays() {
            out.f64(&a.name, &a.shape, a.data)?;
        }
        Ok(())
    }

    /// Reads a basis from an open archive (a basis or a training-set file).
    pub(crate) fn read_from(npz: &NpzIn) -> Result<StrainBasis, LearnError> {
        let path = npz.path().to_string();
        let json = npz.string(
            "arm",
            "; is this a basis or training set written by `fastrod reduce` / `sample`?",
        )?;
        let arm = Arm::from_json_str(&json).map_err(|source| LearnError::Arm {
            path: path.clone(),
            source,
        })?;
        let get = |name: &str| -> Option<(Vec<usize>, Vec<f64>)> {
            if !npz.has(name) {
                return None;
            }
            npz.f64(name, "")
                .ok()
                .map(|a| (a.shape().to_vec(), a.iter().copied().collect()))
        };
        StrainBasis::from_arrays(arm, &path, &get)
    }

    /// Writes the basis file (`.npz`, the arrays of the module documentation).
    ///
    /// # Errors
    /// [`LearnError::Io`] when the file cannot be written.
    pub fn write_npz(&self, path: &Path) -> Result<(), LearnError> {
        let mut out = NpzOut::create(path, false)?;
        out.string("format", BASIS_FORMAT)?;
        self.write_into(&mut out)?;
        out.finish()?;
        Ok(())
    }

    /// Reads a basis file (or the basis embedded in a training-set file).
    ///
    /// # Errors
    /// [`LearnError::Io`] / [`LearnError::File`] naming the missing or malformed array,
    /// [`LearnError::Arm`] for an invalid embedded arm.
    pub fn read_npz(path: &Path) -> Result<StrainBasis, LearnError> {
        let npz = NpzIn::open(path)?;
        StrainBasis::read_from(&npz)
    }
}

/// The component names of a basis, for messages: `kappa1, kappa2, kappa3`.
#[must_use]
pub fn component_names(components: &[StrainComponent]) -> String {
    components
        .iter()
        .map(|c| c.name())
        .collect::<Vec<_>>()
        .join(", ")
}
