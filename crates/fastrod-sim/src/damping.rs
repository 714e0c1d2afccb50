//! Dampers: PyElastica's `AnalyticalLinearDamper` in its three protocols and the rod-internal
//! ν damping of PyElastica 0.2 (`elastica/dissipation.py`; docs/models.md §3.8).

use fastrod_core::Vec3;
use serde::{Deserialize, Serialize};

use crate::forcing::ExternalLoads;
use crate::rod::Rod;

/// A damper, as configured (independent of the time step).
///
/// In a simulation-setup file: `[damping] kind = "…"` with the fields of the variant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum Damping {
    /// `AnalyticalLinearDamper(damping_constant=ν)`, the old protocol (PyElastica ≤ 0.3.2,
    /// COBRA's BR2):
    /// ```text
    /// v ← e^{−ν dt} v,   ω_{i,k} ← (e^{−ν dt m_e,k (J_k⁻¹)_ii})^{e_k} ω_{i,k}
    /// m_e,k = ½(m_k + m_{k+1})  (+ ½m_0 on the first element, + ½m_n on the last)
    /// ```
    DampingConstant {
        /// `ν` [1/s] (dimensionally inconsistent for ω, as in PyElastica).
        damping_constant: f64,
    },
    /// `AnalyticalLinearDamper(uniform_damping_constant=γ)`: `v, ω ← e^{−γ dt}·(v, ω)`.
    Uniform {
        /// `γ` [1/s].
        uniform_damping_constant: f64,
    },
    /// `AnalyticalLinearDamper(translational_damping_constant=γ_t,
    /// rotational_damping_constant=γ_r)`:
    /// `v_j ← e^{−γ_t dt/m_j} v_j`, `ω_{i,k} ← (e^{−γ_r (J_k⁻¹)_ii dt})^{e_k} ω_{i,k}`.
    Physical {
        /// `γ_t` [kg/s].
        translational_damping_constant: f64,
        /// `γ_r` [kg m²/s].
        rotational_damping_constant: f64,
    },
    /// PyElastica 0.2's rod-internal damping (`straight_rod(nu=…, nu_for_torques=…)`, used by
    /// COOMM), added to the loads of every force evaluation:
    /// ```text
    /// F_k −= ½ f_{k−1} + ½ f_k,   f_k = ν_k ½(v_k + v_{k+1}) l_k      (lab)
    /// τ_k −= ν_t,k ω_k l_k                                              (material)
    /// ```
    /// with the current lengths `l_k`. With `reference_radius` r̄ set, the coefficients are
    /// scaled per element as COOMM does: `ν_k = ν (r0_k/r̄)²`, `ν_t,k = ν_t (r0_k/r̄)⁴`.
    LegacyNu {
        /// `ν` [kg/(m s)]: one value, or one per element.
        nu: PerElement,
        /// `ν_t` [kg m/s]: one value, or one per element.
        nu_for_torques: PerElement,
        /// Reference radius r̄ of COOMM's scaling \[m\]. (default: none, no scaling)
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reference_radius: Option<f64>,
    },
}

/// One value for every element, or one per element.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerElement {
    /// The same value everywhere.
    Uniform(f64),
    /// One value per element (n).
    Each(Vec<f64>),
}

impl PerElement {
    fn values(&self, n: usize) -> Vec<f64> {
        match self {
            PerElement::Uniform(v) => vec![*v; n],
            PerElement::Each(v) => v.clone(),
        }
    }
}

/// A [`Damping`] built for one rod and time step: its per-step coefficients.
#[derive(Clone, Debug)]
pub(crate) enum Damper {
    /// `v ← c_t[j] v_j` (one value or per node), `ω_{i,k} ← c_r[k]_i^{e_k} ω` (or without the
    /// power when `dilatation_power` is false).
    Analytical {
        translational: Vec<f64>,
        rotational: Vec<Vec3>,
        ln_rotational: Vec<Vec3>,
        dilatation_power: bool,
    },
    /// Rod-internal ν damping.
    LegacyNu { nu: Vec<f64>, nu_t: Vec<f64> },
}

