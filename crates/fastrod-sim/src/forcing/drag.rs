//! COOMM's water drag on the octopus arm (`tixianw/COOMM`, `coomm/forces/drag_force.py`,
//! `examples/icra_data_collect/set_arm_environment.py::set_drag_force`; docs/models.md §2.1).

use fastrod_core::Vec3;

use super::{ExternalLoads, Forcing};
use crate::rod::Rod;

/// Density of sea water in COOMM's drag [kg/m³].
pub const SEA_WATER_DENSITY: f64 = 1022.0;

/// Quadratic drag of the surrounding water, per element in the material frame, from the
/// element velocity `v = Q_k (v_k + v_{k+1})/2` and the *current* radius `r_k` and length
/// `l_k`:
/// ```text
/// P_k = 2 r_k l_k            (projected area),   S_k = π P_k   (surface)
/// F_k = −(c⊥ P_k |v1| v1,  c⊥ P_k |v2| v2,  c∥ S_k |v3| v3)      (material)
/// F_ext,j += Aʰ(Q_kᵀ F_k)_j   (half of each element's force to each end node)
/// ```
/// COOMM's coefficients ([`WaterDrag::coomm`]) make `c⊥ = ½ρ_w·0.41/(ρ_w r̄ Δl)` and
/// `c∥ = ½ρ_w·0.033/(ρ_w π r̄ Δl)`, with `r̄` the mean of base and tip radius and
/// `Δl = L/n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaterDrag {
    /// `c⊥` of the two transverse directions [kg/m⁴].
    pub scale_per: f64,
    /// `c∥` along the arm [kg/m⁴].
    pub scale_tan: f64,
}

impl WaterDrag {
    /// COOMM's drag for an arm of length `length` in `elements` elements, tapering from
    /// `base_radius` to `tip_radius` (`fluid_factor = 1`, sea water):
    /// ```text
    /// r̄ = (r_base + r_tip)/2,  Δl = L/n
    /// c_per = 0.41/ρ_w/r̄/Δl,   c_tan = 0.033/ρ_w/π/r̄/Δl
    /// c⊥ = ½ρ_w c_per,          c∥ = ½ρ_w c_tan
    /// ```
    #[must_use]
    pub fn coomm(length: f64, elements: usize, base_radius: f64, tip_radius: f64) -> WaterDrag {
        let dl = length / elements as f64;
        let r_bar = (base_radius + tip_radius) / 2.0;
        let rho = SEA_WATER_DENSITY;
        let c_per = 0.41 / rho / r_bar / dl;
        let c_tan = 0.033 / rho / std::f64::consts::PI / r_bar / dl;
        WaterDrag {
            scale_per: 0.5 * rho * c_per,
            scale_tan: 0.5 * rho * c_tan,
        }
    }

    /// The material-frame drag force of element `k` (before it is spread to the nodes).
    #[inline(always)]
    #[must_use]
    pub fn element_force(&self, rod: &Rod, k: usize) -> Vec3 {
        let v = (rod.velocity[k] + rod.velocity[k + 1]) * 0.5;
        let vm = rod.material_from_lab[k] * v;
        let pa = 2.0 * rod.fields.radius[k] * rod.fields.lengths[k];
        let per = self.scale_per * pa;
        let tan = self.scale_tan * (pa * std::f64::consts::PI);
        Vec3::new(
            -per * (vm[0].abs() * vm[0]),
            -per * (vm[1].abs() * vm[1]),
            -tan * (vm[2].abs() * vm[2]),
        )
    }
}

impl Forcing for WaterDrag {
    fn apply(&self, rod: &Rod, _time: f64, loads: &mut ExternalLoads) {
        for k in 0..rod.elements() {
            let lab = rod.material_from_lab[k].transpose_mul_vec(self.element_force(rod, k));
            let half = lab * 0.5;
            loads.forces[k] += half;
            loads.forces[k + 1] += half;
        }
    }

    fn as_water_drag(&self) -> Option<&WaterDrag> {
        Some(self)
    }
}
