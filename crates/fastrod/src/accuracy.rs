//! `fastrod bench accuracy`: how good each estimator is against ground truth, over a range
//! of marker noise levels.
//!
//! For a model and held-out ground truth (a simulated strain dataset, or a recording with
//! its `true_*` arrays), each noise level `σ` (a fraction of L for positions, the same
//! number in rad for orientations, as the reference publication's 0.02 L / 0.02 rad) gets
//! `seeds` noisy marker recordings of every run; each estimator reconstructs them (the
//! temporal ones run by run, as streams restart between runs), and the errors against the
//! truth are averaged over all frames: the mean centreline error (the mean over nodes of
//! `|x_j − x̂_j|`), the tip error, and the RMS strain error per group (`κ` in 1/m, `ν`
//! dimensionless, over all three components of each, so that models that hold a strain
//! fixed are compared on the same footing).
//!
//! The MAP estimators are told the noise of each level (that is the point of stating it);
//! at level 0 they are told a floor ([`AccuracyOptions::stated_floor`]), since a likelihood
//! needs a spread.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use fastrod_core::MarkerNoise;
use fastrod_io::plot::{Figure, LineChart, Panel, PlotError, Series};
use fastrod_io::{MarkerRecording, StrainDataset};
use fastrod_learn::Model;
use fastrod_sim::{Protocol, RunOptions, SimulationSetup, simulate_protocol};
use fastrod_solve::{
    FilterOptions, LmOptions, ReconstructOptions, ReconstructorOptions, RecordingOptions,
    SolveError, SolverKind, Temporal,
};
use rayon::prelude::*;

use crate::reconstruct_with_model;

/// An estimator compared by the accuracy bench.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Estimator {
    /// The network alone.
    Nn,
    /// The network refined on the plain `J` (the default refinement).
    NnLm,
    /// The network refined to the MAP estimate (stated noise, coefficient prior).
    Map,
    /// The MAP refinement inside the causal Kalman filter.
    Filter,
    /// The filter and the Rauch–Tung–Striebel smoother.
    Smoother,
}

impl Estimator {
    /// All five, in the table's order.
    pub const ALL: [Estimator; 5] = [
        Estimator::Nn,
        Estimator::NnLm,
        Estimator::Map,
        Estimator::Filter,
        Estimator::Smoother,
    ];

    /// `nn`, `nn+lm`, `map`, `filter`, `smoother`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Nn => "nn",
            Estimator::NnLm => "nn+lm",
            Estimator::Map => "map",
            Estimator::Filter => "filter",
            Estimator::Smoother => "smoother",
        }
    }

    /// Parses a [`name`](Self::name) (`nn+map` for `map`).
    ///
    /// # Errors
    /// A message listing the names.
    pub fn parse(s: &str) -> Result<Estimator, String> {
        match s {
            "nn+map" => Ok(Estimator::Map),
            _ => Estimator::ALL
                .into_iter()
                .find(|e| e.name() == s)
                .ok_or_else(|| {
                    format!("unknown estimator `{s}`: use nn, nn+lm, map, filter or smoother")
                }),
        }
    }

    fn solver(self) -> SolverKind {
        match self {
            Estimator::Nn => SolverKind::Nn,
            Estimator::NnLm => SolverKind::NnLm,
            _ => SolverKind::NnMap,
        }
    }

    fn temporal(self) -> Temporal {
        match self {
            Estimator::Filter => Temporal::Filter,
            Estimator::Smoother => Temporal::Smoother,
            _ => Temporal::None,
        }
    }
}

/// Settings of [`bench_accuracy`].
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyOptions {
    /// Noise levels `σ`: positions `σ·L` per coordinate, orientations `σ` rad per
    /// rotation-vector component. (default: `0, 0.001, 0.0025, 0.005, 0.01, 0.02`)
    pub noise_levels: Vec<f64>,
    /// The estimators. (default: all five)
    pub estimators: Vec<Estimator>,
    /// Noisy recordings per level (different draws). (default: `3`)
    pub seeds: usize,
    /// The first seed. (default: `0`)
    pub seed: u64,
    /// The stated noise of the MAP estimators at level 0 (as a level). (default: `0.0005`)
    pub stated_floor: f64,
    /// The refinement's iteration settings (`nn+lm` and the MAP refinement). (default:
    /// [`LmOptions::refinement`])
    pub refine: LmOptions,
    /// The filter's settings. (default: [`FilterOptions::default`])
    pub filter: FilterOptions,
}

impl Default for AccuracyOptions {
    fn default() -> Self {
        AccuracyOptions {
            noise_levels: vec![0.0, 0.001, 0.0025, 0.005, 0.01, 0.02],
            estimators: Estimator::ALL.to_vec(),
            seeds: 3,
            seed: 0,
            stated_floor: 0.0005,
            refine: LmOptions::refinement(),
            filter: FilterOptions::default(),
        }
    }
}

