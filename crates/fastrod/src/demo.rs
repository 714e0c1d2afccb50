//! The whole pipeline on the built-in BR2 arm, from nothing: simulate the BR2 protocol,
//! reduce it to a strain basis, sample a training set, train the network on the physics,
//! then reconstruct a held-out simulated trajectory (a pressure schedule that is not in
//! the training data) from noisy markers, and write every file, a report and the figures
//! into one folder.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use fastrod_core::{Arm, MarkerNoise};
use fastrod_io::MarkerRecording;
use fastrod_learn::{BasisOptions, LrSchedule, SampleOptions, StrainBasis, TrainOptions};
use fastrod_sim::{Protocol, RunOptions, Schedule, SimulationSetup, simulate_protocol};
use thiserror::Error;

use fastrod_solve::{
    BenchOptions, BenchReport, ReconstructOptions, ReconstructionOutput, RecordingOptions,
    SolverKind, Temporal, bench_reconstruct, format_seconds,
};

use crate::{figures, model_inputs, reconstruct_with_model};

/// Why the demo stopped.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DemoError {
    /// An option is out of range.
    #[error("demo option `{option}` {problem}")]
    Option {
        /// The option.
        option: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The output folder cannot be made.
    #[error("cannot create the output folder `{path}`: {source}")]
    Folder {
        /// The folder.
        path: String,
        /// The error of the file system.
        source: std::io::Error,
    },
    /// The arm could not be set up.
    #[error(transparent)]
    Arm(#[from] fastrod_core::ArmError),
    /// Simulation failed.
    #[error("simulation: {0}")]
    Setup(#[from] fastrod_sim::SetupError),
    /// A simulated run failed.
    #[error("simulation: {0}")]
    Run(#[from] fastrod_sim::SimError),
    /// Reduction, sampling, training or the model file failed.
    #[error(transparent)]
    Learn(#[from] fastrod_learn::LearnError),
    /// Reconstruction failed.
    #[error(transparent)]
    Reconstruct(#[from] fastrod_solve::SolveError),
    /// A file could not be written.
    #[error(transparent)]
    Io(#[from] fastrod_io::IoError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] fastrod_io::plot::PlotError),
    /// The 3-D view could not be written.
    #[error(transparent)]
    View(#[from] fastrod_view::ViewError),
    /// The live demo's loop failed.
    #[error("live: {0}")]
    Live(String),
    /// The report could not be written.
    #[error("cannot write `{path}`: {source}")]
    Report {
        /// The file.
        path: String,
        /// The error of the file system.
        source: std::io::Error,
    },
}

/// Options of [`run`]; the defaults are `fastrod demo` with no arguments.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoOptions {
    /// Output folder. (default: `fastrod-demo`)
    pub out: PathBuf,
    /// Simulate every second run of the BR2 protocol (23 runs, 80 simulated s) instead of
    /// all 46 (160 simulated s, about half a minute on 2 cores). (default: `false`)
    pub short_protocol: bool,
    /// Use only this many runs of the protocol, spread over it (for quick checks).
    /// (default: all of the chosen protocol)
    pub runs: Option<usize>,
    /// Elements of the arm (the BR2 arm has 100; fewer make a quick check).
    /// (default: `100`)
    pub elements: usize,
    /// Training samples. (default: `100_000`, as the reference publication)
    pub samples: usize,
    /// Training epochs. (default: `100`)
    pub epochs: usize,
    /// Networks trained in parallel; the best by validation loss is kept. (default: `2`)
    pub seeds: usize,
    /// Adam's (peak) learning rate. (default: `5e-3`, with the cosine schedule: measured on
    /// the demo's training set, it ends within 4 % of the noise floor where the reference
    /// publication's constant 1e-3 ends 19 % above it in the same 100 epochs)
    pub learning_rate: f64,
    /// The learning-rate schedule. (default: [`LrSchedule::Cosine`])
    pub lr_schedule: LrSchedule,
    /// Duration of the held-out trajectory \[s\]. (default: `3`)
    pub heldout_duration: f64,
    /// Marker noise of the training set and of the held-out recording.
    /// (default: [`MarkerNoise::REFERENCE`], 0.02·L and 0.02 rad)
    pub noise: MarkerNoise,
    /// Seed of sampling, training and the recording's noise. (default: `0`)
    pub seed: u64,
    /// Compare the solvers (nn, nn+lm, lm, lm-full, fb) on the held-out recording.
    /// (default: `true`)
    pub bench: bool,
    /// The reference publication's basis (bend and twist, 3 functions each) instead of the
    /// arm's recommended one, `fastrod reduce`'s default (BR2: bend, twist and the stretch
    /// ν3, the sizes chosen from the dataset; measured more accurate, docs/estimation.md).
    /// (default: `false`)
    pub publication_basis: bool,
    /// Show progress bars. (default: `true`)
    pub progress: bool,
    /// Then the live path as the publication's Testbed II (`--live`): the BR2 inference
    /// motion replayed into the live loop, the Fig. 5 figures. (default: `None`)
    pub live: Option<crate::live_demo::LiveDemoOptions>,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            out: PathBuf::from("fastrod-demo"),
            short_protocol: false,
            runs: None,
            elements: 100,
            samples: 100_000,
            epochs: 100,
            seeds: 2,
            learning_rate: 5e-3,
            lr_schedule: LrSchedule::Cosine,
            heldout_duration: 3.0,
            noise: MarkerNoise::REFERENCE,
            seed: 0,
            bench: true,
            publication_basis: false,
            progress: true,
            live: None,
        }
    }
}

/// What the terms of `report.txt` mean (appended to it).
pub const GLOSSARY: &str = "
terms:
  L            the arm's rest length (BR2: 0.288 m); errors are also given in % of L
  J            the reconstruction objective J = U + η/2·Φ (docs/conventions.md §4)
  U            the elastic energy of the strains' departure from the rest strains, ½∫(ε−ε°)ᵀK(ε−ε°)ds
  Φ            the marker mismatch Σ_m |x(s_m)−x_m|²/L² + ‖R(s_m)−R_m‖²_F/8 over the seen markers
  η            the weight of the mismatch (1e4 by default)
  N_m          the number of markers seen in a frame
  J/(η·N_m)    the normalised loss: comparable across arms and marker counts
  e = Φ/N_m    the marker error per frame
  noise floor  the mean normalised loss of the validation samples at their true coefficients
               (against their noisy markers): what a perfect network would score; ratio = loss / floor
  centreline error  mean distance of the reconstructed nodes from the true ones, per frame
  tip          distance of the reconstructed tip from the true tip
  κ RMS        root-mean-square error of the curvatures κ₁ κ₂ κ₃ over the grid [1/m]
  nn           the network alone; nn+lm the network refined by 1–3 Levenberg–Marquardt steps;
  nn+map       the network refined by the MAP estimator (markers weighed by their stated noise,
               the basis' Gaussian coefficient prior; the default, docs/estimation.md);
  filter       nn+map tracking across frames: a causal Kalman filter in coefficient space;
  smoother     the filter, then a Rauch–Tung–Striebel pass over the whole recording;
  lm           Levenberg–Marquardt in the basis; lm-full on the full strain field;
  fb           the forward–backward gradient baseline of the prior work (Kim et al., ICRA 2022)
  per frame    wall time of one frame on one core (median over the frames)
  iterations   solver steps per frame (0 for nn)
";

/// What the demo measured (also written to `report.txt`).
#[derive(Clone, Debug)]
pub struct DemoReport {
    /// The report text.
    pub text: String,
    /// Frames of the simulated dataset.
    pub dataset_frames: usize,
    /// Simulation runs.
    pub dataset_runs: usize,
    /// Best validation loss `J/(η·N_m)` of the kept network.
    pub validation_loss: f64,
    /// The same loss at the true coefficients of the validation samples.
    pub noise_floor: f64,
    /// Mean over frames of the mean centreline error of the held-out reconstruction by
    /// the default solver (`nn+map`) \[m\].
    pub mean_centreline_error: f64,
    /// Mean over frames of the tip error \[m\].
    pub mean_tip_error: f64,
    /// Median time per reconstructed frame of `nn+map` \[s\].
    pub median_latency: f64,
    /// The solver comparison, when it ran.
    pub bench: Option<BenchReport>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The live demo, when it ran.
    pub live: Option<crate::live_demo::LiveDemoReport>,
}

/// The held-out schedule: smooth, overlapping bending and counter-clockwise twisting with a
/// partial release — unlike the ramp-and-hold runs of the training protocol.
fn heldout_schedule() -> Schedule {
    Schedule::from_keyframes(&[
        (
            "bend",
            vec![(0.0, 0.0), (1.2, 24.0), (2.0, 24.0), (3.0, 8.0)],
        ),
        ("twist_cw", vec![(0.0, 0.0)]),
        (
            "twist_ccw",
            vec![(0.0, 0.0), (0.5, 0.0), (1.8, 18.0), (3.0, 18.0)],
        ),
    ])
}

/// The BR2 setup with `elements` elements.
fn br2_setup(elements: usize) -> Result<SimulationSetup, DemoError> {
    let preset = SimulationSetup::preset("br2").expect("the br2 setup is built in");
    if elements == preset.arm.elements() {
        return Ok(preset);
    }
    let mut spec = preset.arm.spec().clone();
    spec.elements = elements;
    let arm = Arm::from_spec(spec)?;
    Ok(SimulationSetup::new(arm, preset.spec)?)
}

/// Runs the demo (see the [module documentation](self)).
///
/// # Errors
/// [`DemoError`] from the stage that failed.
pub fn run(opts: &DemoOptions) -> Result<DemoReport, DemoError> {
    if opts.samples < 100 {
        return Err(DemoError::Option {
            option: "samples",
            problem: format!("= {} is too few; use at least 100", opts.samples),
        });
    }
    if opts.epochs == 0 || opts.seeds == 0 {
        return Err(DemoError::Option {
            option: "epochs/seeds",
            problem: "must be at least 1".into(),
        });
    }
    if !(opts.heldout_duration.is_finite() && opts.heldout_duration > 0.0) {
        return Err(DemoError::Option {
            option: "heldout-duration",
            problem: "must be a positive number of seconds".into(),
        });
    }
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|source| DemoError::Folder {
        path: out.display().to_string(),
        source,
    })?;
    let mut files = Vec::new();
    let mut text = String::new();
    let say = |text: &mut String, line: String| {
        if opts.progress {
            eprintln!("{line}");
        }
        text.push_str(&line);
        text.push('\n');
    };
    let started = Instant::now();
    say(
        &mut text,
        format!("fastrod demo: the BR2 arm end to end → {}", out.display()),
    );

    // 1. simulate
    let setup = br2_setup(opts.elements)?;
    let mut protocol = Protocol::named("br2", 1.0)?;
    if opts.short_protocol {
        protocol.runs = protocol.runs.into_iter().step_by(2).collect();
    }
    if let Some(k) = opts.runs {
        let k = k.clamp(1, protocol.runs.len());
        let step = protocol.runs.len() as f64 / k as f64;
        protocol.runs = (0..k)
            .map(|i| protocol.runs[(i as f64 * step) as usize].clone())
            .collect();
    }
    let run_opts = RunOptions::default();
    let t = Instant::now();
    let bar = crate::progress::steps_bar(
        opts.progress,
        protocol
            .runs
            .iter()
            .map(|r| run_opts.steps(r.duration))
            .sum(),
    );
    let progress = |e: fastrod_sim::ProgressEvent| {
        if let fastrod_sim::ProgressEvent::Steps(s) = e {
            bar.inc(s);
        }
    };
    let mut outcome = simulate_protocol(&setup, &protocol, &run_opts, Some(&progress))?;
    bar.finish_and_clear();
    if !outcome.failures.is_empty() {
        return Err(DemoError::Run(outcome.failures.remove(0).error));
    }
    let dataset = crate::dataset_of_protocol(&setup.arm, &outcome);
    let sim_wall = t.elapsed().as_secs_f64();
    let path = out.join("dataset.npz");
    dataset.write_npz(&path)?;
    files.push(path);
    say(
        &mut text,
        format!(
            "simulate   {} runs ({}), {} frames, {:.0} simulated s in {sim_wall:.1} s ({:.0} steps/s)",
            outcome.runs.len(),
            if opts.short_protocol {
                "every second run of the BR2 protocol"
            } else {
                "the published BR2 protocol"
            },
            dataset.len(),
            outcome.simulated_seconds(),
            outcome.steps() as f64 / sim_wall
        ),
    );

    // 2. reduce
    let t = Instant::now();
    let basis_options = if opts.publication_basis {
        BasisOptions::for_arm(&setup.arm)
    } else {
        BasisOptions::recommended(&setup.arm)
    };
    let basis = StrainBasis::fit_dataset(&dataset, &basis_options)?;
    let path = out.join("basis.npz");
    basis.write_npz(&path)?;
    files.push(path);
    say(
        &mut text,
        format!(
            "reduce     {} coefficients in {:.2} s",
            basis.parameters(),
            t.elapsed().as_secs_f64()
        ),
    );
    for line in basis.variance_table().lines() {
        say(&mut text, format!("           {line}"));
    }

    // 3. sample
    let t = Instant::now();
    let bar = crate::progress::LearnBar::new(opts.progress);
    let set = fastrod_learn::sample_with_progress(
        &basis,
        &SampleOptions {
            count: opts.samples,
            seed: opts.seed,
            noise: opts.noise,
            ..SampleOptions::default()
        },
        Some(&|e| bar.event(e)),
    )?;
    let path = out.join("training.npz");
    set.write_npz(&path)?;
    files.push(path);
    say(
        &mut text,
        format!(
            "sample     {} samples (noise {} L, {} rad) in {:.2} s",
            set.len(),
            opts.noise.position,
            opts.noise.angle,
            t.elapsed().as_secs_f64()
        ),
    );

    // 4. train
    let t = Instant::now();
    let trained = fastrod_learn::train_with_progress(
        &set,
        &TrainOptions {
            epochs: opts.epochs,
            seeds: opts.seeds,
            seed: opts.seed,
            learning_rate: opts.learning_rate,
            lr_schedule: opts.lr_schedule,
            ..TrainOptions::default()
        },
        Some(&|e| bar.event(e)),
    )?;
    let train_wall = t.elapsed().as_secs_f64();
    let model = trained.model.clone();
    let path = out.join("model.fastrod");
    model.save(&path)?;
    files.push(path);
    files.extend(figures::training_losses(&trained, &out.join("loss"))?);
    let h = trained.history();
    say(
        &mut text,
        format!(
            "train      {} network(s) × {} epochs (Adam, lr {:e}, {} schedule) in {train_wall:.1} s; best validation J/(η·N_m) = {:.4e} at epoch {} (noise floor {:.4e}, ratio {:.3})",
            opts.seeds,
            opts.epochs,
            opts.learning_rate,
            opts.lr_schedule,
            h.best_validation_loss(),
            h.best_epoch,
            trained.noise_floor,
            h.best_validation_loss() / trained.noise_floor
        ),
    );

    // 5. the held-out trajectory, its noisy markers, and its reconstruction
    let heldout = Protocol::single(
        "held-out: smooth bend + ccw twist with release",
        heldout_schedule(),
        opts.heldout_duration,
    );
    let mut sim = simulate_protocol(&setup, &heldout, &run_opts, None)?;
    if !sim.failures.is_empty() {
        return Err(DemoError::Run(sim.failures.remove(0).error));
    }
    let heldout_data = crate::dataset_of_protocol(&setup.arm, &sim);
    let recording = MarkerRecording::from_dataset(
        &heldout_data,
        &opts.noise,
        opts.seed.wrapping_add(1_000_003),
    );
    let path = out.join("heldout_recording.npz");
    recording.write_npz(&path)?;
    files.push(path);
    let truth = recording
        .truth
        .clone()
        .expect("a simulated recording carries ground truth");

    let l = setup.arm.length();
    say(
        &mut text,
        format!(
            "held-out   {} frames of a schedule not in the training data, noisy markers",
            recording.len()
        ),
    );
    // the estimators of docs/estimation.md; the default solver (nn+map, the model stores its
    // coefficient prior) is the reconstruction the demo writes and plots
    let mut main: Option<ReconstructionOutput> = None;
    for (label, solver, temporal) in [
        ("nn", SolverKind::Nn, Temporal::None),
        ("nn+lm", SolverKind::NnLm, Temporal::None),
        ("filter", SolverKind::NnMap, Temporal::Filter),
        ("smoother", SolverKind::NnMap, Temporal::Smoother),
        // last: the default, the one written
        ("nn+map", SolverKind::NnMap, Temporal::None),
    ] {
        // one thread, frames in order: the latencies of a live loop
        let mut opts = ReconstructOptions {
            recording: RecordingOptions {
                parallel: false,
                ..RecordingOptions::default()
            },
            ..ReconstructOptions::new(solver)
        };
        opts.frame = opts.frame.with_temporal(temporal);
        let out = reconstruct_with_model(&model, &recording, &opts)?;
        let s = &out.summary;
        let truth_errors = s.truth.as_ref().expect("the recording has ground truth");
        say(
            &mut text,
            format!(
                "  {:<8} centreline error mean {:.2} mm ({:.2} % of L), tip {:.2} mm ({:.2} % of L), κ RMS {:.3} 1/m; J/(η·N_m) median {:.3e}; {} per frame (median), {:.1} iterations",
                label,
                truth_errors.centreline.mean * 1e3,
                100.0 * truth_errors.centreline.mean / l,
                truth_errors.tip.mean * 1e3,
                100.0 * truth_errors.tip.mean / l,
                truth_errors.kappa_rms,
                s.normalized_loss.median,
                format_seconds(s.latency.median),
                s.iterations.mean
            ),
        );
        main = Some(out);
    }
    let main = main.expect("nn+map ran");
    let rec = main.reconstruction;
    let path = out.join("reconstruction.npz");
    rec.write_npz(&path)?;
    files.push(path);

    // the comparison of the solvers on the same recording (FB on a few frames: it is slow)
    let bench = if opts.bench {
        let b = bench_reconstruct(
            &model_inputs(model.clone()),
            &recording,
            &crate::bench_with_model_statistics(
                &model,
                BenchOptions {
                    fb_cold_frames: 3,
                    fb_warm_frames: 5,
                    ..BenchOptions::default()
                },
            )?,
        )?;
        let path = out.join("bench.csv");
        crate::tables::write_bench_csv(&b, &path)?;
        files.push(path);
        files.extend(figures::write_bench_figure(&b, &out.join("bench"))?);
        for line in b.table().lines() {
            say(&mut text, format!("  {line}"));
        }
        Some(b)
    } else {
        None
    };

    // 6. figures
    let n = rec.frames.len();
    let instants = [n / 6, n / 2, n - 1];
    files.extend(figures::strain_profiles(
        &out.join("strains"),
        &rec,
        &truth,
        &instants,
    )?);
    files.extend(figures::tip_trajectory(&out.join("tip"), &rec, &truth)?);
    files.extend(figures::error_over_time(&out.join("error"), &rec, &truth)?);
    let view = fastrod_view::write_reconstruction_view(
        &out.join("view.html"),
        "BR2 demo: held-out trajectory, nn+map reconstruction",
        ("heldout_recording.npz", &recording),
        ("reconstruction.npz", &rec),
    )?;
    say(
        &mut text,
        format!(
            "view       {} ({:.2} MB; open it in a browser)",
            view.path.display(),
            view.bytes as f64 / 1e6
        ),
    );
    files.push(view.path);
    // 7. the live path (Testbed II), on request
    let live = match &opts.live {
        Some(lo) => {
            let r = crate::live_demo::run(out, &setup, &model, &opts.noise, opts.seed, lo)?;
            for line in &r.lines {
                say(&mut text, line.clone());
            }
            files.extend(r.files.iter().cloned());
            Some(r)
        }
        None => None,
    };
    say(
        &mut text,
        format!("total      {:.1} s", started.elapsed().as_secs_f64()),
    );

    let path = out.join("report.txt");
    let mut body = text.clone();
    body.push_str(GLOSSARY);
    let _ = writeln!(body, "\nfiles:");
    for f in &files {
        let _ = writeln!(body, "  {}", f.display());
    }
    fastrod_io::atomic::write_bytes(&path, body.as_bytes()).map_err(|e| DemoError::Report {
        path: path.display().to_string(),
        source: e.into_io(),
    })?;
    files.push(path);
    let truth_errors = main.summary.truth.expect("the recording has ground truth");
    Ok(DemoReport {
        text,
        dataset_frames: dataset.len(),
        dataset_runs: outcome.runs.len(),
        validation_loss: h.best_validation_loss(),
        noise_floor: trained.noise_floor,
        mean_centreline_error: truth_errors.centreline.mean,
        mean_tip_error: truth_errors.tip.mean,
        median_latency: main.summary.latency.median,
        bench,
        files,
        live,
    })
}

/// Where [`run`] writes with default options.
#[must_use]
pub fn default_folder() -> &'static Path {
    Path::new("fastrod-demo")
}
