//! The figures fastrod draws (PNG and SVG through `fastrod-io`'s plotting): a reconstruction
//! against the ground truth of a simulated recording (strain profiles at a few instants,
//! the tip trajectory, the error over time), the solver comparison of `fastrod bench`, and
//! the loss curves of a training run. They live here, above the algorithm crates, which
//! return numbers only.

use std::path::{Path, PathBuf};

use fastrod_core::{Arm, StrainComponent};
use fastrod_io::plot::{BoxPlot, Figure, LineChart, Panel, PlotError, Series};
use fastrod_io::{GroundTruth, Reconstruction};
use fastrod_learn::TrainOutcome;
use fastrod_solve::BenchReport;

/// Per-frame distance of the reconstructed centreline to the true one.
#[derive(Clone, Debug, PartialEq)]
pub struct CentrelineError {
    /// Mean over the nodes of `|x_j − x̂_j|`, per frame \[m\].
    pub mean: Vec<f64>,
    /// Tip distance `|x_n − x̂_n|`, per frame \[m\].
    pub tip: Vec<f64>,
}

/// `mean_j |x_j − x̂_j|` and `|x_n − x̂_n|` per frame (flagged frames give NaN).
#[must_use]
pub fn centreline_error(rec: &Reconstruction, truth: &[GroundTruth]) -> CentrelineError {
    let (mut mean, mut tip) = (Vec::new(), Vec::new());
    for (f, g) in rec.frames.iter().zip(truth) {
        if f.flagged {
            mean.push(f64::NAN);
            tip.push(f64::NAN);
            continue;
        }
        let d: Vec<f64> = f
            .posture
            .position
            .iter()
            .zip(&g.posture.position)
            .map(|(a, b)| (*a - *b).norm())
            .collect();
        mean.push(d.iter().sum::<f64>() / d.len() as f64);
        tip.push(*d.last().unwrap_or(&f64::NAN));
    }
    CentrelineError { mean, tip }
}

fn strain_profile(arm: &Arm, c: StrainComponent, values: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    let s = if c.is_curvature() {
        &arm.node_arc_lengths()[1..arm.elements()]
    } else {
        arm.element_centres()
    };
    s.iter().enumerate().map(|(i, s)| (*s, values(i))).collect()
}

/// Strain profiles, estimated (markers) vs true (lines), at the given frames;
/// one panel per free strain component. Writes `<stem>.png` and `<stem>.svg`.
///
/// # Errors
/// [`PlotError`] when the files cannot be written.
pub fn strain_profiles(
    stem: &Path,
    rec: &Reconstruction,
    truth: &[GroundTruth],
    frames: &[usize],
) -> Result<[PathBuf; 2], PlotError> {
    let panels = strain_panels(rec, truth, frames);
    let columns = panels.len().min(3);
    Figure {
        panels,
        columns,
        panel_size: (640, 480),
    }
    .save(stem)
}

/// The panels of [`strain_profiles`]: one per free strain component, estimated (markers)
/// vs true (lines) at the given frames.
#[must_use]
pub fn strain_panels(rec: &Reconstruction, truth: &[GroundTruth], frames: &[usize]) -> Vec<Panel> {
    let arm = &rec.arm;
    let mut panels = Vec::new();
    for c in arm.free_strains().components() {
        let mut series = Vec::new();
        for (j, &t) in frames.iter().enumerate() {
            let label = format!("t = {:.2} s", rec.time[t]);
            let truth_pts = strain_profile(arm, c, |i| truth[t].strain.get(c, i));
            let est_pts = strain_profile(arm, c, |i| rec.frames[t].strain.get(c, i));
            series.push(Series::line(format!("true, {label}"), truth_pts).with_color(j));
            series.push(
                Series::markers(format!("{}, {label}", solver_of(rec)), est_pts).with_color(j),
            );
        }
        let unit = if c.is_curvature() { "1/m" } else { "-" };
        panels.push(Panel::Lines(LineChart {
            title: format!("{c} along the arm ({})", solver_of(rec)),
            x_label: "arc length s [m]".into(),
            y_label: format!("{c} [{unit}]"),
            log_y: false,
            series,
        }));
    }
    panels
}

/// The solver that made `rec`, for titles and legends (`reconstruction` when unknown).
fn solver_of(rec: &Reconstruction) -> &str {
    if rec.solver.is_empty() {
        "reconstruction"
    } else {
        &rec.solver
    }
}