/// One estimator at one noise level, averaged over every frame of every run and seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccuracyRow {
    /// The estimator.
    pub estimator: Estimator,
    /// The noise level `σ`.
    pub noise: f64,
    /// Frames averaged.
    pub frames: usize,
    /// Mean centreline error \[m\].
    pub centreline: f64,
    /// Mean tip error \[m\].
    pub tip: f64,
    /// RMS of `κ − κ_true` over all three components [1/m].
    pub kappa_rms: f64,
    /// RMS of `ν − ν_true` over all three components.
    pub nu_rms: f64,
}

/// The accuracy table.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyReport {
    /// The arm's name.
    pub arm: String,
    /// Its length `L` \[m\].
    pub length: f64,
    /// What the truth was (runs, frames).
    pub truth: String,
    /// The model's basis: free components and functions per component.
    pub basis: String,
    /// One row per estimator and level, level by level.
    pub rows: Vec<AccuracyRow>,
}

/// Why the accuracy bench stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AccuracyError {
    /// A setting is out of range.
    #[error("accuracy bench: {0}")]
    Option(String),
    /// The held-out schedule could not be simulated.
    #[error("simulating the held-out schedules: {0}")]
    Simulation(String),
    /// An estimator failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// A file could not be written.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file could not be written.
    #[error("cannot write `{path}`: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the file system said.
        source: std::io::Error,
    },
}

/// The held-out BR2 schedules of the accuracy bench: six 4-s runs of smooth, overlapping
/// and oscillating pressures, none of them in the training protocol's ramp-and-hold runs
/// (bend ≤ 30 psi, one twisting chamber at a time ≤ 25 psi, as the protocol's range).
#[must_use]
pub fn heldout_br2_protocol() -> Protocol {
    let toml = include_str!("accuracy_heldout_br2.toml");
    Protocol::from_toml_str(toml, "accuracy_heldout_br2.toml", "held-out BR2", None)
        .expect("the built-in held-out schedules parse")
}

/// Simulates the built-in held-out BR2 schedules on the arm of `model` (its rod; BR2's
/// chambers) at `fps` frames per second.
///
/// # Errors
/// [`AccuracyError::Simulation`] when the model's arm is not BR2's rod or a run fails.
pub fn simulate_heldout_br2(model: &Model, fps: f64) -> Result<StrainDataset, AccuracyError> {
    let setup = SimulationSetup::preset("br2").expect("the br2 setup is built in");
    if let Some(d) = setup.arm.difference(model.arm()) {
        return Err(AccuracyError::Simulation(format!(
            "the built-in held-out schedules are for the BR2 arm, and the model's arm differs ({d}); give a held-out dataset or recording of its arm"
        )));
    }
    let options = RunOptions {
        fps,
        ..RunOptions::default()
    };
    let mut outcome = simulate_protocol(&setup, &heldout_br2_protocol(), &options, None)
        .map_err(|e| AccuracyError::Simulation(e.to_string()))?;
    if !outcome.failures.is_empty() {
        return Err(AccuracyError::Simulation(
            outcome.failures.remove(0).error.to_string(),
        ));
    }
    Ok(crate::dataset_of_protocol(&setup.arm, &outcome))
}

/// The runs of a dataset, each as its own dataset (frames of one `run`, in order).
fn split_runs(data: &StrainDataset) -> Vec<StrainDataset> {
    let mut out: Vec<StrainDataset> = Vec::new();
    let mut last = None;
    for f in &data.frames {
        if last != Some(f.run) {
            out.push(StrainDataset::new(data.arm.clone()));
            last = Some(f.run);
        }
        out.last_mut().expect("pushed").frames.push(f.clone());
    }
    out
}

/// Sums of the errors of one reconstruction.
#[derive(Clone, Copy, Debug, Default)]
struct Sums {
    frames: usize,
    centreline: f64,
    tip: f64,
    kappa2: f64,
    kappa_n: usize,
    nu2: f64,
    nu_n: usize,
}

impl Sums {
    fn add(&mut self, o: &Sums) {
        self.frames += o.frames;
        self.centreline += o.centreline;
        self.tip += o.tip;
        self.kappa2 += o.kappa2;
        self.kappa_n += o.kappa_n;
        self.nu2 += o.nu2;
        self.nu_n += o.nu_n;
    }
}

