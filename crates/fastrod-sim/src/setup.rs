//! Simulation setups: the arm plus what acts on it (clamp, gravity, damping, actuators), as
//! presets or TOML files.

use std::path::{Path, PathBuf};

use fastrod_core::{Arm, Vec3};
use serde::{Deserialize, Serialize};

use crate::actuators::{
    Actuator, BR2_MAX_PRESSURE_PSI, FreeChamber, OCTOPUS_MUSCLE_GROUPS, UniformInternalCouple,
    br2_chambers, octopus_muscle_groups,
};
use crate::boundary::OneEndFixed;
use crate::damping::{Damping, PerElement};
use crate::error::SetupError;
use crate::forcing::{EndpointForces, Gravity, UniformTorques, WaterDrag};
use crate::model::Model;
use crate::rod::Rod;

/// Standard gravity along −z [m/s²].
const STANDARD_GRAVITY: Vec3 = Vec3([0.0, 0.0, -9.80665]);

/// A simulation setup as written in TOML. Every field but `arm` is optional:
///
/// ```toml
/// arm = "br2"                          # a preset name, or an arm file (.toml/.json),
///                                      # relative to this file
/// fixed_base = true                    # clamp node 0 and element 0 (default: true)
/// gravity = [0.0, 0.0, -9.80665]       # m/s², lab frame (default: none)
///
/// [damping]                            # (default: none)
/// kind = "damping_constant"            # or "uniform", "physical", "legacy_nu"
/// damping_constant = 0.05              # 1/s
///
/// [[actuator]]                         # (default: none); the name is the schedule column
/// kind = "free_chamber"
/// name = "bend"
/// offset = [-0.0080385, 0.0, 0.0]      # m, material frame (d1, d2, d3)
/// force_per_psi = -0.1                 # N/psi      (default: 0)
/// couple_per_psi = 0.0                 # N m/psi    (default: 0)
/// max_pressure = 30.0                  # psi        (default: 30)
///
/// [[actuator]]
/// kind = "br2_chambers"                # the three published BR2 chambers at once:
///                                      # bend, twist_cw, twist_ccw
/// ```
/// Damping kinds and their fields (see [`Damping`]): `damping_constant` (field
/// `damping_constant`, 1/s), `uniform` (`uniform_damping_constant`, 1/s), `physical`
/// (`translational_damping_constant` kg/s, `rotational_damping_constant` kg m²/s),
/// `legacy_nu` (`nu`, `nu_for_torques`: one value or one per element; optional
/// `reference_radius` m). Further loads: `[endpoint_force]` with `start`, `end` (N, lab)
/// and `ramp_up_time` (s); `uniform_torque = [Tx, Ty, Tz]` (N m, lab);
/// `drag = { kind = "coomm" }` (COOMM's water drag, [`WaterDrag::coomm`], from the arm's
/// length and base and tip radii) or `drag = { kind = "quadratic", scale_per = …,
/// scale_tan = … }` (kg/m⁴); actuator kinds `uniform_internal_couple` with `name` and
/// `couple` (N m, material) and `octopus_muscles` (COOMM's 13 muscles in 7 groups, inputs
/// `TM`, `LM0`…`LM3`, `OM_pos`, `OM_neg`, activations in [0, 1]; see
/// [`octopus_muscle_groups`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// A preset arm name or an arm file (relative to the setup file).
    pub arm: String,
    /// Clamp node 0 and element 0 (PyElastica's `OneEndFixedBC`). (default: `true`)
    #[serde(default = "default_true")]
    pub fixed_base: bool,
    /// Gravitational acceleration, lab frame [m/s²]. (default: none)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<Vec3>,
    /// The damper. (default: none)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<Damping>,
    /// Forces on the end nodes. (default: none)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub endpoint_force: Option<EndpointForceSpec>,
    /// A lab-frame torque spread evenly over the elements [N m]. (default: none)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uniform_torque: Option<Vec3>,
    /// Drag of a surrounding fluid. (default: none)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drag: Option<DragSpec>,
    /// Internal-stress actuators. (default: none)
    #[serde(default, rename = "actuator", skip_serializing_if = "Vec::is_empty")]
    pub actuators: Vec<ActuatorSpec>,
}

