//! The BR2 arm's fibre-reinforced pressure chambers (FREEs), as COBRA models them for the
//! published dataset (docs/models.md §1.2; commit ced7301; reproduced by `e1_br2_bend_twist`).

use fastrod_core::Vec3;

use super::{Actuator, InternalStress};
use crate::rod::Rod;

/// Largest BR2 chamber pressure \[psi\]; pressures are clamped to `[0, 30]`.
pub const BR2_MAX_PRESSURE_PSI: f64 = 30.0;

/// One FREE: a straight fibre at a constant material-frame offset `r_a` from the centreline,
/// whose pressure `p` gives a force `k_f(p) = force_per_psi·p` along the fibre tangent and a
/// twist couple `k_c(p) = couple_per_psi·p` (docs/models.md §1.2):
/// ```text
/// q_i    = κ_i × r_a                                   (Voronoi)
/// ν_a,k  = ν_k + ½(q_{k−1} + q_k),  q_{−1} = q_{n−1} = 0,   ν = σ + e3
/// t_a,k  = ν_a,k / |ν_a,k|
/// f_k    = k_f t_a,k,    c_k = r_a × f_k + (0, 0, k_c t_a,k·e3)
/// C_i    = ½(c_{i+1} + c_i)
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct FreeChamber {
    /// The chamber's name, the schedule column of its pressure (`bend`, `twist_cw`, …).
    pub name: String,
    /// Fibre offset `r_a` in the cross-section, material frame `(d1, d2, d3)` \[m\].
    pub offset: Vec3,
    /// Force coefficient `k_f` [N/psi] (negative: the chamber pushes, extending its fibre).
    pub force_per_psi: f64,
    /// Twist-couple coefficient `k_c` [N m/psi].
    pub couple_per_psi: f64,
    /// Largest pressure \[psi\]; pressures are clamped to `[0, max_pressure]`.
    pub max_pressure: f64,
}

/// The three BR2 chambers with the constants of the published dataset (COBRA ced7301; the
/// `k_*` and `offset_*` fields of `e1_br2_bend_twist.npz`):
/// ```text
/// a = R·2/(2 + √3) = 8.0385 mm,  R = 15 mm
/// bend:      r = a(−1, 0, 0),                  k_f = −0.1 N/psi,  k_c = 0
/// twist_cw:  r = a(−cos 120°,  sin 120°, 0),   k_f = 0,           k_c = +0.0008 N m/psi
/// twist_ccw: r = a(−cos 120°, −sin 120°, 0),   k_f = 0,           k_c = −0.0008 N m/psi
/// ```
#[must_use]
pub fn br2_chambers() -> Vec<FreeChamber> {
    let r_out = 0.015;
    let offset = r_out * 2.0 / (2.0 + 3.0_f64.sqrt());
    let angle = 2.0 * std::f64::consts::PI / 3.0;
    let (c120, s120) = (angle.cos(), angle.sin());
    let k_bend = -0.1;
    let k_twist = 0.0008;
    let chamber = |name: &str, dir: Vec3, kf: f64, kc: f64| FreeChamber {
        name: name.into(),
        offset: dir * offset,
        force_per_psi: kf,
        couple_per_psi: kc,
        max_pressure: BR2_MAX_PRESSURE_PSI,
    };
    vec![
        chamber("bend", Vec3::new(-1.0, 0.0, 0.0), k_bend, 0.0),
        chamber("twist_cw", Vec3::new(-c120, s120, 0.0), 0.0, k_twist),
        chamber("twist_ccw", Vec3::new(-c120, -s120, 0.0), 0.0, -k_twist),
    ]
}

impl Actuator for FreeChamber {
    fn name(&self) -> &str {
        &self.name
    }

    fn input_range(&self) -> (f64, f64) {
        (0.0, self.max_pressure)
    }

    fn input_unit(&self) -> &str {
        "psi"
    }

    fn as_free_chamber(&self) -> Option<&FreeChamber> {
        Some(self)
    }

    fn add_internal_stress(&self, rod: &Rod, pressure: f64, stress: &mut InternalStress) {
        let kf = self.force_per_psi * pressure;
        let kc = self.couple_per_psi * pressure;
        if kf == 0.0 && kc == 0.0 {
            return; // adds exact zeros
        }
        let r = self.offset;
        let n = rod.elements();
        let sigma = &rod.fields.sigma;
        let kappa = &rod.fields.kappa;
        let mut q_prev = Vec3::ZERO;
        let mut c_prev = Vec3::ZERO;
        for k in 0..n {
            let mut na = Vec3::new(sigma[k][0], sigma[k][1], sigma[k][2] + 1.0);
            if k > 0 {
                na += q_prev * 0.5;
            }
            let q = if k + 1 < n {
                kappa[k].cross(r)
            } else {
                Vec3::ZERO
            };
            if k + 1 < n {
                na += q * 0.5;
            }
            q_prev = q;
            let norm = (na[0] * na[0] + na[1] * na[1] + na[2] * na[2]).sqrt();
            let ta = Vec3::new(na[0] / norm, na[1] / norm, na[2] / norm); // as COBRA: 3 divisions
            let c = if kf == 0.0 {
                // a twisting chamber: no force, only the couple (r × 0 = 0 exactly)
                Vec3::new(0.0, 0.0, kc * ta[2])
            } else {
                let f = ta * kf;
                stress.force[k] += f;
                let mut c = r.cross(f);
                c[2] += kc * ta[2];
                c
            };
            if k > 0 {
                stress.couple[k - 1] += (c + c_prev) * 0.5;
            }
            c_prev = c;
        }
    }
}
