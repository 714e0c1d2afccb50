//! The octopus arm's muscles as COOMM models them (`tixianw/COOMM`,
//! `coomm/actuations/muscles/*.py`, `examples/icra_data_collect/set_arm_environment.py`;
//! docs/models.md §2.2; reproduced by `f1_octopus_muscles`).
//!
//! A muscle is a fibre at a material-frame offset `r_m,k = r_k ρ_m,k` from the centreline,
//! where `r_k = √(V_k/(π l_k))` is the current (volume-conserving) radius, so the fibre moves
//! in and out with the cross-section. Its stretch comes from the rod's strains; its force
//! follows the force–length curve, is scaled by its activation and acts along the fibre as
//! an internal stress (docs/models.md §3.6). Muscles share one activation per element within
//! their [`MuscleGroup`]; the 13 muscles of the arm form 7 groups
//! ([`octopus_muscle_groups`]).

use fastrod_core::Vec3;

use super::{Actuator, InternalStress};
use crate::rod::Rod;

/// The coefficients of COOMM's force–length curve `w(l) = Σ_p c_p l^p`
/// (`force_length_weight_poly`): `w(l) = 3.06 l³ − 13.64 l² + 18.01 l − 6.44`.
pub const FORCE_LENGTH_COEFFICIENTS: [f64; 4] = [-6.44, 18.01, -13.64, 3.06];

/// COOMM's force–length weight of a normalised muscle length `l̃`:
/// ```text
/// w(l̃) = 3.06 l̃³ − 13.64 l̃² + 18.01 l̃ − 6.44,   set to 0 where w < 0 or l̃ > 2
/// ```
/// (`w(1) = 0.99`; positive for `l̃` in about [0.55, 1.55]).
#[inline(always)]
#[must_use]
pub fn force_length_weight(normalized_length: f64) -> f64 {
    let l = normalized_length;
    let c = FORCE_LENGTH_COEFFICIENTS;
    // COOMM sums c_p l^p term by term (`l ** p`); the same to round-off
    let w = c[0] + l * (c[1] + l * (c[2] + l * c[3]));
    if w < 0.0 || l > 2.0 { 0.0 } else { w }
}

/// How a muscle's length is measured from its strain `ν_m`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MuscleKind {
    /// Along the fibre: `l = |ν_m|` (longitudinal and oblique muscles).
    Longitudinal,
    /// Across the arm, the radial stretch of a volume-conserving section:
    /// `l = |ν_m|^(−1/2)` (the transverse muscle, `TransverseMuscle.calculate_muscle_length`).
    Transverse,
}

/// The state a muscle reads: the rod's current geometry and strains (the dynamic rod's
/// fields, or the controller's static rod).
#[derive(Clone, Copy, Debug)]
pub struct MuscleGeometry<'a> {
    /// Current element radius `r_k` \[m\].
    pub radius: &'a [f64],
    /// Dilatation `e_k`.
    pub dilatation: &'a [f64],
    /// Voronoi dilatation `e_v,i`.
    pub voronoi_dilatation: &'a [f64],
    /// `σ_k` (material).
    pub sigma: &'a [Vec3],
    /// `κ_i` (material) [1/m].
    pub kappa: &'a [Vec3],
    /// Rest Voronoi lengths `D0_i` \[m\].
    pub rest_voronoi_lengths: &'a [f64],
}