/// Tip coordinates over time, estimated vs true (one panel per coordinate).
///
/// # Errors
/// [`PlotError`] when the files cannot be written.
pub fn tip_trajectory(
    stem: &Path,
    rec: &Reconstruction,
    truth: &[GroundTruth],
) -> Result<[PathBuf; 2], PlotError> {
    let panels = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(a, name)| {
            let t = rec.time.iter().copied();
            let truth_pts = t
                .clone()
                .zip(truth.iter().map(|g| g.posture.tip()[a] * 1e3))
                .collect();
            let est_pts = t
                .zip(rec.frames.iter().map(|f| {
                    if f.flagged {
                        f64::NAN
                    } else {
                        f.posture.tip()[a] * 1e3
                    }
                }))
                .collect();
            Panel::Lines(LineChart {
                title: format!("tip {name} ({})", solver_of(rec)),
                x_label: "time [s]".into(),
                y_label: format!("{name} [mm]"),
                log_y: false,
                series: vec![
                    Series::line("true", truth_pts),
                    Series::markers(format!("estimated ({})", solver_of(rec)), est_pts),
                ],
            })
        })
        .collect();
    Figure {
        panels,
        columns: 3,
        panel_size: (560, 420),
    }
    .save(stem)
}

/// Centreline error (mean and tip, mm) and marker error `e = Φ/N_m` over time.
///
/// # Errors
/// [`PlotError`] when the files cannot be written.
pub fn error_over_time(
    stem: &Path,
    rec: &Reconstruction,
    truth: &[GroundTruth],
) -> Result<[PathBuf; 2], PlotError> {
    let err = centreline_error(rec, truth);
    let t = &rec.time;
    let mm = |v: &[f64]| {
        t.iter()
            .copied()
            .zip(v.iter().map(|x| x * 1e3))
            .collect::<Vec<_>>()
    };
    let centre = LineChart {
        title: format!("centreline error ({})", solver_of(rec)),
        x_label: "time [s]".into(),
        y_label: "error [mm]".into(),
        log_y: false,
        series: vec![
            Series::line("mean over nodes", mm(&err.mean)),
            Series::line("tip", mm(&err.tip)),
        ],
    };
    let marker = LineChart {
        title: format!("marker error e = Φ/N_m ({})", solver_of(rec)),
        x_label: "time [s]".into(),
        y_label: "e".into(),
        log_y: true,
        series: vec![Series::line(
            "e",
            t.iter()
                .copied()
                .zip(rec.frames.iter().map(|f| f.error))
                .collect(),
        )],
    };
    Figure {
        panels: vec![Panel::Lines(centre), Panel::Lines(marker)],
        columns: 2,
        panel_size: (640, 440),
    }
    .save(stem)
}

/// The solver comparison of `fastrod bench reconstruct` (the reference publication's Fig. 3a):
/// time per frame on a log axis and the normalised loss, one box per solver; with ground truth also the centreline error (a lower `J` is not a better
/// posture when a solver fits the markers' noise).
#[must_use]
pub fn bench_figure(report: &BenchReport) -> Figure {
    let times = BoxPlot {
        title: format!("time per frame ({}, one core)", report.arm),
        y_label: "time per frame [s]".into(),
        log_y: true,
        groups: report
            .rows
            .iter()
            .map(|r| (r.solver.label().to_string(), r.latency.clone()))
            .collect(),
    };
    let losses = BoxPlot {
        title: "normalised loss J/(η·N_m)".into(),
        y_label: "J/(η·N_m)".into(),
        log_y: true,
        groups: report
            .rows
            .iter()
            .map(|r| (r.solver.label().to_string(), r.normalized_loss.clone()))
            .collect(),
    };
    let mut panels = vec![Panel::Boxes(times), Panel::Boxes(losses)];
    if report.rows.iter().any(|r| !r.centreline.is_empty()) {
        panels.push(Panel::Boxes(BoxPlot {
            title: "centreline error against ground truth".into(),
            y_label: "mean node error [mm]".into(),
            log_y: true,
            groups: report
                .rows
                .iter()
                .map(|r| {
                    let mm = r.centreline.iter().map(|e| e * 1e3).collect();
                    (r.solver.label().to_string(), mm)
                })
                .collect(),
        }));
    }
    let columns = panels.len();
    Figure {
        panels,
        columns,
        panel_size: (760, 520),
    }
}

/// Draws [`bench_figure`] into `<stem>.png` and `<stem>.svg`.
///
/// # Errors
/// [`PlotError`] when the files cannot be written.
pub fn write_bench_figure(report: &BenchReport, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    bench_figure(report).save(stem)
}