/// Runs the accuracy bench of `model` on the held-out `truth` (see the
/// [module documentation](self)).
///
/// # Errors
/// [`AccuracyError::Option`] for bad settings, [`AccuracyError::Solve`] when an estimator
/// refuses the model (e.g. a model without the prior the MAP refinement needs).
pub fn bench_accuracy(
    model: &Model,
    truth: &StrainDataset,
    opts: &AccuracyOptions,
) -> Result<AccuracyReport, AccuracyError> {
    if opts.noise_levels.is_empty()
        || opts
            .noise_levels
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(AccuracyError::Option(format!(
            "noise levels {:?} must be finite and ≥ 0 (fractions of L)",
            opts.noise_levels
        )));
    }
    if !(opts.stated_floor.is_finite() && opts.stated_floor > 0.0) {
        return Err(AccuracyError::Option(format!(
            "the stated noise floor {} must be positive",
            opts.stated_floor
        )));
    }
    if opts.seeds == 0 || opts.estimators.is_empty() || truth.frames.is_empty() {
        return Err(AccuracyError::Option(
            "needs at least one seed, one estimator and one frame of truth".into(),
        ));
    }
    let runs = split_runs(truth);
    let arm = model.arm();
    // every (level, seed, run), in parallel; the estimators in order inside each
    let nruns = runs.len();
    let tasks: Vec<(usize, u64, usize)> = (0..opts.noise_levels.len())
        .flat_map(|l| (0..opts.seeds as u64).flat_map(move |s| (0..nruns).map(move |r| (l, s, r))))
        .collect();
    let results: Vec<Result<Vec<Sums>, AccuracyError>> = tasks
        .par_iter()
        .map(|&(l, s, r)| {
            let level = opts.noise_levels[l];
            let noise = MarkerNoise {
                position: level,
                angle: level,
            };
            let stated = level.max(opts.stated_floor);
            let seed = opts
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add(s * 7919 + r as u64 * 104_729 + l as u64 * 15_485_863);
            let recording = MarkerRecording::from_dataset(&runs[r], &noise, seed);
            opts.estimators
                .iter()
                .map(|e| {
                    let frame = ReconstructorOptions::new(e.solver())
                        .with_refine(opts.refine)
                        .with_noise(Some(MarkerNoise {
                            position: stated,
                            angle: stated,
                        }))
                        .with_temporal(e.temporal())
                        .with_filter(opts.filter.clone());
                    let options = ReconstructOptions {
                        frame,
                        // each estimator as it is: `map` frame by frame
                        recording: RecordingOptions {
                            chunk: 0,
                            parallel: false,
                            smooth_beyond_prior: false,
                        },
                    };
                    let out = reconstruct_with_model(model, &recording, &options)?;
                    Ok(errors(&out.reconstruction, &runs[r]))
                })
                .collect()
        })
        .collect();
    let ne = opts.estimators.len();
    let mut sums = vec![vec![Sums::default(); ne]; opts.noise_levels.len()];
    for (&(l, _, _), res) in tasks.iter().zip(results) {
        for (e, s) in res?.iter().enumerate() {
            sums[l][e].add(s);
        }
    }
    let mut rows = Vec::new();
    for (l, level) in opts.noise_levels.iter().enumerate() {
        for (e, est) in opts.estimators.iter().enumerate() {
            let s = &sums[l][e];
            rows.push(AccuracyRow {
                estimator: *est,
                noise: *level,
                frames: s.frames,
                centreline: s.centreline / s.frames as f64,
                tip: s.tip / s.frames as f64,
                kappa_rms: (s.kappa2 / s.kappa_n as f64).sqrt(),
                nu_rms: (s.nu2 / s.nu_n as f64).sqrt(),
            });
        }
    }
    let basis = model
        .basis()
        .components()
        .iter()
        .map(|c| format!("{} {}", c.component, c.functions.len()))
        .collect::<Vec<_>>()
        .join(", ");
    Ok(AccuracyReport {
        arm: arm.name().to_string(),
        length: arm.length(),
        truth: format!(
            "{} runs, {} frames, {} noisy draw(s) per level",
            runs.len(),
            truth.frames.len(),
            opts.seeds
        ),
        basis,
        rows,
    })
}

/// The error sums of a reconstruction against its run's truth (frames flagged by the
/// estimator count as the rest posture: an estimator that gives up is not excused).
fn errors(rec: &fastrod_io::Reconstruction, truth: &StrainDataset) -> Sums {
    let mut s = Sums::default();
    let n = truth.arm.elements();
    for (f, t) in rec.frames.iter().zip(&truth.frames) {
        let x = &f.posture.position;
        let xt = &t.posture.position;
        let d: f64 = x.iter().zip(xt).map(|(a, b)| (*a - *b).norm()).sum();
        s.centreline += d / x.len() as f64;
        s.tip += (f.posture.tip() - t.posture.tip()).norm();
        s.frames += 1;
        for i in 0..n - 1 {
            s.kappa2 += (f.strain.kappa[i] - t.strain.kappa[i]).norm_squared();
        }
        s.kappa_n += 3 * (n - 1);
        for k in 0..n {
            s.nu2 += (f.strain.nu[k] - t.strain.nu[k]).norm_squared();
        }
        s.nu_n += 3 * n;
    }
    s
}

