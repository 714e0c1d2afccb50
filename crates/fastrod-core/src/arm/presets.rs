//! The built-in arms (docs/models.md §1.1 and §2.1).

use super::spec::{
    ArmSpec, BaseSpec, CrossSectionSpec, MarkersSpec, MaterialSpec, ReconstructionSpec,
};
use crate::linalg::Vec3;
use crate::strain::StrainMask;

/// Names of the built-in arms.
pub const PRESETS: &[&str] = &["br2", "octopus"];

/// The description of a built-in arm.
#[must_use]
pub fn spec(name: &str) -> Option<ArmSpec> {
    match name {
        "br2" => Some(br2()),
        "octopus" => Some(octopus()),
        _ => None,
    }
}

/// Radius of the BR2 arm's equivalent rod: a disc with the area of one FREE annulus
/// (COBRA `examples/set_br2_environment.py`):
/// ```text
/// R_o = 15 mm·√3/(2 + √3),  R_i = R_o − 2 mm,  r = √((R_o² − R_i²)) = 4.8832 mm
/// ```
#[must_use]
pub fn br2_radius() -> f64 {
    let r_out = 0.015;
    let ratio = 3.0_f64.sqrt() / (2.0 + 3.0_f64.sqrt());
    let free_out = ratio * r_out;
    let free_in = free_out - 0.002;
    let area = std::f64::consts::PI * (free_out * free_out - free_in * free_in);
    (area / (std::f64::consts::PI * r_out * r_out)).sqrt() * r_out
}

/// The BR2 pneumatic arm as COBRA simulates it for the published dataset (commit ced7301):
/// 100 elements, `L = 0.288 m`, hanging along −z (`d1 = +x`, `d2 = −y`, `d3 = −z`),
/// `ρ = 700`, `E = 3 MPa`, `G = 2 MPa` (COBRA's `E/(1 + 0.5)`), `α_c = 27/28`; bend and twist
/// free for the solvers on the full strain (`ν = e3`), 3 markers at `L/3, 2L/3, L`; the
/// learned basis adds the stretch `ν3` and takes its sizes from the dataset
/// (`reconstruction.basis_tolerance`; the publication's setting: 3 functions per curvature,
/// network 27 → 32 → 16 → 9).
#[must_use]
pub fn br2() -> ArmSpec {
    let length = 0.288;
    ArmSpec {
        name: "br2".into(),
        elements: 100,
        length,
        rest_lengths: None,
        cross_section: CrossSectionSpec {
            radius: Some(br2_radius()),
            ..Default::default()
        },
        material: MaterialSpec {
            youngs_modulus: 3.0e6,
            shear_modulus: 3.0e6 / (0.5 + 1.0),
            density: 700.0,
            shear_factor: 27.0 / 28.0,
        },
        stiffness: None,
        rest_strain: None,
        base: BaseSpec {
            position: Vec3::ZERO,
            d1: Vec3::new(1.0, 0.0, 0.0),
            d3: Vec3::new(0.0, 0.0, -1.0),
        },
        markers: MarkersSpec {
            arc_lengths: vec![length / 3.0, 2.0 * length / 3.0, length],
        },
        free_strains: StrainMask::BEND_TWIST,
        reconstruction: ReconstructionSpec {
            basis_functions: 3,
            hidden_layers: vec![32, 16],
            eta: 1e4,
            // measured (`fastrod bench accuracy`, held-out BR2 schedules): the stretch
            // (≤ 1.4 % in the simulated arm) and the basis sizes the dataset asks for
            // (κ1 5, κ2 4, κ3 3, ν3 1) bring the noise-free floor of the basis from 0.28 %
            // to 0.03 % of L; the publication's 3 per curvature stays one option away
            basis_strains: Some(StrainMask([true, true, true, false, false, true])),
            basis_tolerance: Some(2e-4),
            // measured on the same schedules: the MAP refinement is no worse than the
            // network at every noise level and beats nn+lm at the reference noise
            // (0.57 % against 1.73 % of L at 2 % noise; docs/estimation.md)
            map_refinement: true,
        },
    }
}

/// `numpy.linspace(start, stop, num)`, reproduced to the last bit.
fn linspace(start: f64, stop: f64, num: usize) -> Vec<f64> {
    let div = (num - 1) as f64;
    let step = (stop - start) / div;
    let mut v: Vec<f64> = (0..num).map(|i| start + i as f64 * step).collect();
    v[num - 1] = stop;
    v
}

/// The COOMM octopus arm (`tixianw/COOMM`, `examples/icra_data_collect`): 100 elements,
/// `L = 0.2 m`, node radius 12 → 1.2 mm linear, `ρ = 1050`, `E = 10 kPa`, `G = E/3`,
/// `α_c = 0.964` (PyElastica 0.2.x), along +x (`d1 = −z`, `d2 = +y`, `d3 = +x`); all six
/// strains reconstructed, 8 markers at `L/8 … L`, 4 basis functions per strain,
/// network 72 → 128 → 64 → 24.
#[must_use]
pub fn octopus() -> ArmSpec {
    let length = 0.2;
    let e = 1.0e4;
    ArmSpec {
        name: "octopus".into(),
        elements: 100,
        length,
        rest_lengths: None,
        cross_section: CrossSectionSpec {
            node_radius: Some(linspace(0.012, 0.0012, 101)),
            ..Default::default()
        },
        material: MaterialSpec {
            youngs_modulus: e,
            shear_modulus: e / (2.0 * 1.5),
            density: 1050.0,
            shear_factor: 0.964,
        },
        stiffness: None,
        rest_strain: None,
        base: BaseSpec {
            position: Vec3::ZERO,
            d1: Vec3::new(0.0, 0.0, -1.0),
            d3: Vec3::new(1.0, 0.0, 0.0),
        },
        markers: MarkersSpec {
            arc_lengths: (1..=8).map(|m| length * m as f64 / 8.0).collect(),
        },
        free_strains: StrainMask::ALL,
        reconstruction: ReconstructionSpec {
            basis_functions: 4,
            hidden_layers: vec![128, 64],
            eta: 1e4,
            basis_strains: None,
            basis_tolerance: None,
            // measured on the octopus demo (0.02 L, 0.02 rad): with its start in the prior's
            // box the MAP refinement gives 0.77 % of L on the 27 reaches and 0.66 % on
            // reaches to other points of W, against nn+lm's 2.3 % (docs/estimation.md)
            map_refinement: true,
        },
    }
}