/// Draws the loss curves (training steps, validation per epoch, noise floor; log
/// scale) into `<stem>.png` and `<stem>.svg`.
///
/// # Errors
/// [`PlotError`] when the files cannot be written.
pub fn training_losses(outcome: &TrainOutcome, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let mut series = Vec::new();
    for (k, h) in outcome.runs.iter().enumerate() {
        let tag = if outcome.runs.len() > 1 {
            format!(" (seed {})", h.seed)
        } else {
            String::new()
        };
        // the step losses, averaged into at most 1000 points
        let steps = h.train_loss.len().max(1);
        let bin = steps.div_ceil(1000).max(1);
        let pts: Vec<(f64, f64)> = h
            .train_loss
            .chunks(bin)
            .enumerate()
            .map(|(i, c)| {
                let x = ((i * bin) as f64 + c.len() as f64 / 2.0) / h.steps_per_epoch as f64;
                (x, c.iter().sum::<f64>() / c.len() as f64)
            })
            .collect();
        if k == outcome.kept || outcome.runs.len() <= 4 {
            series.push(Series::line(format!("train{tag}"), pts));
        }
        let val: Vec<(f64, f64)> = h
            .validation_loss
            .iter()
            .enumerate()
            .map(|(e, v)| (e as f64, *v))
            .collect();
        series.push(Series::line(format!("validation{tag}"), val));
    }
    let epochs = outcome
        .history()
        .validation_loss
        .len()
        .saturating_sub(1)
        .max(1) as f64;
    series.push(Series::line(
        "noise floor: J at the true coefficients",
        vec![(0.0, outcome.noise_floor), (epochs, outcome.noise_floor)],
    ));
    let chart = LineChart {
        title: format!(
            "Training on the objective J ({}): best validation J/(ηN_m) = {:.4e} at epoch {}",
            outcome.model.arm().name(),
            outcome.history().best_validation_loss(),
            outcome.history().best_epoch
        ),
        x_label: "epoch".into(),
        y_label: "J / (η N_m)".into(),
        log_y: true,
        series,
    };
    chart.save(stem)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::{Vec3, integrate};
    use fastrod_io::ReconstructedFrame;

    #[test]
    fn figures_of_a_reconstruction() {
        let arm = Arm::preset("br2").unwrap();
        let (mut frames, mut truth, mut time) = (Vec::new(), Vec::new(), Vec::new());
        for t in 0..20 {
            let mut s = arm.rest_strain().clone();
            for (i, k) in s.kappa.iter_mut().enumerate() {
                *k = Vec3::new(
                    0.1,
                    0.8 * t as f64 * (1.0 - i as f64 / 120.0),
                    -0.5 * t as f64,
                );
            }
            let mut est = s.clone();
            for k in est.kappa.iter_mut() {
                k[1] += 0.3;
            }
            truth.push(GroundTruth {
                posture: integrate(&arm, &s),
                strain: s,
            });
            frames.push(ReconstructedFrame {
                beyond_prior: false,
                smoothed: false,
                posture: integrate(&arm, &est),
                strain: est,
                coefficients: vec![],
                objective: 1.0,
                error: 1e-5 * (1.0 + t as f64),
                normalized_loss: 1.0 / 3e4,
                latency_s: 1e-6,
                iterations: 0,
                converged: true,
                rejected: Vec::new(),
                flagged: t == 7,
            });
            time.push(t as f64 / 15.0);
        }
        let rec = Reconstruction {
            arm,
            time,
            frames,
            solver: "test".into(),
        };
        let err = centreline_error(&rec, &truth);
        assert!(err.mean[7].is_nan() && err.tip[19] > err.mean[19] && err.tip[19] > 1e-4);
        let dir = tempfile::tempdir().unwrap();
        let keep = std::env::var_os("FASTROD_KEEP_PLOT").map(PathBuf::from);
        let base = keep.as_deref().unwrap_or(dir.path());
        for [png, svg] in [
            strain_profiles(&base.join("strains"), &rec, &truth, &[2, 10, 19]).unwrap(),
            tip_trajectory(&base.join("tip"), &rec, &truth).unwrap(),
            error_over_time(&base.join("error"), &rec, &truth).unwrap(),
        ] {
            assert!(std::fs::metadata(png).unwrap().len() > 10_000);
            assert!(std::fs::read_to_string(svg).unwrap().contains("<svg"));
        }
    }
}
