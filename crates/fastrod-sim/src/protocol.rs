//! Run protocols: lists of runs, each an actuation schedule and a duration. The built-in
//! `br2` protocol is the published BR2 dataset's (docs/models.md §1.3).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::SetupError;
use crate::schedule::{Schedule, Signal};

/// One run: a schedule and how long to simulate it.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// A short description, e.g. `cw simultaneous bend 30 twist 25`.
    pub name: String,
    /// The actuator inputs over time.
    pub schedule: Schedule,
    /// Simulated duration \[s\].
    pub duration: f64,
}

/// A list of runs, simulated independently (in parallel) into one dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct Protocol {
    /// The protocol's name.
    pub name: String,
    /// The runs, in dataset order (a frame's `run` index is its position here).
    pub runs: Vec<RunSpec>,
}

/// Names of the built-in protocols.
pub const PROTOCOLS: &[&str] = &["br2", "br2-cw", "br2-ccw", "rest"];

/// Which twisting chamber a BR2 run drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Twist {
    Cw,
    Ccw,
}

impl Twist {
    fn input(self) -> &'static str {
        match self {
            Twist::Cw => "twist_cw",
            Twist::Ccw => "twist_ccw",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Twist::Cw => "cw",
            Twist::Ccw => "ccw",
        }
    }
}

/// A ramp from 0 at `start` to `value` at `start + 1 s`, held before and after.
fn ramp(name: &str, start: f64, value: f64) -> (String, Signal) {
    let s = Signal::new(name, &[(start, 0.0), (start + 1.0, value)]).expect("valid ramp");
    (name.to_string(), s)
}

