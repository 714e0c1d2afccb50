//! The validated arm: description plus everything derived from it once (grid, stiffness,
//! masses, marker locations).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::markers::MarkerLocation;
use super::spec::ArmSpec;
use super::{ArmError, presets};
use crate::linalg::{Mat3, Vec3};
use crate::se3::Pose;
use crate::strain::{Strain, StrainMask};

/// A soft arm as a discrete Cosserat rod: the validated [`ArmSpec`] and the quantities
/// derived from it exactly as PyElastica derives them (docs/conventions.md §1, §4;
/// `elastica/rod/factory_function.py` of PyElastica 1.0):
///
/// ```text
/// A_k = π r_k²,  I1 = I2 = A²/(4π),  I3 = 2·I1
/// S_k = diag(α_c·G·A_k, α_c·G·A_k, E·A_k)                      (elements)
/// B_i = (B̃_{i+1}·l0_{i+1} + B̃_i·l0_i)/(l0_i + l0_{i+1}),  B̃ = diag(E·I1, E·I2, G·I3)  (Voronoi)
/// m_j = ½ρV_{j−1} + ½ρV_j,  V_k = π r_k²·l0_k,  J_k = ρ·l0_k·diag(I1, I2, I3)
/// ```
///
/// Serialises as its [`ArmSpec`]; deserialising validates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ArmSpec", into = "ArmSpec")]
pub struct Arm {
    spec: ArmSpec,
    rest_lengths: Vec<f64>,
    rest_voronoi_lengths: Vec<f64>,
    node_arc_lengths: Vec<f64>,
    element_centres: Vec<f64>,
    element_radius: Vec<f64>,
    bend_stiffness: Vec<Vec3>,
    shear_stiffness: Vec<Vec3>,
    mass: Vec<f64>,
    volume: Vec<f64>,
    mass_second_moment: Vec<Vec3>,
    rest_strain: Strain,
    base: Pose,
    markers: Vec<MarkerLocation>,
}

impl TryFrom<ArmSpec> for Arm {
    type Error = ArmError;
    fn try_from(spec: ArmSpec) -> Result<Arm, ArmError> {
        Arm::from_spec(spec)
    }
}

impl From<Arm> for ArmSpec {
    fn from(arm: Arm) -> ArmSpec {
        arm.spec
    }
}

fn check_positive(field: &str, v: f64) -> Result<(), ArmError> {
    if !v.is_finite() || v <= 0.0 {
        return Err(ArmError::invalid(
            field,
            format!("must be a positive finite number, got {v}"),
        ));
    }
    Ok(())
}

fn check_len<T>(field: &str, v: &[T], expected: usize, what: &str) -> Result<(), ArmError> {
    if v.len() != expected {
        return Err(ArmError::invalid(
            field,
            format!(
                "has {} entries but the arm needs {expected} ({what})",
                v.len()
            ),
        ));
    }
    Ok(())
}

fn check_unit(field: &str, v: Vec3) -> Result<(), ArmError> {
    if !v.is_finite() || (v.norm() - 1.0).abs() > 1e-9 {
        return Err(ArmError::invalid(
            field,
            format!("must be a unit vector, got {:?} (norm {})", v.0, v.norm()),
        ));
    }
    Ok(())
}

