//! The solver comparison of the reference publication's Fig. 3a on a recording: per
//! solver the time per frame (median, p99) and the normalised loss (median, spread), and
//! the centreline error against ground truth when present; as a table, a CSV file and a
//! figure.
//!
//! Every solver runs on one thread, frames in order, after a short warm-up (a few frames
//! solved and discarded), so the times are one core's. The solvers that run on every frame
//! take turns frame by frame (frame 1 through each, then frame 2, …; each keeps its own
//! warm start and filter state, so the answers are those of a run alone): a machine whose
//! speed drifts over the run slows them alike, and the paired differences of their times
//! per frame ([`BenchReport::paired`]) measure what one solver costs over another.

use std::fmt::Write as _;

use fastrod_core::MarkerFrame;
use fastrod_io::{GroundTruth, MarkerRecording, ReconstructedFrame, Reconstruction};

use crate::error::{SolveError, check_option};
use crate::estimation::{FilterOptions, MapOptions, Temporal};
use crate::fb::{FbOptions, fb_names};
use crate::lm::{LmOptions, lm_names};
use crate::pipeline::{blank_frame, check_recording, write_frame};
use crate::reconstructor::{Inputs, Reconstructor, ReconstructorOptions, SolverKind, at_frame};
use crate::stats::{Distribution, Summary, format_seconds};

/// A solver as the benchmark runs it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BenchSolver {
    /// The network alone.
    Nn,
    /// The network with its refinement.
    NnLm,
    /// The network with the MAP refinement (needs the coefficient prior).
    NnMap,
    /// `nn+map` tracked by the temporal filter over the recording's time stamps (needs
    /// the prior and the process noise).
    NnMapFilter,
    /// Levenberg–Marquardt in the basis, warm-started.
    Lm,
    /// Levenberg–Marquardt on the full strain, warm-started.
    LmFull,
    /// The FB baseline from the rest strain on every frame.
    FbCold,
    /// The FB baseline warm-started from the previous frame.
    FbWarm,
}

impl BenchSolver {
    /// All of them, in table order.
    pub const ALL: [BenchSolver; 8] = [
        BenchSolver::Nn,
        BenchSolver::NnLm,
        BenchSolver::NnMap,
        BenchSolver::NnMapFilter,
        BenchSolver::Lm,
        BenchSolver::LmFull,
        BenchSolver::FbCold,
        BenchSolver::FbWarm,
    ];

    /// The label in tables and figures.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            BenchSolver::Nn => "nn",
            BenchSolver::NnLm => "nn+lm",
            BenchSolver::NnMap => "nn+map",
            BenchSolver::NnMapFilter => "nn+map+filter",
            BenchSolver::Lm => "lm (warm)",
            BenchSolver::LmFull => "lm-full (warm)",
            BenchSolver::FbCold => "fb (cold)",
            BenchSolver::FbWarm => "fb (warm)",
        }
    }

    /// The command-line name: `nn`, `nn+lm`, `nn+map`, `nn+map+filter`, `lm`, `lm-full`,
    /// `fb-cold`, `fb-warm`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            BenchSolver::Nn => "nn",
            BenchSolver::NnLm => "nn+lm",
            BenchSolver::NnMap => "nn+map",
            BenchSolver::NnMapFilter => "nn+map+filter",
            BenchSolver::Lm => "lm",
            BenchSolver::LmFull => "lm-full",
            BenchSolver::FbCold => "fb-cold",
            BenchSolver::FbWarm => "fb-warm",
        }
    }

    /// Parses a [`name`](Self::name).
    ///
    /// # Errors
    /// A message listing the names.
    pub fn parse(s: &str) -> Result<BenchSolver, String> {
        BenchSolver::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown solver `{s}`: use nn, nn+lm, nn+map, nn+map+filter, lm, lm-full, fb-cold, fb-warm"
                )
            })
    }

    fn kind(self) -> SolverKind {
        match self {
            BenchSolver::Nn => SolverKind::Nn,
            BenchSolver::NnLm => SolverKind::NnLm,
            BenchSolver::NnMap | BenchSolver::NnMapFilter => SolverKind::NnMap,
            BenchSolver::Lm => SolverKind::Lm,
            BenchSolver::LmFull => SolverKind::LmFull,
            BenchSolver::FbCold | BenchSolver::FbWarm => SolverKind::Fb,
        }
    }

    fn warm(self) -> bool {
        self != BenchSolver::FbCold
    }

    /// Runs on every frame of the recording (all but the FB baseline's two rows).
    fn every_frame(self) -> bool {
        !matches!(self, BenchSolver::FbCold | BenchSolver::FbWarm)
    }

    /// Whether `options` give what the solver needs beyond the inputs: the coefficient
    /// prior for `nn+map`, and the process noise too for the filter.
    fn configured(self, options: &BenchOptions) -> bool {
        match self {
            BenchSolver::NnMap => options.map.prior.is_some(),
            BenchSolver::NnMapFilter => {
                options.map.prior.is_some() && options.filter.process.is_some()
            }
            _ => true,
        }
    }
}