/// The BR2 dataset runs for one twisting chamber (`collect_br2_data.py`,
/// `collect_br2_data2.py` of COBRA):
/// ```text
/// simultaneous, 3 s:  (bend, twist) ∈ (30, 0..25 step 5) ∪ (0..25 step 5, 25),
///                     both ramped over [0, 1] s and held
/// sequential, 4 s:    (30, 5..25 step 5) twist first: twist over [0, 1] s, bend over [2, 3] s
///                     (5..30 step 5, 25) bend first: bend over [0, 1] s, twist over [2, 3] s
/// ```
fn br2_runs(twist: Twist) -> Vec<RunSpec> {
    let tw = twist.input();
    let mut runs = Vec::new();
    let mut pairs: Vec<(f64, f64)> = (0..6).map(|i| (30.0, 5.0 * i as f64)).collect();
    pairs.extend((0..6).map(|i| (5.0 * i as f64, 25.0)));
    for (b, t) in pairs {
        runs.push(RunSpec {
            name: format!("{} simultaneous bend {b} twist {t}", twist.label()),
            schedule: Schedule::new(vec![ramp("bend", 0.0, b), ramp(tw, 0.0, t)])
                .expect("distinct inputs"),
            duration: 3.0,
        });
    }
    for i in 1..=5 {
        let t = 5.0 * i as f64;
        runs.push(RunSpec {
            name: format!("{} twist first bend 30 twist {t}", twist.label()),
            schedule: Schedule::new(vec![ramp(tw, 0.0, t), ramp("bend", 2.0, 30.0)])
                .expect("distinct inputs"),
            duration: 4.0,
        });
    }
    for i in 1..=6 {
        let b = 5.0 * i as f64;
        runs.push(RunSpec {
            name: format!("{} bend first bend {b} twist 25", twist.label()),
            schedule: Schedule::new(vec![ramp("bend", 0.0, b), ramp(tw, 2.0, 25.0)])
                .expect("distinct inputs"),
            duration: 4.0,
        });
    }
    runs
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RunFile {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    duration: Option<f64>,
    #[serde(default)]
    inputs: BTreeMap<String, Vec<[f64; 2]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScheduleFile {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    duration: Option<f64>,
    #[serde(default)]
    inputs: Option<BTreeMap<String, Vec<[f64; 2]>>>,
    #[serde(default)]
    run: Vec<RunFile>,
}

fn check_duration(field: &str, d: f64) -> Result<f64, SetupError> {
    if !d.is_finite() || d <= 0.0 {
        return Err(SetupError::invalid(
            field,
            format!("must be a positive number of seconds, got {d}"),
        ));
    }
    Ok(d)
}

fn schedule_of(inputs: &BTreeMap<String, Vec<[f64; 2]>>) -> Result<Schedule, SetupError> {
    let signals = inputs
        .iter()
        .map(|(name, k)| {
            let k: Vec<(f64, f64)> = k.iter().map(|p| (p[0], p[1])).collect();
            Signal::new(name, &k).map(|s| (name.clone(), s))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Schedule::new(signals)
}

impl Protocol {
    /// A built-in protocol: `br2` (the published BR2 dataset: 23 runs for the clockwise and
    /// 23 for the counter-clockwise twisting chamber, 46 runs, 160 simulated seconds),
    /// `br2-cw`, `br2-ccw` (one half each), `rest` (one idle run of `rest_duration` s).
    #[must_use]
    pub fn builtin(name: &str, rest_duration: f64) -> Option<Protocol> {
        let runs = match name {
            "br2" => {
                let mut r = br2_runs(Twist::Cw);
                r.extend(br2_runs(Twist::Ccw));
                r
            }
            "br2-cw" => br2_runs(Twist::Cw),
            "br2-ccw" => br2_runs(Twist::Ccw),
            "rest" => vec![RunSpec {
                name: "rest".into(),
                schedule: Schedule::idle(),
                duration: rest_duration,
            }],
            _ => return None,
        };
        Some(Protocol {
            name: name.into(),
            runs,
        })
    }

    /// [`Protocol::builtin`], or an error listing the names.
    ///
    /// # Errors
    /// [`SetupError::UnknownProtocol`].
    pub fn named(name: &str, rest_duration: f64) -> Result<Protocol, SetupError> {
        Protocol::builtin(name, rest_duration).ok_or_else(|| SetupError::UnknownProtocol {
            name: name.into(),
            known: PROTOCOLS.join(", "),
        })
    }

    /// A protocol of one run.
    #[must_use]
    pub fn single(name: &str, schedule: Schedule, duration: f64) -> Protocol {
        Protocol {
            name: name.into(),
            runs: vec![RunSpec {
                name: name.into(),
                schedule,
                duration,
            }],
        }
    }

    /// Reads a schedule file: a CSV table (one run; see [`Schedule::from_csv_str`]; its
    /// duration is the last row's time unless `duration` is given) or TOML:
    /// ```toml
    /// duration = 3.0                     # s
    /// [inputs]                           # keyframes [time s, value], linear, held after
    /// bend = [[0.0, 0.0], [1.0, 30.0]]
    /// twist_cw = [[0.0, 0.0], [1.0, 25.0]]
    /// ```
    /// or several runs as `[[run]]` tables with `name`, `duration` and `inputs`.
    ///
    /// # Errors
    /// If the file cannot be read or is malformed, or a run has no duration.
    pub fn from_path(path: &Path, duration: Option<f64>) -> Result<Protocol, SetupError> {
        let shown = path.display().to_string();
        let stem = path.file_stem().map_or_else(
            || "schedule".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        let text = std::fs::read_to_string(path).map_err(|source| SetupError::Io {
            path: shown.clone(),
            source,
        })?;
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("csv") => {
                let schedule = Schedule::from_csv_str(&text, &shown)?;
                let d = match duration {
                    Some(d) => d,
                    None if schedule.end_time() > 0.0 => schedule.end_time(),
                    None => {
                        return Err(SetupError::invalid(
                            "Protocol::from_path(duration)",
                            format!("is needed: the table `{shown}` ends at t = 0"),
                        ));
                    }
                };
                Ok(Protocol::single(
                    &stem,
                    schedule,
                    check_duration("Protocol::from_path(duration)", d)?,
                ))
            }
            Some("toml") => Protocol::from_toml_str(&text, &shown, &stem, duration),
            _ => Err(SetupError::invalid(
                "Protocol::from_path(path)",
                format!("`{shown}` must be a .csv table or a .toml file"),
            )),
        }
    }

    /// [`Protocol::from_path`] for TOML text.
    ///
    /// # Errors
    /// As [`Protocol::from_path`].
    pub fn from_toml_str(
        text: &str,
        source: &str,
        default_name: &str,
        duration: Option<f64>,
    ) -> Result<Protocol, SetupError> {
        let file: ScheduleFile = toml::from_str(text).map_err(|e| SetupError::Toml {
            path: source.into(),
            what: "schedule",
            message: e.to_string(),
        })?;
        let name = file
            .name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        let mut runs = Vec::new();
        if file.run.is_empty() {
            let inputs = file.inputs.unwrap_or_default();
            let schedule = schedule_of(&inputs)?;
            let d = duration.or(file.duration).ok_or_else(|| {
                SetupError::invalid(
                    "duration",
                    format!(
                        "is missing in `{source}`; give `duration = <s>` or `Protocol::from_path(duration)`"
                    ),
                )
            })?;
            runs.push(RunSpec {
                name: name.clone(),
                schedule,
                duration: check_duration("duration", d)?,
            });
        } else {
            if file.inputs.is_some() {
                return Err(SetupError::invalid(
                    "inputs",
                    format!(
                        "`{source}` has both top-level `inputs` and `[[run]]` tables; put the inputs into the runs"
                    ),
                ));
            }
            for (i, r) in file.run.iter().enumerate() {
                let d = duration.or(r.duration).or(file.duration).ok_or_else(|| {
                    SetupError::invalid(
                        format!("run[{i}].duration"),
                        "is missing; give `duration = <s>` for the run or the file, or `Protocol::from_path(duration)`",
                    )
                })?;
                runs.push(RunSpec {
                    name: r.name.clone().unwrap_or_else(|| format!("{name} {i}")),
                    schedule: schedule_of(&r.inputs)?,
                    duration: check_duration(&format!("run[{i}].duration"), d)?,
                });
            }
        }
        Ok(Protocol { name, runs })
    }

    /// Every run's duration replaced by `duration` \[s\].
    #[must_use]
    pub fn with_duration(mut self, duration: f64) -> Protocol {
        for r in &mut self.runs {
            r.duration = duration;
        }
        self
    }

    /// Total simulated time \[s\].
    #[must_use]
    pub fn simulated_seconds(&self) -> f64 {
        self.runs.iter().map(|r| r.duration).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn br2_protocol_has_46_runs_and_160_seconds() {
        let p = Protocol::builtin("br2", 1.0).unwrap();
        assert_eq!(p.runs.len(), 46);
        assert!((p.simulated_seconds() - 160.0).abs() < 1e-12);
        let first = &p.runs[0];
        assert_eq!(first.schedule.signal("bend").unwrap().value(0.5), 15.0);
        assert_eq!(first.schedule.signal("twist_cw").unwrap().value(0.5), 0.0);
        let seq = &p.runs[12];
        assert_eq!(seq.duration, 4.0);
        assert_eq!(seq.schedule.signal("bend").unwrap().value(1.5), 0.0);
        assert_eq!(seq.schedule.signal("bend").unwrap().value(2.5), 15.0);
        assert_eq!(seq.schedule.signal("twist_cw").unwrap().value(1.5), 5.0);
        assert!(p.runs[23].schedule.signal("twist_ccw").is_some());
        // no duplicate (bend, twist, order, chamber)
        let mut names: Vec<&str> = p.runs.iter().map(|r| r.name.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), 46);
    }

    #[test]
    fn toml_schedules() {
        let p = Protocol::from_toml_str(
            "duration = 2.0\n[inputs]\nbend = [[0.0, 0.0], [1.0, 30.0]]\n",
            "a.toml",
            "a",
            None,
        )
        .unwrap();
        assert_eq!(p.runs.len(), 1);
        assert_eq!(p.runs[0].duration, 2.0);
        let p = Protocol::from_toml_str(
            "[[run]]\nduration = 1.0\ninputs = { bend = [[0, 1]] }\n[[run]]\nname = \"x\"\nduration = 2.0\n",
            "b.toml",
            "b",
            None,
        )
        .unwrap();
        assert_eq!(p.runs.len(), 2);
        assert_eq!(p.runs[1].name, "x");
        let e = Protocol::from_toml_str("[inputs]\nbend = [[0, 1]]\n", "c.toml", "c", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration"), "{e}");
        let e = Protocol::from_toml_str(
            "duration = 1.0\n[inputs]\nbend = [[1, 1], [0, 2]]\n",
            "c.toml",
            "c",
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("increase"), "{e}");
    }
}
