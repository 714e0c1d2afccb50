//! The strain dataset of octopus reaches (docs/conventions.md §6) with per-run metadata, and the
//! summary `fastrod simulate` and the octopus demo print.

use std::fmt::Write as _;
use std::path::Path;

use fastrod_io::{IoError, StrainDataset, StrainFrame};
use fastrod_sim::ReachOutcome;

/// The strain dataset of finished reaches, in protocol order, each frame tagged with its
/// reach's index.
#[must_use]
pub fn dataset_of_reaches(arm: &fastrod_core::Arm, outcome: &ReachOutcome) -> StrainDataset {
    let frames = outcome
        .reaches
        .iter()
        .flat_map(|r| {
            r.run.frames.iter().map(move |f| StrainFrame {
                time: f.time,
                run: r.run.index as i64,
                strain: f.strain.clone(),
                posture: f.posture.clone(),
            })
        })
        .collect();
    StrainDataset {
        arm: arm.clone(),
        frames,
    }
}

/// Writes the reaches as a strain dataset plus, per reach `r` (in the order of the finished
/// reaches; `run_index[r]` is the `run` of its frames):
///
/// | array | shape | what |
/// |---|---|---|
/// | `run_index` | (R) i64 | the reach's index in its protocol (the frames' `run`) |
/// | `run_grid_index` | (R) i64 | index in COOMM's 64-target grid, −1 for other targets |
/// | `run_target` | (R, 3) | target position \[m\] |
/// | `run_activation` | (R, G, n) | the controller's activations per group and element |
/// | `run_controller_iterations` | (R) i64 | iterations of the controller |
/// | `run_controller_converged` | (R) bool | whether it converged |
/// | `run_static_tip` | (R, 3) | tip of the controller's static rod \[m\] |
/// | `run_reached` | (R) bool | whether a node came within the target radius |
/// | `run_reach_time` | (R) | when \[s\] (NaN if not reached) |
/// | `run_min_distance` | (R) | smallest node–target distance \[m\] |
/// | `run_duration` | (R) | simulated time \[s\] |
/// | `muscle_groups` | 0-d string | the group names, comma-separated (axis G) |
///
/// # Errors
/// [`IoError`] if the file cannot be written.
pub fn write_reach_dataset(
    path: &Path,
    arm: &fastrod_core::Arm,
    outcome: &ReachOutcome,
) -> Result<StrainDataset, IoError> {
    let dataset = dataset_of_reaches(arm, outcome);
    let rs = &outcome.reaches;
    let r = rs.len();
    let n = arm.elements();
    let groups = rs.first().map_or(0, |x| x.groups.len());
    dataset.write_npz_extra(path, false, |out| {
        out.i64(
            "run_index",
            &[r],
            rs.iter().map(|x| x.run.index as i64).collect(),
        )?;
        out.i64(
            "run_grid_index",
            &[r],
            rs.iter()
                .map(|x| x.spec.grid_index.map_or(-1, |i| i as i64))
                .collect(),
        )?;
        out.f64(
            "run_target",
            &[r, 3],
            rs.iter().flat_map(|x| x.spec.target.0).collect(),
        )?;
        out.f64(
            "run_activation",
            &[r, groups, n],
            rs.iter()
                .flat_map(|x| x.activations.iter().flatten().copied())
                .collect(),
        )?;
        out.i64(
            "run_controller_iterations",
            &[r],
            rs.iter().map(|x| x.controller_iterations as i64).collect(),
        )?;
        out.bool(
            "run_controller_converged",
            &[r],
            rs.iter().map(|x| x.controller_converged).collect(),
        )?;
        out.f64(
            "run_static_tip",
            &[r, 3],
            rs.iter().flat_map(|x| x.static_tip.0).collect(),
        )?;
        out.bool("run_reached", &[r], rs.iter().map(|x| x.reached).collect())?;
        out.f64(
            "run_reach_time",
            &[r],
            rs.iter()
                .map(|x| x.reach_time.unwrap_or(f64::NAN))
                .collect(),
        )?;
        out.f64(
            "run_min_distance",
            &[r],
            rs.iter().map(|x| x.min_distance).collect(),
        )?;
        out.f64(
            "run_duration",
            &[r],
            rs.iter().map(|x| x.run.simulated).collect(),
        )?;
        let names = rs.first().map(|x| x.groups.join(",")).unwrap_or_default();
        out.string("muscle_groups", &names)
    })?;
    Ok(dataset)
}

/// One line per reach: target, controller iterations and time, reached (when) or the
/// closest approach; then the unreached targets and the failures.
#[must_use]
pub fn reach_summary(outcome: &ReachOutcome) -> String {
    let mut s = String::new();
    for r in &outcome.reaches {
        let x = r.spec.target;
        let status = match r.reach_time {
            Some(t) => format!("reached at {t:.2} s"),
            None => format!(
                "not reached in {:.2} s (closest {:.1} mm)",
                r.run.simulated,
                r.min_distance * 1e3
            ),
        };
        let _ = writeln!(
            s,
            "  {:>3} {:>5} ({:.3}, {:.3}, {:.3}) m  controller {:>6} it. {:>5.2} s{}  {status}",
            r.run.index,
            r.spec
                .grid_index
                .map_or_else(|| "-".to_string(), |i| format!("#{i}")),
            x[0],
            x[1],
            x[2],
            r.controller_iterations,
            r.controller_wall.as_secs_f64(),
            if r.controller_converged {
                ""
            } else {
                " (not converged)"
            },
        );
    }
    let unreached = outcome.unreached();
    if !unreached.is_empty() {
        let _ = writeln!(
            s,
            "  {} of {} targets not reached: {}",
            unreached.len(),
            outcome.reaches.len(),
            unreached
                .iter()
                .map(|r| r.spec.name.clone())
                .collect::<Vec<_>>()
                .join("; ")
        );
    }
    for f in &outcome.failures {
        let _ = writeln!(s, "  reach {} failed: {}", f.index, f.error);
    }
    s
}