impl<'a> MuscleGeometry<'a> {
    /// The geometry of a rod's last force evaluation (its [`RodFields`](crate::RodFields)).
    #[must_use]
    pub fn of_rod(rod: &'a Rod) -> MuscleGeometry<'a> {
        MuscleGeometry {
            radius: &rod.fields.radius,
            dilatation: &rod.fields.dilatation,
            voronoi_dilatation: &rod.fields.voronoi_dilatation,
            sigma: &rod.fields.sigma,
            kappa: &rod.fields.kappa,
            rest_voronoi_lengths: rod.rest_voronoi_lengths(),
        }
    }

    fn elements(&self) -> usize {
        self.sigma.len()
    }
}

/// One muscle (COOMM's `MuscleForce`): a fibre at `r_m,k = r_k ρ_m,k` in the cross-section
/// (material frame), with rest area `A_m,k` and maximal stress `σ_max`.
///
/// Its strain, length, force and couple (docs/models.md §2.2):
/// ```text
/// q_i     = κ_i × ½(r_m,i + r_m,i+1) + (r_m,i+1 − r_m,i)/(D0_i e_v,i)     (Voronoi)
/// ν_m,k   = ν_k + Aʰ(q)_k,   ν = σ + e3
/// l_k     = |ν_m,k|  (or |ν_m,k|^(−1/2), transverse),   l̃_k = l_k / l_rest,k
/// F_k     = (a_k σ_max w(l̃_k)) A_m,k / e_k
/// f_k     = F_k ν_m,k / |ν_m,k|,   c_k = r_m,k × f_k,   C_i = ½(c_i + c_{i+1})
/// ```
/// with the trapezoid `Aʰ` (½q_{k−1} + ½q_k, one half at the ends) and the force–length
/// weight [`force_length_weight`].
#[derive(Clone, Debug, PartialEq)]
pub struct Muscle {
    /// Position in the cross-section as a multiple of the current radius, `ρ_m,k`
    /// (material frame, per element).
    pub ratio: Vec<Vec3>,
    /// Rest cross-section area `A_m,k` \[m²\] (per element).
    pub rest_area: Vec<f64>,
    /// Maximal stress `σ_max` \[Pa\]; negative for a muscle that pushes (the transverse one).
    pub max_stress: f64,
    /// How the length is measured.
    pub kind: MuscleKind,
    /// Rest length `l_rest,k` (per element): the length in the initial state
    /// ([`Muscle::set_rest_length`]; not exactly 1 on a tapered arm). (default: 1)
    pub rest_length: Vec<f64>,
}

impl Muscle {
    /// Calls `emit(k, f_k, c_k)` for every element with the muscle's force `f_k` and the
    /// couple density `c_k = r_m,k × f_k` (material frame) at activations `a_k`.
    /// Allocation-free: one pass over the elements.
    #[inline]
    pub fn for_each_load(
        &self,
        geo: &MuscleGeometry<'_>,
        activation: impl Fn(usize) -> f64,
        mut emit: impl FnMut(usize, Vec3, Vec3),
    ) {
        self.for_each_strain(geo, |k, r, nu_m| {
            let norm = nu_m.norm();
            let length = match self.kind {
                MuscleKind::Longitudinal => norm,
                MuscleKind::Transverse => 1.0 / norm.sqrt(),
            };
            let w = force_length_weight(length / self.rest_length[k]);
            let area = self.rest_area[k] / geo.dilatation[k];
            let force = (activation(k) * self.max_stress * w) * area;
            let t = Vec3::new(nu_m[0] / norm, nu_m[1] / norm, nu_m[2] / norm);
            let f = t * force;
            emit(k, f, r.cross(f));
        });
    }

    /// Calls `emit(k, r_m,k, ν_m,k)` for every element.
    #[inline]
    fn for_each_strain(&self, geo: &MuscleGeometry<'_>, mut emit: impl FnMut(usize, Vec3, Vec3)) {
        let n = geo.elements();
        let position = |k: usize| self.ratio[k] * geo.radius[k];
        let mut r = position(0);
        let mut q_prev = Vec3::ZERO;
        for k in 0..n {
            let s = geo.sigma[k];
            let mut nu_m = Vec3::new(s[0], s[1], s[2] + 1.0);
            if k > 0 {
                nu_m += q_prev * 0.5;
            }
            let r_next = if k + 1 < n { position(k + 1) } else { r };
            if k + 1 < n {
                let mean = (r + r_next) * 0.5;
                let scale = geo.rest_voronoi_lengths[k] * geo.voronoi_dilatation[k];
                let d = r_next - r;
                let q =
                    geo.kappa[k].cross(mean) + Vec3::new(d[0] / scale, d[1] / scale, d[2] / scale);
                nu_m += q * 0.5;
                q_prev = q;
            }
            emit(k, r, nu_m);
            r = r_next;
        }
    }

    /// The muscle's current length `l_k` per element.
    #[must_use]
    pub fn lengths(&self, geo: &MuscleGeometry<'_>) -> Vec<f64> {
        let mut out = vec![0.0; geo.elements()];
        self.for_each_strain(geo, |k, _, nu_m| {
            let norm = nu_m.norm();
            out[k] = match self.kind {
                MuscleKind::Longitudinal => norm,
                MuscleKind::Transverse => 1.0 / norm.sqrt(),
            };
        });
        out
    }