/// Settings of the benchmark.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchOptions {
    /// The solvers (`--solvers`; default: every one the inputs allow).
    pub solvers: Option<Vec<BenchSolver>>,
    /// Use the first this many frames (`--frames`; default: all).
    pub max_frames: Option<usize>,
    /// `fb (cold)` runs on this many frames spread evenly over the recording
    /// (`--fb-cold-frames`; default `10`: a cold FB frame takes thousands of iterations).
    pub fb_cold_frames: usize,
    /// `fb (warm)` runs on the first this many frames (in order; `--fb-warm-frames`;
    /// default `20`: a warm FB frame still takes up to tens of thousands of iterations).
    pub fb_warm_frames: usize,
    /// Frames solved and discarded before timing each solver (default `3`).
    pub warmup: usize,
    /// `lm`, `lm-full` settings.
    pub lm: LmOptions,
    /// `nn+lm`'s refinement.
    pub refine: LmOptions,
    /// FB settings.
    pub fb: FbOptions,
    /// The MAP refinement's noise and prior (`nn+map`, `nn+map+filter`; without a prior
    /// neither runs by default, and asking for them fails).
    pub map: MapOptions,
    /// The temporal filter's settings (`nn+map+filter`; without the process noise it does
    /// not run by default, and asking for it fails).
    pub filter: FilterOptions,
}

impl Default for BenchOptions {
    fn default() -> BenchOptions {
        BenchOptions {
            solvers: None,
            max_frames: None,
            fb_cold_frames: 10,
            fb_warm_frames: 20,
            warmup: 3,
            lm: LmOptions::default(),
            refine: LmOptions::refinement(),
            fb: FbOptions::default(),
            map: MapOptions::default(),
            filter: FilterOptions::default(),
        }
    }
}

/// One solver's results.
#[derive(Clone, Debug)]
pub struct BenchRow {
    /// The solver.
    pub solver: BenchSolver,
    /// The recording's frames it ran on.
    pub frames: Vec<usize>,
    /// Its statistics.
    pub summary: Summary,
    /// Time per frame \[s\] (flagged frames included).
    pub latency: Vec<f64>,
    /// Normalised loss per reconstructed frame.
    pub normalized_loss: Vec<f64>,
    /// Mean centreline error per reconstructed frame \[m\] (empty without ground truth).
    pub centreline: Vec<f64>,
}

/// The comparison.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// The arm's name.
    pub arm: String,
    /// Frames of the recording used.
    pub frames: usize,
    /// Markers of the arm.
    pub markers: usize,
    /// Coefficients of the basis (0 without one).
    pub parameters: usize,
    /// One row per solver.
    pub rows: Vec<BenchRow>,
}