impl SimulationSpec {
    /// The plain spec of arm `arm`: clamped base, gravity (0, 0, −9.80665) m/s² in the arm's
    /// frame, the old-protocol damper `damping_constant = 0.05`, no other loads, no
    /// actuators.
    #[must_use]
    pub fn plain(arm: &str) -> SimulationSpec {
        SimulationSpec {
            arm: arm.to_string(),
            fixed_base: true,
            gravity: Some(STANDARD_GRAVITY),
            damping: Some(Damping::DampingConstant {
                damping_constant: 0.05,
            }),
            endpoint_force: None,
            uniform_torque: None,
            drag: None,
            actuators: Vec::new(),
        }
    }
}

/// `drag = { kind = … }`: the drag of a surrounding fluid ([`WaterDrag`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum DragSpec {
    /// COOMM's water drag for the arm's length and its base and tip radii
    /// ([`WaterDrag::coomm`]).
    Coomm,
    /// Quadratic drag with explicit coefficients.
    Quadratic {
        /// `c⊥` [kg/m⁴].
        scale_per: f64,
        /// `c∥` [kg/m⁴].
        scale_tan: f64,
    },
}

fn default_true() -> bool {
    true
}

/// `[endpoint_force]`: PyElastica's `EndpointForces`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndpointForceSpec {
    /// Force on node 0, lab frame \[N\]. (default: zero)
    #[serde(default)]
    pub start: Vec3,
    /// Force on the last node, lab frame \[N\]. (default: zero)
    #[serde(default)]
    pub end: Vec3,
    /// Linear ramp time \[s\] (positive).
    pub ramp_up_time: f64,
}

/// One `[[actuator]]` entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum ActuatorSpec {
    /// One fibre-reinforced pressure chamber ([`FreeChamber`]).
    FreeChamber {
        /// Schedule column of its pressure.
        name: String,
        /// Fibre offset, material frame \[m\].
        offset: Vec3,
        /// `k_f` [N/psi]. (default: 0)
        #[serde(default)]
        force_per_psi: f64,
        /// `k_c` [N m/psi]. (default: 0)
        #[serde(default)]
        couple_per_psi: f64,
        /// Largest pressure \[psi\]. (default: 30)
        #[serde(default = "default_max_pressure")]
        max_pressure: f64,
    },
    /// The three BR2 chambers of the published dataset ([`br2_chambers`]).
    Br2Chambers,
    /// A uniform internal couple scaled by its input ([`UniformInternalCouple`]).
    UniformInternalCouple {
        /// Schedule column of its scale.
        name: String,
        /// Couple at input 1, material frame [N m].
        couple: Vec3,
    },
    /// COOMM's 11 octopus muscles in 7 groups ([`octopus_muscle_groups`]): inputs `TM`,
    /// `LM0`…`LM3`, `OM_pos`, `OM_neg`, activations in [0, 1].
    OctopusMuscles,
}

fn default_max_pressure() -> f64 {
    BR2_MAX_PRESSURE_PSI
}

/// A validated setup: the arm and its [`SimulationSpec`]. [`build`](SimulationSetup::build)
/// makes the rod and model of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct SimulationSetup {
    /// The arm.
    pub arm: Arm,
    /// What acts on it.
    pub spec: SimulationSpec,
}

/// Names of the built-in setups.
pub const SETUP_PRESETS: &[&str] = &["br2", "octopus"];

fn finite(field: &str, v: Vec3) -> Result<(), SetupError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(SetupError::invalid(
            field,
            format!("holds NaN or infinity: {:?}", v.0),
        ))
    }
}