    /// Takes the current lengths as the rest lengths (COOMM's
    /// `set_current_length_as_rest_length`, called on the arm's initial state).
    pub fn set_rest_length(&mut self, geo: &MuscleGeometry<'_>) {
        self.rest_length = self.lengths(geo);
    }

    /// Adds the muscle's stress at activations `a_k` to `stress`.
    pub fn add_stress(
        &self,
        geo: &MuscleGeometry<'_>,
        activation: impl Fn(usize) -> f64,
        stress: &mut InternalStress,
    ) {
        let mut c_prev = Vec3::ZERO;
        self.for_each_load(geo, activation, |k, f, c| {
            stress.force[k] += f;
            if k > 0 {
                stress.couple[k - 1] += (c_prev + c) * 0.5;
            }
            c_prev = c;
        });
    }
}

/// Muscles driven by one activation per element (COOMM's `MuscleGroup`), as an
/// [`Actuator`]: its input `u` (clamped to [0, 1]) scales the group's activation profile
/// `p_k`, so that the muscles see `a_k = clamp(u·p_k, 0, 1)`. A schedule drives a group
/// with a uniform activation (profile 1, the default); a reach drives it with the
/// controller's profile and a ramp `u(t) = min(1, t/1 s)`.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleGroup {
    /// The group's name, the schedule column of its input (`TM`, `LM0`, …, `OM_pos`).
    pub name: String,
    /// Its muscles.
    pub muscles: Vec<Muscle>,
    /// Activation profile `p_k` per element, in [0, 1]. (default: 1)
    pub activation: Vec<f64>,
}

impl MuscleGroup {
    /// Adds the group's stress at input `u` (`a_k = clamp(u·p_k, 0, 1)`) on geometry `geo`.
    pub fn add_stress(&self, geo: &MuscleGeometry<'_>, input: f64, stress: &mut InternalStress) {
        if input == 0.0 {
            return; // exact zeros
        }
        let p = &self.activation;
        for m in &self.muscles {
            m.add_stress(geo, |k| (input * p[k]).clamp(0.0, 1.0), stress);
        }
    }

    /// Sets the activation profile, clamped to [0, 1]; returns how many values were outside
    /// (NaN counts as outside and becomes 0).
    ///
    /// # Panics
    /// If `profile` does not have one value per element.
    pub fn set_activation(&mut self, profile: &[f64]) -> usize {
        assert_eq!(
            profile.len(),
            self.activation.len(),
            "one activation per element"
        );
        let mut outside = 0;
        for (a, &p) in self.activation.iter_mut().zip(profile) {
            if !(0.0..=1.0).contains(&p) {
                outside += 1;
            }
            *a = if p.is_nan() { 0.0 } else { p.clamp(0.0, 1.0) };
        }
        outside
    }
}

impl Actuator for MuscleGroup {
    fn name(&self) -> &str {
        &self.name
    }

    fn input_range(&self) -> (f64, f64) {
        (0.0, 1.0)
    }

    fn add_internal_stress(&self, rod: &Rod, input: f64, stress: &mut InternalStress) {
        self.add_stress(&MuscleGeometry::of_rod(rod), input, stress);
    }

    fn as_muscle_group(&self) -> Option<&MuscleGroup> {
        Some(self)
    }

    fn as_muscle_group_mut(&mut self) -> Option<&mut MuscleGroup> {
        Some(self)
    }
}

/// Names of the octopus arm's 7 muscle groups, in COOMM's order.
pub const OCTOPUS_MUSCLE_GROUPS: [&str; 7] = ["TM", "LM0", "LM1", "LM2", "LM3", "OM_pos", "OM_neg"];

/// Turns of the oblique muscles along the arm (`OM_rotation_number`).
pub const OBLIQUE_TURNS: f64 = 6.0;