/// Runs the comparison of the solvers on a recording (time per frame, normalised loss, centreline error per solver).
///
/// # Errors
/// [`SolveError::InvalidOption`], [`SolveError::MissingInput`] when a requested solver
/// lacks its model or basis, the recording's checks, and solver errors.
pub fn bench_reconstruct(
    inputs: &Inputs,
    recording: &MarkerRecording,
    options: &BenchOptions,
) -> Result<BenchReport, SolveError> {
    options.lm.validate_named(&lm_names!("BenchOptions::lm."))?;
    options
        .refine
        .validate_named(&lm_names!("BenchOptions::refine."))?;
    options.fb.validate_named(&fb_names!("BenchOptions::fb."))?;
    check_option(
        options.fb_cold_frames >= 1,
        "BenchOptions::fb_cold_frames",
        options.fb_cold_frames,
        "at least 1",
    )?;
    check_option(
        options.fb_warm_frames >= 1,
        "BenchOptions::fb_warm_frames",
        options.fb_warm_frames,
        "at least 1",
    )?;
    check_option(
        options.max_frames != Some(0),
        "BenchOptions::max_frames",
        0,
        "at least 1 (leave it out for every frame)",
    )?;
    let arm = &inputs.arm;
    check_recording(arm, recording)?;
    let total = options
        .max_frames
        .map_or(recording.len(), |m| m.min(recording.len()));
    check_option(
        total >= 1,
        "the recording",
        "0 frames",
        "a recording with at least one frame",
    )?;
    let solvers: Vec<BenchSolver> = match &options.solvers {
        Some(s) => s.clone(),
        None => BenchSolver::ALL
            .into_iter()
            .filter(|s| inputs.allows(s.kind()) && s.configured(options))
            .collect(),
    };
    let mut runs = Vec::with_capacity(solvers.len());
    for &solver in &solvers {
        let frames: Vec<usize> = match solver {
            BenchSolver::FbCold => {
                let k = options.fb_cold_frames.min(total);
                (0..k).map(|i| i * total / k).collect()
            }
            BenchSolver::FbWarm => (0..options.fb_warm_frames.min(total)).collect(),
            _ => (0..total).collect(),
        };
        let temporal = if solver == BenchSolver::NnMapFilter {
            Temporal::Filter
        } else {
            Temporal::None
        };
        let mut frame_options = ReconstructorOptions::new(solver.kind())
            .with_lm(options.lm)
            .with_refine(options.refine)
            .with_fb(options.fb)
            .with_warm_start(solver.warm())
            .with_temporal(temporal)
            .with_filter(options.filter.clone());
        frame_options.map = options.map.clone();
        let reconstructor = Reconstructor::new(inputs.clone(), frame_options)?;
        runs.push(Run::new(
            reconstructor,
            solver,
            frames,
            options.warmup,
            recording,
        )?);
    }
    // the solvers of every frame take turns frame by frame; the FB baseline's rows (other
    // frames, seconds each) run alone after them
    for t in 0..total {
        for run in runs.iter_mut().filter(|r| r.solver.every_frame()) {
            run.step(t, t, recording)?;
        }
    }
    for run in runs.iter_mut().filter(|r| !r.solver.every_frame()) {
        for i in 0..run.frames.len() {
            run.step(i, run.frames[i], recording)?;
        }
    }
    let parameters = runs
        .iter()
        .map(|r| r.reconstructor.parameters())
        .max()
        .unwrap_or(0);
    let rows = runs.into_iter().map(|r| r.finish(recording)).collect();
    Ok(BenchReport {
        arm: arm.name().to_string(),
        frames: total,
        markers: arm.marker_count(),
        parameters,
        rows,
    })
}

/// One solver's run through the benchmark.
struct Run {
    reconstructor: Reconstructor,
    solver: BenchSolver,
    frames: Vec<usize>,
    out: Vec<ReconstructedFrame>,
}