impl SimulationSetup {
    /// The built-in setups:
    /// * `br2`: the BR2 arm as COBRA simulates it for the published dataset: clamped base,
    ///   gravity (0, 0, −9.80665) m/s², old-protocol damper `damping_constant = 0.05`, the
    ///   three FREE chambers with the ced7301 constants ([`br2_chambers`]).
    /// * `octopus`: the COOMM arm (docs/models.md §2.1–2.2): clamped base, no gravity,
    ///   PyElastica-0.2 rod-internal damping `ν = 0.05 (r0/12 mm)²`,
    ///   `ν_t = 0.05 (r0/12 mm)⁴`, COOMM's water drag ([`WaterDrag::coomm`]) and the 11
    ///   muscles in 7 groups ([`octopus_muscle_groups`]; inputs `TM`, `LM0`…`LM3`,
    ///   `OM_pos`, `OM_neg`, activations in [0, 1]).
    #[must_use]
    pub fn preset(name: &str) -> Option<SimulationSetup> {
        let arm = Arm::preset(name).ok()?;
        let spec = match name {
            "br2" => SimulationSpec {
                actuators: vec![ActuatorSpec::Br2Chambers],
                ..SimulationSpec::plain(name)
            },
            "octopus" => SimulationSpec {
                arm: name.into(),
                fixed_base: true,
                gravity: None,
                damping: Some(Damping::LegacyNu {
                    nu: PerElement::Uniform(0.05),
                    nu_for_torques: PerElement::Uniform(0.05),
                    reference_radius: Some(0.012),
                }),
                endpoint_force: None,
                uniform_torque: None,
                drag: Some(DragSpec::Coomm),
                actuators: vec![ActuatorSpec::OctopusMuscles],
            },
            _ => return None,
        };
        Some(SimulationSetup { arm, spec })
    }

    /// The plain setup of an arm that has no preset: clamped base, gravity
    /// (0, 0, −9.80665) m/s² in the arm's frame, the old-protocol damper
    /// `damping_constant = 0.05`, no actuators (so only the `rest` protocol moves it).
    #[must_use]
    pub fn plain(arm: Arm) -> SimulationSetup {
        let spec = SimulationSpec::plain(arm.name());
        SimulationSetup { arm, spec }
    }