/// The 13 muscles of COOMM's octopus arm in its 7 groups (`set_arm_environment.py`,
/// `add_muscle_actuation`; docs/models.md §2.2), for `rod` in its initial state, whose
/// lengths become the muscles' rest lengths. With `R = 12 mm` the base radius and `r0_k`
/// the rod's element radii (`A_k = π r0_k²`):
///
/// | group | muscles | `ρ_m,k` | `A_m,k` | `σ_max` \[Pa\] |
/// |---|---|---|---|---|
/// | `TM` | 1, transverse | 0 | `A_k((4.5/12)² − (2/12)²)` | −15 000 |
/// | `LM0`…`LM3` | 1 each | `(7.5/12)(cos jπ/2, sin jπ/2, 0)` | `A_k (3/12)²` | 10 000 |
/// | `OM_pos`, `OM_neg` | 4 each | `(11.25/12)(cos φ, sin φ, 0)`, `φ = jπ/2 ± 2π·6 s_k` | `A_k (0.75/12)²` | 100 000 |
///
/// with `s_k = (k + ½)/n` (the element centres of `linspace(0, 1, n + 1)`). Every group
/// starts with activation profile 1.
#[must_use]
pub fn octopus_muscle_groups(rod: &Rod, base_radius: f64) -> Vec<MuscleGroup> {
    let n = rod.elements();
    let pi = std::f64::consts::PI;
    let area: Vec<f64> = rod.rest_radius().iter().map(|r| pi * r * r).collect();
    let scaled = |f: f64| area.iter().map(|a| a * f).collect::<Vec<f64>>();
    // numpy.linspace(0, 1, n + 1): j·(1/n)
    let step = 1.0 / n as f64;
    let s: Vec<f64> = (0..=n).map(|j| j as f64 * step).collect();
    let centres: Vec<f64> = s.windows(2).map(|w| (w[0] + w[1]) / 2.0).collect();
    let geo = MuscleGeometry::of_rod(rod);
    let muscle = |ratio: Vec<Vec3>, rest_area: Vec<f64>, max_stress: f64, kind: MuscleKind| {
        let mut m = Muscle {
            ratio,
            rest_area,
            max_stress,
            kind,
            rest_length: vec![1.0; n],
        };
        m.set_rest_length(&geo);
        m
    };
    let group = |name: &str, muscles: Vec<Muscle>| MuscleGroup {
        name: name.into(),
        muscles,
        activation: vec![1.0; n],
    };
    let lm_ratio = 0.0075 / base_radius;
    let om_ratio = 0.01125 / base_radius;
    let (tm_r, an_r) = (0.0045 / base_radius, 0.002 / base_radius);
    let lm_r = 0.003 / base_radius;
    let om_r = 0.00075 / base_radius;
    let mut groups = vec![group(
        "TM",
        vec![muscle(
            vec![Vec3::ZERO; n],
            scaled(tm_r * tm_r - an_r * an_r),
            -15_000.0,
            MuscleKind::Transverse,
        )],
    )];
    for j in 0..4 {
        let angle = pi * 0.5 * j as f64;
        let ratio = vec![Vec3::new(lm_ratio * angle.cos(), lm_ratio * angle.sin(), 0.0); n];
        groups.push(group(
            OCTOPUS_MUSCLE_GROUPS[1 + j],
            vec![muscle(
                ratio,
                scaled(lm_r * lm_r),
                10_000.0,
                MuscleKind::Longitudinal,
            )],
        ));
    }
    for (name, turns) in [("OM_pos", OBLIQUE_TURNS), ("OM_neg", -OBLIQUE_TURNS)] {
        let muscles = (0..4)
            .map(|j| {
                let angle = pi * 0.5 * j as f64;
                let ratio = centres
                    .iter()
                    .map(|s| {
                        let phi = angle + 2.0 * pi * turns * s;
                        Vec3::new(om_ratio * phi.cos(), om_ratio * phi.sin(), 0.0)
                    })
                    .collect();
                muscle(
                    ratio,
                    scaled(om_r * om_r),
                    100_000.0,
                    MuscleKind::Longitudinal,
                )
            })
            .collect();
        groups.push(group(name, muscles));
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_length_curve() {
        assert!((force_length_weight(1.0) - 0.99).abs() < 1e-12);
        assert_eq!(force_length_weight(2.5), 0.0);
        assert_eq!(force_length_weight(0.3), 0.0); // w < 0
        assert!(force_length_weight(1.2) > 0.0);
    }
}
