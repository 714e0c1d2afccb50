//! The serialisable arm description: what a user writes in TOML or JSON.

use serde::{Deserialize, Serialize};

use crate::linalg::Vec3;
use crate::strain::StrainMask;

/// An arm description exactly as written in a TOML or JSON file.
///
/// Every length is in metres, every modulus in pascal. Validate it (and compute the derived
/// grid, stiffness and masses) with [`Arm::from_spec`](crate::Arm::from_spec).
///
/// ```toml
/// name = "br2"
/// elements = 100
/// length = 0.288
/// free_strains = ["kappa1", "kappa2", "kappa3"]
///
/// [cross_section]
/// radius = 0.0048832465541139
///
/// [material]
/// youngs_modulus = 3e6
/// shear_modulus = 2e6
/// density = 700.0
/// shear_factor = 0.9642857142857143
///
/// [base]
/// position = [0.0, 0.0, 0.0]
/// d1 = [1.0, 0.0, 0.0]
/// d3 = [0.0, 0.0, -1.0]
///
/// [markers]
/// arc_lengths = [0.096, 0.192, 0.288]
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// A short name, stored with every model and recording made for this arm.
    pub name: String,
    /// Number of elements `n` (the rod has `n + 1` nodes and `n − 1` Voronoi points).
    pub elements: usize,
    /// Rest length `L` \[m\].
    pub length: f64,
    /// Rest element lengths `l0` \[m\] (`n` values summing to `L`); uniform `L/n` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest_lengths: Option<Vec<f64>>,
    /// The cross-section radius.
    pub cross_section: CrossSectionSpec,
    /// Material constants.
    pub material: MaterialSpec,
    /// Stiffness given explicitly instead of derived from the cross-section and material.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<StiffnessSpec>,
    /// Rest strains (default `κ° = 0`, `ν° = e3`: a straight, unstretched rod).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest_strain: Option<RestStrainSpec>,
    /// The clamped base pose in the arm's reference frame.
    pub base: BaseSpec,
    /// Where the markers sit along the arm.
    pub markers: MarkersSpec,
    /// Which strain components reconstruction may change; the others stay at rest.
    pub free_strains: StrainMask,
    /// Defaults for the reduction and the network of this arm.
    #[serde(default)]
    pub reconstruction: ReconstructionSpec,
}

/// The cross-section radius: exactly one of the three fields.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossSectionSpec {
    /// One radius for every element \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// One radius per element (`n` values) \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub element_radius: Option<Vec<f64>>,
    /// One radius per node (`n + 1` values) \[m\]; an element takes the mean of its two nodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node_radius: Option<Vec<f64>>,
}

/// Material constants of a homogeneous rod.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Young's modulus `E` \[Pa\].
    pub youngs_modulus: f64,
    /// Shear modulus `G` \[Pa\] (PyElastica's default is `E/3`; COBRA passes `E/1.5`).
    pub shear_modulus: f64,
    /// Density `ρ` [kg/m³].
    pub density: f64,
    /// Shear correction factor `α_c` in `S = diag(α_c·G·A, α_c·G·A, E·A)`
    /// (PyElastica ≥ 0.3: `27/28`; 0.2.x: `0.964`). (default: `27/28`)
    #[serde(default = "default_shear_factor")]
    pub shear_factor: f64,
}

fn default_shear_factor() -> f64 {
    27.0 / 28.0
}

/// Diagonal stiffness given per grid point, overriding the derived values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffnessSpec {
    /// `diag B_i = (EI1, EI2, GI3)` at the `n − 1` Voronoi points [N m²].
    pub bend: Vec<Vec3>,
    /// `diag S_k = (α_c GA, α_c GA, EA)` on the `n` elements \[N\].
    pub shear: Vec<Vec3>,
}

/// Rest strains; each field may be omitted (then `κ° = 0`, `ν° = e3`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestStrainSpec {
    /// `κ°` at the `n − 1` Voronoi points [1/m].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<Vec<Vec3>>,
    /// `ν°` on the `n` elements [-].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu: Option<Vec<Vec3>>,
}

/// The base pose: node 0 and the directors of element 0, held fixed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseSpec {
    /// Position of node 0 \[m\].
    pub position: Vec3,
    /// Director `d1` of element 0 (unit, orthogonal to `d3`).
    pub d1: Vec3,
    /// Director `d3` of element 0, the rest tangent (unit); `d2 = d3 × d1`.
    pub d3: Vec3,
}

/// Marker layout.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkersSpec {
    /// Arc lengths `s_m` in `(0, L]`, strictly increasing \[m\].
    pub arc_lengths: Vec<f64>,
}

/// Defaults of the learned reconstruction for this arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReconstructionSpec {
    /// PCA basis functions per free strain component. (default: `3`)
    #[serde(default = "default_basis_functions")]
    pub basis_functions: usize,
    /// Widths of the two hidden SiLU layers of the network. (default: `[32, 16]`)
    #[serde(default = "default_hidden_layers")]
    pub hidden_layers: Vec<usize>,
    /// Weight `η` of the marker mismatch in `J = U + η/2·Φ`. (default: `1e4`)
    #[serde(default = "default_eta")]
    pub eta: f64,
    /// The strain components the learned basis reconstructs (`fastrod reduce`'s default),
    /// e.g. the stretch `ν3` of an arm whose `free_strains` hold it at rest for the
    /// solvers on the full strain. (default: `free_strains`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basis_strains: Option<StrainMask>,
    /// Choose the basis functions per component from the dataset: the fewest whose posture
    /// error on held-out runs is at most this fraction of `L` (at most 8 each). (default:
    /// none: `basis_functions` each)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basis_tolerance: Option<f64>,
    /// Whether reconstruction defaults to the MAP refinement (`nn+map`: the markers weighed
    /// by their stated noise, the basis' Gaussian coefficient prior; docs/estimation.md)
    /// for a model of this arm that stores its prior, instead of the plain refinement of
    /// `J` (`nn+lm`). Set where it is measured more accurate on held-out data. (default:
    /// `false`)
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub map_refinement: bool,
}

fn default_basis_functions() -> usize {
    3
}
fn default_hidden_layers() -> Vec<usize> {
    vec![32, 16]
}
fn default_eta() -> f64 {
    1e4
}

impl Default for ReconstructionSpec {
    fn default() -> Self {
        ReconstructionSpec {
            basis_functions: default_basis_functions(),
            hidden_layers: default_hidden_layers(),
            eta: default_eta(),
            basis_strains: None,
            basis_tolerance: None,
            map_refinement: false,
        }
    }
}