impl AccuracyReport {
    fn pct(&self, v: f64) -> f64 {
        100.0 * v / self.length
    }

    /// The rows of one estimator, by level.
    fn of(&self, e: Estimator) -> impl Iterator<Item = &AccuracyRow> {
        self.rows.iter().filter(move |r| r.estimator == e)
    }

    /// The table: one row per noise level, per estimator its mean centreline error, tip
    /// error (% of L) and strain errors.
    #[must_use]
    pub fn table(&self) -> String {
        let mut s = format!(
            "accuracy on `{}` (L = {} m; basis {}): {}\nmean centreline error / mean tip error [% of L]; RMS strain error κ [1/m], ν [-]\n",
            self.arm, self.length, self.basis, self.truth
        );
        let estimators: Vec<Estimator> = {
            let mut v: Vec<Estimator> = Vec::new();
            for r in &self.rows {
                if !v.contains(&r.estimator) {
                    v.push(r.estimator);
                }
            }
            v
        };
        let _ = write!(s, "{:>9}", "noise");
        for e in &estimators {
            let _ = write!(s, " | {:^31}", e.name());
        }
        s.push('\n');
        let _ = write!(s, "{:>9}", "[% L]");
        for _ in &estimators {
            let _ = write!(s, " | {:>6} {:>6} {:>7} {:>9}", "centre", "tip", "κ", "ν");
        }
        s.push('\n');
        let mut levels: Vec<f64> = Vec::new();
        for r in &self.rows {
            if !levels.contains(&r.noise) {
                levels.push(r.noise);
            }
        }
        for level in levels {
            let _ = write!(s, "{:>9.3}", 100.0 * level);
            for e in &estimators {
                let r = self
                    .rows
                    .iter()
                    .find(|r| r.estimator == *e && r.noise == level)
                    .expect("a row per estimator and level");
                let _ = write!(
                    s,
                    " | {:>6.3} {:>6.3} {:>7.4} {:>9.3e}",
                    self.pct(r.centreline),
                    self.pct(r.tip),
                    r.kappa_rms,
                    r.nu_rms
                );
            }
            s.push('\n');
        }
        s
    }

    /// The rows as CSV: `estimator,noise,frames,centreline_m,centreline_pct_l,tip_m,tip_pct_l,kappa_rms,nu_rms`.
    #[must_use]
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "estimator,noise,frames,centreline_m,centreline_pct_l,tip_m,tip_pct_l,kappa_rms,nu_rms\n",
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{},{},{},{:e},{},{:e},{},{:e},{:e}",
                r.estimator.name(),
                r.noise,
                r.frames,
                r.centreline,
                self.pct(r.centreline),
                r.tip,
                self.pct(r.tip),
                r.kappa_rms,
                r.nu_rms
            );
        }
        s
    }

    /// Writes [`csv`](Self::csv) to `path` (atomically).
    ///
    /// # Errors
    /// [`AccuracyError::Io`].
    pub fn write_csv(&self, path: &Path) -> Result<(), AccuracyError> {
        fastrod_io::atomic::write_bytes(path, self.csv().as_bytes()).map_err(|e| {
            AccuracyError::Io {
                path: path.display().to_string(),
                source: e.into_io(),
            }
        })
    }

    /// The figure: mean centreline error and tip error against the noise level, one line
    /// per estimator (both in % of L).
    #[must_use]
    pub fn figure(&self) -> Figure {
        let mut estimators: Vec<Estimator> = Vec::new();
        for r in &self.rows {
            if !estimators.contains(&r.estimator) {
                estimators.push(r.estimator);
            }
        }
        let chart = |title: &str, value: &dyn Fn(&AccuracyRow) -> f64| LineChart {
            title: format!("{title} ({})", self.arm),
            x_label: "marker noise σ [% of L; angle σ in rad alike]".into(),
            y_label: format!("{title} [% of L]"),
            log_y: true,
            series: estimators
                .iter()
                .map(|e| {
                    Series::line(
                        e.name(),
                        self.of(*e).map(|r| (100.0 * r.noise, value(r))).collect(),
                    )
                })
                .collect(),
        };
        let centre = chart("mean centreline error", &|r| self.pct(r.centreline));
        let tip = chart("mean tip error", &|r| self.pct(r.tip));
        Figure {
            panels: vec![Panel::Lines(centre), Panel::Lines(tip)],
            columns: 2,
            panel_size: (640, 480),
        }
    }

    /// Writes the figure as `<stem>.png` and `<stem>.svg`.
    ///
    /// # Errors
    /// [`AccuracyError::Plot`].
    pub fn write_figure(&self, stem: &Path) -> Result<[PathBuf; 2], AccuracyError> {
        Ok(self.figure().save(stem)?)
    }
}