/// `e^x` for `|x| ≤ 1/16` by its Taylor series (to round-off), libm beyond.
#[inline(always)]
fn exp_small(x: f64) -> f64 {
    if x.abs() <= 2e-3 {
        // x⁶/720 < 1e-19
        1.0 + x * (1.0 + x / 2.0 * (1.0 + x / 3.0 * (1.0 + x / 4.0 * (1.0 + x / 5.0))))
    } else if x.abs() <= 0.0625 {
        1.0 + x
            * (1.0
                + x / 2.0
                    * (1.0
                        + x / 3.0
                            * (1.0
                                + x / 4.0
                                    * (1.0
                                        + x / 5.0
                                            * (1.0
                                                + x / 6.0 * (1.0 + x / 7.0 * (1.0 + x / 8.0)))))))
    } else {
        x.exp()
    }
}

/// `c^e` for a coefficient `c = e^λ` and a dilatation `e` near 1, as `c·e^{(e − 1) ln c}`:
/// equal to `powf(c, e)` to round-off, without a `pow` call per element and axis.
#[inline(always)]
pub(crate) fn pow_near_one(c: f64, ln_c: f64, e: f64) -> f64 {
    let x = (e - 1.0) * ln_c;
    if x.abs() <= 0.0625 {
        c * exp_small(x)
    } else {
        c.powf(e)
    }
}

impl Damping {
    /// Checks the constants: finite, non-negative, and per-element lists of the rod's length.
    ///
    /// # Errors
    /// A message naming the field and the fix.
    pub fn validate(&self, elements: usize) -> Result<(), String> {
        let check = |field: &str, v: f64| {
            if !v.is_finite() || v < 0.0 {
                Err(format!(
                    "damping.{field} must be a finite number ≥ 0, got {v}"
                ))
            } else {
                Ok(())
            }
        };
        match self {
            Damping::DampingConstant { damping_constant } => {
                check("damping_constant", *damping_constant)
            }
            Damping::Uniform {
                uniform_damping_constant,
            } => check("uniform_damping_constant", *uniform_damping_constant),
            Damping::Physical {
                translational_damping_constant,
                rotational_damping_constant,
            } => {
                check(
                    "translational_damping_constant",
                    *translational_damping_constant,
                )?;
                check("rotational_damping_constant", *rotational_damping_constant)
            }
            Damping::LegacyNu {
                nu,
                nu_for_torques,
                reference_radius,
            } => {
                for (field, p) in [("nu", nu), ("nu_for_torques", nu_for_torques)] {
                    if let PerElement::Each(v) = p
                        && v.len() != elements
                    {
                        return Err(format!(
                            "damping.{field} has {} values but the rod has {elements} elements; give one value or one per element",
                            v.len()
                        ));
                    }
                    for x in p.values(elements) {
                        check(field, x)?;
                    }
                }
                if let Some(r) = reference_radius
                    && (!r.is_finite() || *r <= 0.0)
                {
                    return Err(format!(
                        "damping.reference_radius must be a positive length in metres, got {r}"
                    ));
                }
                Ok(())
            }
        }
    }

    /// The per-step coefficients for `rod` and time step `dt` (PyElastica computes them
    /// once, in the damper's constructor).
    pub(crate) fn build(&self, rod: &Rod, dt: f64) -> Damper {
        let n = rod.elements();
        let inv_j = rod.inv_mass_second_moment();
        let analytical = |translational: Vec<f64>, rotational: Vec<Vec3>, power: bool| {
            let ln_rotational = rotational
                .iter()
                .map(|c| Vec3::new(c[0].ln(), c[1].ln(), c[2].ln()))
                .collect();
            Damper::Analytical {
                translational,
                rotational,
                ln_rotational,
                dilatation_power: power,
            }
        };
        match self {
            Damping::DampingConstant { damping_constant } => {
                let nu = *damping_constant;
                let m = rod.mass();
                let mut element_mass: Vec<f64> = (0..n).map(|k| 0.5 * (m[k + 1] + m[k])).collect();
                element_mass[0] += 0.5 * m[0];
                element_mass[n - 1] += 0.5 * m[n];
                let rotational = (0..n)
                    .map(|k| {
                        let c = |a: usize| (-nu * dt * element_mass[k] * inv_j[k][a]).exp();
                        Vec3::new(c(0), c(1), c(2))
                    })
                    .collect();
                analytical(vec![(-nu * dt).exp()], rotational, true)
            }
            Damping::Uniform {
                uniform_damping_constant,
            } => {
                let c = (-uniform_damping_constant * dt).exp();
                analytical(vec![c], vec![Vec3::new(c, c, c)], false)
            }
            Damping::Physical {
                translational_damping_constant,
                rotational_damping_constant,
            } => {
                let translational = rod
                    .mass()
                    .iter()
                    .map(|m| (-translational_damping_constant / m * dt).exp())
                    .collect();
                let rotational = inv_j
                    .iter()
                    .map(|j| {
                        let c = |a: usize| (-rotational_damping_constant * j[a] * dt).exp();
                        Vec3::new(c(0), c(1), c(2))
                    })
                    .collect();
                analytical(translational, rotational, true)
            }
            Damping::LegacyNu {
                nu,
                nu_for_torques,
                reference_radius,
            } => {
                let mut nu = nu.values(n);
                let mut nu_t = nu_for_torques.values(n);
                if let Some(r_ref) = reference_radius {
                    for k in 0..n {
                        let s = rod.rest_radius()[k] / r_ref;
                        nu[k] *= s * s;
                        nu_t[k] *= s * s * s * s;
                    }
                }
                Damper::LegacyNu { nu, nu_t }
            }
        }
    }
}