    /// Validates a spec for an arm.
    ///
    /// # Errors
    /// [`SetupError::Invalid`] naming the first bad field.
    pub fn new(arm: Arm, spec: SimulationSpec) -> Result<SimulationSetup, SetupError> {
        if let Some(g) = spec.gravity {
            finite("gravity", g)?;
        }
        if let Some(d) = &spec.damping {
            d.validate(arm.elements())
                .map_err(|m| SetupError::invalid("damping", m))?;
        }
        if let Some(e) = &spec.endpoint_force {
            finite("endpoint_force.start", e.start)?;
            finite("endpoint_force.end", e.end)?;
            if !e.ramp_up_time.is_finite() || e.ramp_up_time <= 0.0 {
                return Err(SetupError::invalid(
                    "endpoint_force.ramp_up_time",
                    format!(
                        "must be a positive number of seconds, got {}",
                        e.ramp_up_time
                    ),
                ));
            }
        }
        if let Some(t) = spec.uniform_torque {
            finite("uniform_torque", t)?;
        }
        if let Some(DragSpec::Quadratic {
            scale_per,
            scale_tan,
        }) = spec.drag
        {
            for (field, v) in [("drag.scale_per", scale_per), ("drag.scale_tan", scale_tan)] {
                if !v.is_finite() || v < 0.0 {
                    return Err(SetupError::invalid(
                        field,
                        format!("must be a finite coefficient ≥ 0 in kg/m⁴, got {v}"),
                    ));
                }
            }
        }
        let setup = SimulationSetup { arm, spec };
        let names = setup.actuator_names();
        for (i, a) in setup.spec.actuators.iter().enumerate() {
            let field = format!("actuator[{i}]");
            match a {
                ActuatorSpec::FreeChamber {
                    name,
                    offset,
                    force_per_psi,
                    couple_per_psi,
                    max_pressure,
                } => {
                    finite(&format!("{field}.offset"), *offset)?;
                    if !force_per_psi.is_finite() || !couple_per_psi.is_finite() {
                        return Err(SetupError::invalid(
                            format!("{field}.force_per_psi"),
                            "and couple_per_psi must be finite numbers",
                        ));
                    }
                    if !max_pressure.is_finite() || *max_pressure <= 0.0 {
                        return Err(SetupError::invalid(
                            format!("{field}.max_pressure"),
                            format!("must be a positive pressure in psi, got {max_pressure}"),
                        ));
                    }
                    if name.is_empty() {
                        return Err(SetupError::invalid(format!("{field}.name"), "is empty"));
                    }
                }
                ActuatorSpec::UniformInternalCouple { name, couple } => {
                    finite(&format!("{field}.couple"), *couple)?;
                    if name.is_empty() {
                        return Err(SetupError::invalid(format!("{field}.name"), "is empty"));
                    }
                }
                ActuatorSpec::Br2Chambers => {}
                ActuatorSpec::OctopusMuscles => {
                    if setup.arm.elements() < 3 {
                        return Err(SetupError::invalid(
                            field,
                            "octopus muscles need an arm of at least 3 elements",
                        ));
                    }
                }
            }
        }
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(SetupError::invalid(
                    "actuator",
                    format!("name `{n}` is used twice; give every actuator its own name"),
                ));
            }
        }
        Ok(setup)
    }

    /// Parses a setup file's text; `base_dir` resolves a relative arm path.
    ///
    /// # Errors
    /// If the TOML is malformed, the arm cannot be resolved, or a field is invalid.
    pub fn from_toml_str(
        text: &str,
        source: &str,
        base_dir: &Path,
    ) -> Result<SimulationSetup, SetupError> {
        let spec: SimulationSpec = toml::from_str(text).map_err(|e| SetupError::Toml {
            path: source.into(),
            what: "simulation setup",
            message: e.to_string(),
        })?;
        let arm = if Arm::preset(&spec.arm).is_ok() {
            Arm::preset(&spec.arm)?
        } else {
            let p = PathBuf::from(&spec.arm);
            let p = if p.is_relative() { base_dir.join(p) } else { p };
            Arm::resolve(&p.display().to_string())?
        };
        SimulationSetup::new(arm, spec)
    }

    /// A preset setup (`br2`, `octopus`), a simulation-setup TOML file (one with an `arm`
    /// key), or an arm file with the [`plain`](SimulationSetup::plain) setup.
    ///
    /// # Errors
    /// If the name is none of these or the file is invalid.
    pub fn resolve(name_or_path: &str) -> Result<SimulationSetup, SetupError> {
        if let Some(s) = SimulationSetup::preset(name_or_path) {
            return Ok(s);
        }
        let path = Path::new(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") && path.is_file() {
            let text = std::fs::read_to_string(path).map_err(|source| SetupError::Io {
                path: name_or_path.into(),
                source,
            })?;
            let is_setup = text
                .parse::<toml::Table>()
                .ok()
                .is_some_and(|t| t.get("arm").is_some_and(toml::Value::is_str));
            if is_setup {
                let dir = path.parent().unwrap_or(Path::new("."));
                return SimulationSetup::from_toml_str(&text, name_or_path, dir);
            }
        }
        Ok(SimulationSetup::plain(Arm::resolve(name_or_path)?))
    }

    /// The actuators' names, in input order.
    #[must_use]
    pub fn actuator_names(&self) -> Vec<String> {
        let mut out = Vec::new();
        for a in &self.spec.actuators {
            match a {
                ActuatorSpec::FreeChamber { name, .. }
                | ActuatorSpec::UniformInternalCouple { name, .. } => out.push(name.clone()),
                ActuatorSpec::Br2Chambers => {
                    out.extend(br2_chambers().into_iter().map(|c| c.name));
                }
                ActuatorSpec::OctopusMuscles => {
                    out.extend(OCTOPUS_MUSCLE_GROUPS.iter().map(|s| s.to_string()));
                }
            }
        }
        out
    }

    /// The arm's base radius (for COOMM's muscle positions and drag): the first node radius,
    /// or the first element radius.
    fn base_and_tip_radius(&self) -> (f64, f64) {
        match &self.arm.spec().cross_section.node_radius {
            Some(r) if !r.is_empty() => (r[0], r[r.len() - 1]),
            _ => {
                let r = self.arm.element_radius();
                (r[0], r[r.len() - 1])
            }
        }
    }

    fn actuators(&self, rod: &Rod) -> Vec<Box<dyn Actuator>> {
        let mut out: Vec<Box<dyn Actuator>> = Vec::new();
        for a in &self.spec.actuators {
            match a {
                ActuatorSpec::FreeChamber {
                    name,
                    offset,
                    force_per_psi,
                    couple_per_psi,
                    max_pressure,
                } => out.push(Box::new(FreeChamber {
                    name: name.clone(),
                    offset: *offset,
                    force_per_psi: *force_per_psi,
                    couple_per_psi: *couple_per_psi,
                    max_pressure: *max_pressure,
                })),
                ActuatorSpec::Br2Chambers => {
                    for c in br2_chambers() {
                        out.push(Box::new(c));
                    }
                }
                ActuatorSpec::UniformInternalCouple { name, couple } => {
                    out.push(Box::new(UniformInternalCouple {
                        name: name.clone(),
                        couple: *couple,
                    }));
                }
                ActuatorSpec::OctopusMuscles => {
                    let (base, _) = self.base_and_tip_radius();
                    for g in octopus_muscle_groups(rod, base) {
                        out.push(Box::new(g));
                    }
                }
            }
        }
        out
    }

    /// A fresh rod in the arm's rest pose and the model acting on it (gravity first, then
    /// the end-point forces, uniform torque and drag, as forcings in PyElastica's order of
    /// addition; then the damper; then the actuators).
    #[must_use]
    pub fn build(&self) -> (Rod, Model) {
        let rod = Rod::new(&self.arm);
        let mut model = Model {
            boundary: self.spec.fixed_base.then(|| OneEndFixed::at_base_of(&rod)),
            ..Model::default()
        };
        if let Some(g) = self.spec.gravity {
            model.forcings.push(Box::new(Gravity { acceleration: g }));
        }
        if let Some(e) = &self.spec.endpoint_force {
            model.forcings.push(Box::new(EndpointForces {
                start: e.start,
                end: e.end,
                ramp_up_time: e.ramp_up_time,
            }));
        }
        if let Some(t) = self.spec.uniform_torque {
            model.forcings.push(Box::new(UniformTorques { torque: t }));
        }
        match self.spec.drag {
            Some(DragSpec::Coomm) => {
                let (base, tip) = self.base_and_tip_radius();
                model.forcings.push(Box::new(WaterDrag::coomm(
                    self.arm.length(),
                    self.arm.elements(),
                    base,
                    tip,
                )));
            }
            Some(DragSpec::Quadratic {
                scale_per,
                scale_tan,
            }) => model.forcings.push(Box::new(WaterDrag {
                scale_per,
                scale_tan,
            })),
            None => {}
        }
        model.dampers.extend(self.spec.damping.clone());
        model.actuators = self.actuators(&rod);
        (rod, model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn br2_preset_has_three_chambers() {
        let s = SimulationSetup::preset("br2").unwrap();
        assert_eq!(s.actuator_names(), ["bend", "twist_cw", "twist_ccw"]);
        let (rod, model) = s.build();
        assert_eq!(rod.elements(), 100);
        assert!(model.boundary.is_some());
        assert_eq!(model.forcings.len(), 1);
    }

    #[test]
    fn setup_toml_parses_and_validates() {
        let text = r#"
arm = "br2"
gravity = [0.0, 0.0, -9.81]
[damping]
kind = "uniform"
uniform_damping_constant = 40.0
[[actuator]]
kind = "free_chamber"
name = "bend"
offset = [-0.008, 0.0, 0.0]
force_per_psi = -0.1
"#;
        let s = SimulationSetup::from_toml_str(text, "x.toml", Path::new(".")).unwrap();
        assert_eq!(s.actuator_names(), ["bend"]);
        let bad = text.replace("40.0", "-1.0");
        let e = SimulationSetup::from_toml_str(&bad, "x.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("uniform_damping_constant") && e.contains("≥ 0"),
            "{e}"
        );
        let dup = format!("{text}\n[[actuator]]\nkind = \"br2_chambers\"\n");
        let e = SimulationSetup::from_toml_str(&dup, "x.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(e.contains("used twice"), "{e}");
        let e = SimulationSetup::from_toml_str(
            "arm = \"br2\"\ngravty = [0,0,1]\n",
            "x.toml",
            Path::new("."),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("gravty"), "{e}");
    }
}