impl Run {
    /// The solver warmed up on its first `warmup` frames, then reset.
    fn new(
        mut reconstructor: Reconstructor,
        solver: BenchSolver,
        frames: Vec<usize>,
        warmup: usize,
        recording: &MarkerRecording,
    ) -> Result<Run, SolveError> {
        for &t in frames.iter().take(warmup) {
            reconstructor
                .reconstruct_at(&recording.frames[t], recording.time[t])
                .map_err(|e| at_frame(e, t))?;
        }
        reconstructor.reset();
        let (n, p) = (reconstructor.arm().elements(), reconstructor.parameters());
        let out = frames.iter().map(|_| blank_frame(n, p)).collect();
        Ok(Run {
            reconstructor,
            solver,
            frames,
            out,
        })
    }

    /// Its `i`-th frame, recording frame `t` (at its time stamp: the filter predicts over
    /// it, the others do not use it).
    fn step(&mut self, i: usize, t: usize, recording: &MarkerRecording) -> Result<(), SolveError> {
        let result = self
            .reconstructor
            .reconstruct_at(&recording.frames[t], recording.time[t])
            .map_err(|e| at_frame(e, t))?;
        write_frame(result, &mut self.out[i], &mut []);
        Ok(())
    }

    fn finish(self, recording: &MarkerRecording) -> BenchRow {
        let Run {
            reconstructor,
            solver,
            frames,
            out,
        } = self;
        let arm = reconstructor.arm().clone();
        let reconstruction = Reconstruction {
            arm: arm.clone(),
            time: frames.iter().map(|&t| recording.time[t]).collect(),
            frames: out,
            solver: solver.label().to_string(),
        };
        let valid: Vec<usize> = frames
            .iter()
            .map(|&t| MarkerFrame::valid_count(&recording.frames[t]))
            .collect();
        let truth: Option<Vec<GroundTruth>> = recording
            .truth
            .as_ref()
            .map(|tr| frames.iter().map(|&t| tr[t].clone()).collect());
        let summary = Summary::of(&reconstruction, &valid, truth.as_deref());
        let centreline = truth.as_ref().map_or_else(Vec::new, |tr| {
            reconstruction
                .frames
                .iter()
                .zip(tr)
                .filter(|(f, _)| !f.flagged)
                .map(|(f, g)| {
                    let x = &f.posture.position;
                    x.iter()
                        .zip(&g.posture.position)
                        .map(|(a, b)| (*a - *b).norm())
                        .sum::<f64>()
                        / x.len() as f64
                })
                .collect()
        });
        let eta = arm.eta();
        BenchRow {
            solver,
            frames,
            latency: reconstruction.frames.iter().map(|f| f.latency_s).collect(),
            normalized_loss: reconstruction
                .frames
                .iter()
                .zip(&valid)
                .filter(|(f, _)| !f.flagged)
                .map(|(f, m)| f.objective / (eta * *m as f64))
                .collect(),
            centreline,
            summary,
        }
    }
}

/// The paired difference of two solvers' times on the same frames.
#[derive(Clone, Debug, PartialEq)]
pub struct Paired {
    /// The solver whose extra time is measured.
    pub solver: BenchSolver,
    /// The one it is measured against.
    pub baseline: BenchSolver,
    /// Per frame, `time(solver) − time(baseline)` \[s\].
    pub difference: Distribution,
}

/// A ratio of median times per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Ratio {
    /// The slower solver.
    pub numerator: BenchSolver,
    /// The faster one.
    pub denominator: BenchSolver,
    /// `median(numerator) / median(denominator)`.
    pub value: f64,
}

impl BenchReport {
    /// The row of `solver`, when it ran.
    #[must_use]
    pub fn row(&self, solver: BenchSolver) -> Option<&BenchRow> {
        self.rows.iter().find(|r| r.solver == solver)
    }

    /// `time(solver) − time(baseline)` frame by frame, when both ran on the same frames
    /// (the solvers of every frame do: they took turns frame by frame).
    #[must_use]
    pub fn paired(&self, solver: BenchSolver, baseline: BenchSolver) -> Option<Paired> {
        let (a, b) = (self.row(solver)?, self.row(baseline)?);
        (a.frames == b.frames).then(|| Paired {
            solver,
            baseline,
            difference: Distribution::of(a.latency.iter().zip(&b.latency).map(|(x, y)| x - y)),
        })
    }