impl Arm {
    /// Validates a description and derives the grid, stiffness, masses and markers.
    ///
    /// # Errors
    /// [`ArmError::Invalid`] naming the first field that is wrong.
    pub fn from_spec(spec: ArmSpec) -> Result<Arm, ArmError> {
        let n = spec.elements;
        if n < 2 {
            return Err(ArmError::invalid(
                "elements",
                format!("must be at least 2, got {n}"),
            ));
        }
        check_positive("length", spec.length)?;
        let length = spec.length;
        let rest_lengths = match &spec.rest_lengths {
            Some(l0) => {
                check_len("rest_lengths", l0, n, "one per element")?;
                for (k, &l) in l0.iter().enumerate() {
                    check_positive(&format!("rest_lengths[{k}]"), l)?;
                }
                let total: f64 = l0.iter().sum();
                if (total - length).abs() > 1e-9 * length {
                    return Err(ArmError::invalid(
                        "rest_lengths",
                        format!("sum to {total} m but `length` is {length} m; make them agree"),
                    ));
                }
                l0.clone()
            }
            None => vec![length / n as f64; n],
        };
        let rest_voronoi_lengths: Vec<f64> = rest_lengths
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1]))
            .collect();
        let mut node_arc_lengths = Vec::with_capacity(n + 1);
        let mut s = 0.0;
        node_arc_lengths.push(0.0);
        for &l in &rest_lengths {
            s += l;
            node_arc_lengths.push(s);
        }
        // The last node sits at L exactly, whatever the rounding of the sum.
        node_arc_lengths[n] = length;
        let element_centres: Vec<f64> = (0..n)
            .map(|k| node_arc_lengths[k] + 0.5 * rest_lengths[k])
            .collect();

        // Cross-section
        let cs = &spec.cross_section;
        let given = [
            cs.radius.is_some(),
            cs.element_radius.is_some(),
            cs.node_radius.is_some(),
        ];
        if given.iter().filter(|g| **g).count() != 1 {
            return Err(ArmError::invalid(
                "cross_section",
                "must give exactly one of `radius`, `element_radius` (n values) or `node_radius` (n + 1 values)",
            ));
        }
        let element_radius = if let Some(r) = cs.radius {
            check_positive("cross_section.radius", r)?;
            vec![r; n]
        } else if let Some(r) = &cs.element_radius {
            check_len("cross_section.element_radius", r, n, "one per element")?;
            for (k, &v) in r.iter().enumerate() {
                check_positive(&format!("cross_section.element_radius[{k}]"), v)?;
            }
            r.clone()
        } else {
            let r = cs.node_radius.as_ref().expect("checked above");
            check_len("cross_section.node_radius", r, n + 1, "one per node")?;
            for (j, &v) in r.iter().enumerate() {
                check_positive(&format!("cross_section.node_radius[{j}]"), v)?;
            }
            r.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect()
        };

        let mat = &spec.material;
        check_positive("material.youngs_modulus", mat.youngs_modulus)?;
        check_positive("material.shear_modulus", mat.shear_modulus)?;
        check_positive("material.density", mat.density)?;
        check_positive("material.shear_factor", mat.shear_factor)?;
        let (e, g, rho, alpha_c) = (
            mat.youngs_modulus,
            mat.shear_modulus,
            mat.density,
            mat.shear_factor,
        );

        // PyElastica's factory function, in its order of operations.
        let pi = std::f64::consts::PI;
        let area: Vec<f64> = element_radius.iter().map(|r| pi * r * r).collect();
        let i1: Vec<f64> = area.iter().map(|a| a * a / (4.0 * pi)).collect();
        let bend_element: Vec<Vec3> = i1
            .iter()
            .map(|&i| Vec3::new(e * i, e * i, g * (2.0 * i)))
            .collect();
        let derived_bend: Vec<Vec3> = (0..n - 1)
            .map(|i| {
                let (la, lb) = (rest_lengths[i], rest_lengths[i + 1]);
                Vec3(core::array::from_fn(|a| {
                    (bend_element[i + 1][a] * lb + bend_element[i][a] * la) / (lb + la)
                }))
            })
            .collect();
        let derived_shear: Vec<Vec3> = area
            .iter()
            .map(|&a| Vec3::new(alpha_c * g * a, alpha_c * g * a, e * a))
            .collect();
        let (bend_stiffness, shear_stiffness) = match &spec.stiffness {
            Some(st) => {
                check_len(
                    "stiffness.bend",
                    &st.bend,
                    n - 1,
                    "one per Voronoi point, n − 1",
                )?;
                check_len("stiffness.shear", &st.shear, n, "one per element")?;
                for (i, b) in st.bend.iter().enumerate() {
                    for a in 0..3 {
                        check_positive(&format!("stiffness.bend[{i}][{a}]"), b[a])?;
                    }
                }
                for (k, b) in st.shear.iter().enumerate() {
                    for a in 0..3 {
                        check_positive(&format!("stiffness.shear[{k}][{a}]"), b[a])?;
                    }
                }
                (st.bend.clone(), st.shear.clone())
            }
            None => (derived_bend, derived_shear),
        };
        let volume: Vec<f64> = element_radius
            .iter()
            .zip(&rest_lengths)
            .map(|(r, l)| pi * r.powi(2) * l)
            .collect();
        let mut mass = vec![0.0; n + 1];
        for k in 0..n {
            mass[k] += 0.5 * rho * volume[k];
        }
        for k in 0..n {
            mass[k + 1] += 0.5 * rho * volume[k];
        }
        let mass_second_moment: Vec<Vec3> = (0..n)
            .map(|k| {
                let dl = rho * rest_lengths[k];
                Vec3::new(i1[k] * dl, i1[k] * dl, 2.0 * i1[k] * dl)
            })
            .collect();

        // Rest strain
        let mut rest_strain = Strain::straight(n);
        if let Some(rs) = &spec.rest_strain {
            if let Some(k) = &rs.kappa {
                check_len(
                    "rest_strain.kappa",
                    k,
                    n - 1,
                    "one per Voronoi point, n − 1",
                )?;
                if k.iter().any(|v| !v.is_finite()) {
                    return Err(ArmError::invalid(
                        "rest_strain.kappa",
                        "holds NaN or infinity",
                    ));
                }
                rest_strain.kappa = k.clone();
            }
            if let Some(v) = &rs.nu {
                check_len("rest_strain.nu", v, n, "one per element")?;
                if v.iter().any(|v| !v.is_finite()) {
                    return Err(ArmError::invalid("rest_strain.nu", "holds NaN or infinity"));
                }
                rest_strain.nu = v.clone();
            }
        }

        // Base pose
        let b = &spec.base;
        if !b.position.is_finite() {
            return Err(ArmError::invalid("base.position", "holds NaN or infinity"));
        }
        check_unit("base.d1", b.d1)?;
        check_unit("base.d3", b.d3)?;
        if b.d1.dot(b.d3).abs() > 1e-9 {
            return Err(ArmError::invalid(
                "base.d1",
                format!(
                    "must be orthogonal to base.d3 (d1·d3 = {:e})",
                    b.d1.dot(b.d3)
                ),
            ));
        }
        let d2 = b.d3.cross(b.d1);
        let base = Pose {
            lab_from_material: Mat3::from_columns(b.d1, d2, b.d3),
            position: b.position,
        };

        // Markers
        let s_m = &spec.markers.arc_lengths;
        if s_m.is_empty() {
            return Err(ArmError::invalid(
                "markers.arc_lengths",
                "is empty; give at least one marker",
            ));
        }
        let mut markers = Vec::with_capacity(s_m.len());
        for (m, &s) in s_m.iter().enumerate() {
            let field = format!("markers.arc_lengths[{m}]");
            if !s.is_finite() || s <= 0.0 || s > length * (1.0 + 1e-12) {
                return Err(ArmError::invalid(
                    field,
                    format!("= {s} m lies outside (0, L] with L = {length} m"),
                ));
            }
            if m > 0 && s <= s_m[m - 1] {
                return Err(ArmError::invalid(
                    field,
                    format!(
                        "= {s} m is not greater than the previous marker ({} m); sort the markers from base to tip",
                        s_m[m - 1]
                    ),
                ));
            }
            markers.push(MarkerLocation::locate(
                s.min(length),
                &node_arc_lengths,
                &element_centres,
            ));
        }

        // Reconstruction defaults
        let rec = &spec.reconstruction;
        if rec.basis_functions == 0 {
            return Err(ArmError::invalid(
                "reconstruction.basis_functions",
                "must be at least 1",
            ));
        }
        if rec.hidden_layers.is_empty() || rec.hidden_layers.contains(&0) {
            return Err(ArmError::invalid(
                "reconstruction.hidden_layers",
                "must list positive layer widths, e.g. [32, 16]",
            ));
        }
        check_positive("reconstruction.eta", rec.eta)?;
        if let Some(t) = rec.basis_tolerance {
            check_positive("reconstruction.basis_tolerance", t)?;
        }
        if rec.basis_strains.is_some_and(|m| m.count() == 0) {
            return Err(ArmError::invalid(
                "reconstruction.basis_strains",
                "names no component; list at least one (kappa1 … nu3) or leave it out",
            ));
        }
        if spec.free_strains.count() == 0 {
            return Err(ArmError::invalid(
                "free_strains",
                "is empty; list the components to reconstruct, e.g. [\"kappa1\", \"kappa2\", \"kappa3\"]",
            ));
        }
        if spec.name.trim().is_empty() {
            return Err(ArmError::invalid("name", "is empty; give the arm a name"));
        }

        Ok(Arm {
            spec,
            rest_lengths,
            rest_voronoi_lengths,
            node_arc_lengths,
            element_centres,
            element_radius,
            bend_stiffness,
            shear_stiffness,
            mass,
            volume,
            mass_second_moment,
            rest_strain,
            base,
            markers,
        })
    }

    /// A built-in arm by name (`br2`, `octopus`).
    ///
    /// # Errors
    /// [`ArmError::Unknown`] for any other name.
    pub fn preset(name: &str) -> Result<Arm, ArmError> {
        let spec = presets::spec(name).ok_or_else(|| ArmError::Unknown(name.to_string()))?;
        Arm::from_spec(spec)
    }

    /// A preset name or the path of a `.toml` / `.json` arm file.
    ///
    /// # Errors
    /// As [`Arm::preset`] and [`Arm::load`].
    pub fn resolve(preset_or_path: &str) -> Result<Arm, ArmError> {
        if presets::spec(preset_or_path).is_some() {
            return Arm::preset(preset_or_path);
        }
        let path = Path::new(preset_or_path);
        if path.exists() {
            return Arm::load(path);
        }
        Err(ArmError::Unknown(preset_or_path.to_string()))
    }

    /// Reads an arm file; `.json` is JSON, anything else TOML.
    ///
    /// # Errors
    /// [`ArmError::Io`], [`ArmError::Toml`], [`ArmError::Json`] or [`ArmError::Invalid`].
    pub fn load(path: &Path) -> Result<Arm, ArmError> {
        let text = std::fs::read_to_string(path).map_err(|source| ArmError::Io {
            path: path.display().to_string(),
            source,
        })?;
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            Arm::from_json_str(&text)
        } else {
            Arm::from_toml_str(&text)
        }
    }

    /// Parses and validates TOML.
    ///
    /// # Errors
    /// [`ArmError::Toml`] or [`ArmError::Invalid`].
    pub fn from_toml_str(text: &str) -> Result<Arm, ArmError> {
        let spec: ArmSpec = toml::from_str(text).map_err(|e| ArmError::Toml(e.to_string()))?;
        Arm::from_spec(spec)
    }

    /// Parses and validates JSON.
    ///
    /// # Errors
    /// [`ArmError::Json`] or [`ArmError::Invalid`].
    pub fn from_json_str(text: &str) -> Result<Arm, ArmError> {
        let spec: ArmSpec =
            serde_json::from_str(text).map_err(|e| ArmError::Json(e.to_string()))?;
        Arm::from_spec(spec)
    }

    /// The description as TOML.
    #[must_use]
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(&self.spec).expect("an arm description always serialises")
    }

    /// The description as JSON (one line).
    #[must_use]
    pub fn to_json_string(&self) -> String {
        serde_json::to_string(&self.spec).expect("an arm description always serialises")
    }

    /// The description this arm was built from.
    #[must_use]
    pub fn spec(&self) -> &ArmSpec {
        &self.spec
    }

    /// Name of the arm.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// Number of elements `n`.
    #[must_use]
    pub fn elements(&self) -> usize {
        self.rest_lengths.len()
    }

    /// Rest length `L` \[m\].
    #[must_use]
    pub fn length(&self) -> f64 {
        self.spec.length
    }

    /// Rest element lengths `l0_k` (n) \[m\].
    #[must_use]
    pub fn rest_lengths(&self) -> &[f64] {
        &self.rest_lengths
    }

    /// Rest Voronoi lengths `D0_i = (l0_i + l0_{i+1})/2` (n − 1) \[m\].
    #[must_use]
    pub fn rest_voronoi_lengths(&self) -> &[f64] {
        &self.rest_voronoi_lengths
    }

    /// Node arc lengths `s_node[j] = Σ_{k<j} l0_k` (n + 1) \[m\].
    #[must_use]
    pub fn node_arc_lengths(&self) -> &[f64] {
        &self.node_arc_lengths
    }

    /// Element centres `c_k = s_node[k] + l0_k/2` (n) \[m\].
    #[must_use]
    pub fn element_centres(&self) -> &[f64] {
        &self.element_centres
    }

    /// Element radii `r_k` (n) \[m\].
    #[must_use]
    pub fn element_radius(&self) -> &[f64] {
        &self.element_radius
    }

    /// Diagonal of the bend/twist stiffness `B_i` on the Voronoi points (n − 1) [N m²].
    #[must_use]
    pub fn bend_stiffness(&self) -> &[Vec3] {
        &self.bend_stiffness
    }

    /// Diagonal of the shear/stretch stiffness `S_k` on the elements (n) \[N\].
    #[must_use]
    pub fn shear_stiffness(&self) -> &[Vec3] {
        &self.shear_stiffness
    }

    /// Nodal masses `m_j` (n + 1) \[kg\].
    #[must_use]
    pub fn mass(&self) -> &[f64] {
        &self.mass
    }

    /// Element rest volumes `V_k` (n) \[m³\].
    #[must_use]
    pub fn volume(&self) -> &[f64] {
        &self.volume
    }

    /// Diagonal of the element mass second moment `J_k = ρ l0_k diag(I1, I2, I3)` [kg m²].
    #[must_use]
    pub fn mass_second_moment(&self) -> &[Vec3] {
        &self.mass_second_moment
    }

    /// Total mass \[kg\].
    #[must_use]
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Rest strains `κ°`, `ν°`.
    #[must_use]
    pub fn rest_strain(&self) -> &Strain {
        &self.rest_strain
    }

    /// Base pose `(R_0, x_0)`: element 0's frame and node 0.
    #[must_use]
    pub fn base(&self) -> &Pose {
        &self.base
    }

    /// Marker locations, base to tip.
    #[must_use]
    pub fn markers(&self) -> &[MarkerLocation] {
        &self.markers
    }

    /// Marker arc lengths `s_m` \[m\].
    #[must_use]
    pub fn marker_arc_lengths(&self) -> &[f64] {
        &self.spec.markers.arc_lengths
    }

    /// Number of markers `N_m`.
    #[must_use]
    pub fn marker_count(&self) -> usize {
        self.markers.len()
    }

    /// The free strain components.
    #[must_use]
    pub fn free_strains(&self) -> StrainMask {
        self.spec.free_strains
    }

    /// Default weight `η` of the mismatch.
    #[must_use]
    pub fn eta(&self) -> f64 {
        self.spec.reconstruction.eta
    }

    /// The same arm with another weight `η` of the marker mismatch in `J = U + η/2·Φ`
    /// (`reconstruction.eta`; the rod and its markers are unchanged, so
    /// [`difference`](Self::difference) finds none).
    ///
    /// # Errors
    /// [`ArmError::Invalid`] unless `eta` is positive and finite.
    pub fn with_eta(&self, eta: f64) -> Result<Arm, ArmError> {
        let mut spec = self.spec.clone();
        spec.reconstruction.eta = eta;
        Arm::from_spec(spec)
    }

    /// The same arm with other marker arc lengths.
    ///
    /// # Errors
    /// [`ArmError::Invalid`] when the arc lengths are not in `(0, L]` or not increasing.
    pub fn with_markers(&self, arc_lengths: Vec<f64>) -> Result<Arm, ArmError> {
        let mut spec = self.spec.clone();
        spec.markers.arc_lengths = arc_lengths;
        Arm::from_spec(spec)
    }

    /// The same arm with other free strain components (e.g. the stretch `ν3` reconstructed
    /// on an arm whose preset holds it at rest; its stiffness `EA` then enters `U`).
    ///
    /// # Errors
    /// [`ArmError`] when no component is free.
    pub fn with_free_strains(&self, free: StrainMask) -> Result<Arm, ArmError> {
        let mut spec = self.spec.clone();
        spec.free_strains = free;
        Arm::from_spec(spec)
    }

    /// Whether `other` describes the same rod and marker layout (names may differ):
    /// grid, stiffness, rest strain, base pose and marker arc lengths agree to `1e-12`
    /// relative. Returns the first difference found. The reconstruction settings (which
    /// strains are free, `η`, basis sizes) are not part of the rod: a recording of an arm
    /// serves every reconstruction of it.
    #[must_use]
    pub fn difference(&self, other: &Arm) -> Option<String> {
        fn close(a: f64, b: f64) -> bool {
            (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
        }
        fn close_all(a: &[f64], b: &[f64]) -> bool {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y))
        }
        fn flat(v: &[Vec3]) -> Vec<f64> {
            v.iter().flat_map(|x| x.0).collect()
        }
        if self.elements() != other.elements() {
            return Some(format!(
                "{} elements vs {}",
                self.elements(),
                other.elements()
            ));
        }
        if !close_all(&self.rest_lengths, &other.rest_lengths) {
            return Some("rest lengths differ".into());
        }
        if !close_all(self.marker_arc_lengths(), other.marker_arc_lengths()) {
            return Some(format!(
                "marker arc lengths {:?} vs {:?}",
                self.marker_arc_lengths(),
                other.marker_arc_lengths()
            ));
        }
        if !close_all(&flat(&self.bend_stiffness), &flat(&other.bend_stiffness))
            || !close_all(&flat(&self.shear_stiffness), &flat(&other.shear_stiffness))
        {
            return Some("stiffness differs".into());
        }
        if self.rest_strain.max_abs_diff(&other.rest_strain) > 1e-12 {
            return Some("rest strains differ".into());
        }
        if (self.base.lab_from_material - other.base.lab_from_material).max_abs() > 1e-12
            || (self.base.position - other.base.position).max_abs() > 1e-12
        {
            return Some("base poses differ".into());
        }
        None
    }
}