impl Damper {
    /// Adds the damper's loads at the force evaluation (legacy ν damping only).
    #[inline]
    pub(crate) fn apply_loads(&self, rod: &Rod, loads: &mut ExternalLoads) {
        if let Damper::LegacyNu { nu, nu_t } = self {
            let v = &rod.velocity;
            let l = &rod.fields.lengths;
            for k in 0..nu.len() {
                let f = Vec3::new(
                    nu[k] * 0.5 * (v[k][0] + v[k + 1][0]) * l[k],
                    nu[k] * 0.5 * (v[k][1] + v[k + 1][1]) * l[k],
                    nu[k] * 0.5 * (v[k][2] + v[k + 1][2]) * l[k],
                );
                loads.forces[k] -= f * 0.5;
                loads.forces[k + 1] -= f * 0.5;
                let w = rod.omega[k];
                loads.torques[k] -= Vec3::new(
                    nu_t[k] * w[0] * l[k],
                    nu_t[k] * w[1] * l[k],
                    nu_t[k] * w[2] * l[k],
                );
            }
        }
    }

    /// Damps the rates after the kick (analytical dampers only).
    #[inline]
    pub(crate) fn dampen_rates(&self, rod: &mut Rod) {
        if let Damper::Analytical {
            translational,
            rotational,
            ln_rotational,
            dilatation_power,
        } = self
        {
            if translational.len() == 1 {
                let c = translational[0];
                for v in &mut rod.velocity {
                    *v *= c;
                }
            } else {
                for (v, c) in rod.velocity.iter_mut().zip(translational) {
                    *v *= *c;
                }
            }
            if *dilatation_power {
                let e = &rod.fields.dilatation;
                for k in 0..rod.omega.len() {
                    let (c, lc) = (rotational[k], ln_rotational[k]);
                    let w = &mut rod.omega[k];
                    let f0 = pow_near_one(c[0], lc[0], e[k]);
                    // the two bending axes of a round section share their coefficient
                    let f1 = if c[1] == c[0] {
                        f0
                    } else {
                        pow_near_one(c[1], lc[1], e[k])
                    };
                    let f2 = pow_near_one(c[2], lc[2], e[k]);
                    *w = Vec3::new(w[0] * f0, w[1] * f1, w[2] * f2);
                }
            } else {
                let c = rotational[0];
                for w in &mut rod.omega {
                    *w = Vec3::new(w[0] * c[0], w[1] * c[1], w[2] * c[2]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pow_near_one_matches_powf() {
        for &c in &[0.9195_f64, 0.9589, 0.9996, 1.0 - 5e-7] {
            for i in 0..200 {
                let e = 0.97 + 0.06 * i as f64 / 200.0;
                let got = pow_near_one(c, c.ln(), e);
                let want = c.powf(e);
                assert!((got - want).abs() <= 3.0 * f64::EPSILON * want, "{c}^{e}");
            }
        }
        assert!((exp_small(0.06) - 0.06_f64.exp()).abs() <= 2.0 * f64::EPSILON);
    }
}