    /// The paired differences of interest: what the MAP refinement and the filter cost
    /// over `nn+lm`, where they ran.
    #[must_use]
    pub fn costs(&self) -> Vec<Paired> {
        [BenchSolver::NnMap, BenchSolver::NnMapFilter]
            .into_iter()
            .filter_map(|s| self.paired(s, BenchSolver::NnLm))
            .collect()
    }

    /// The speed-ups of interest: `fb (cold)` and `fb (warm)` over `nn`, `nn+lm` and
    /// `lm (warm)`, where both ran.
    #[must_use]
    pub fn ratios(&self) -> Vec<Ratio> {
        let mut out = Vec::new();
        for num in [BenchSolver::FbCold, BenchSolver::FbWarm] {
            for den in [BenchSolver::Nn, BenchSolver::NnLm, BenchSolver::Lm] {
                if let (Some(a), Some(b)) = (self.row(num), self.row(den)) {
                    out.push(Ratio {
                        numerator: num,
                        denominator: den,
                        value: a.summary.latency.median / b.summary.latency.median,
                    });
                }
            }
        }
        out
    }

    /// The table printed by `fastrod bench reconstruct`.
    #[must_use]
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} frames on `{}` ({} markers, p = {}), one thread\n",
            self.frames, self.arm, self.markers, self.parameters
        );
        let _ = writeln!(
            s,
            "{:<15} {:>6} {:>11} {:>11} {:>7} {:>10} {:>11} {:>23} {:>17} {:>10}",
            "solver",
            "frames",
            "time med",
            "time p99",
            "iters",
            "t/iter",
            "loss med",
            "loss [p5, p95]",
            "centreline",
            "tip"
        );
        for r in &self.rows {
            let m = &r.summary;
            let (centre, tip) = match &m.truth {
                Some(t) => (
                    format!(
                        "{:.2} mm {:.2}%L",
                        t.centreline.mean * 1e3,
                        100.0 * t.centreline.mean / t.length
                    ),
                    format!("{:.2} mm", t.tip.mean * 1e3),
                ),
                None => ("–".into(), "–".into()),
            };
            let _ = writeln!(
                s,
                "{:<15} {:>6} {:>11} {:>11} {:>7} {:>10} {:>11.4e} {:>23} {:>17} {:>10}",
                r.solver.label(),
                m.frames,
                format_seconds(m.latency.median),
                format_seconds(m.latency.p99),
                format!("{:.0}", m.iterations.median),
                m.time_per_iteration.map_or("–".into(), format_seconds),
                m.normalized_loss.median,
                format!(
                    "[{:.3e}, {:.3e}]",
                    m.normalized_loss.p5, m.normalized_loss.p95
                ),
                centre,
                tip
            );
        }
        for c in self.costs() {
            let d = &c.difference;
            let _ = writeln!(
                s,
                "{} − {}: {} median per frame, mean {}, [p5, p95] [{}, {}] (same frames, in turns)",
                c.solver.label(),
                c.baseline.label(),
                format_signed_seconds(d.median),
                format_signed_seconds(d.mean),
                format_signed_seconds(d.p5),
                format_signed_seconds(d.p95)
            );
        }
        for ratio in self.ratios() {
            let _ = writeln!(
                s,
                "{} / {}: {:.3e}× (median time per frame)",
                ratio.numerator.label(),
                ratio.denominator.label(),
                ratio.value
            );
        }
        s
    }
}

/// A time difference with its sign (`+1.2 µs`, `−300 ns`).
fn format_signed_seconds(t: f64) -> String {
    if !t.is_finite() {
        "–".into()
    } else if t < 0.0 {
        format!("−{}", format_seconds(-t))
    } else {
        format!("+{}", format_seconds(t))
    }
}
