//! The reference publication's Testbed I end to end (its Fig. 4): the COOMM octopus arm
//! reaches the 27 targets of the protocol (energy-shaping controller, muscles, water drag),
//! the reaches are reduced to 4 basis functions per strain (all six strains), a training
//! set is sampled, the network trained on the physics, and every reach is reconstructed from
//! noisy markers — the 27 of the training protocol (in-sample, as the publication) and
//! reaches to targets that are not in it (out-of-sample). Per target the report gives the
//! averaged reconstruction error `e_t = Φ/N_m` (docs/conventions.md §4) and the mean centreline
//! error in % of L; `fig4.png`/`.svg` show (a) `e_t` over the workspace, (b) `e_t` over time
//! for the worst target, (c) its posture with the markers and (d) all six strains,
//! estimated against true, at its frames of highest and lowest error and its final frame.

use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;

use fastrod_core::{MarkerNoise, Vec3};
use fastrod_io::plot::{Figure, Line3d, LineChart, Panel, Points3d, Scene3d, Series};
use fastrod_io::{GroundTruth, MarkerRecording, Reconstruction, StrainDataset};
use fastrod_learn::{BasisOptions, LrSchedule, SampleOptions, StrainBasis, TrainOptions};
use fastrod_sim::{ReachOptions, ReachOutcome, ReachSpec, SimulationSetup, simulate_reaches};
use fastrod_solve::{
    BenchOptions, ReconstructOptions, SolverKind, bench_reconstruct, format_seconds,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::demo::DemoError;
use crate::{figures, model_inputs, reconstruct_with_model};

/// Options of [`run`]; the defaults are `fastrod demo --arm octopus`.
#[derive(Clone, Debug, PartialEq)]
pub struct OctopusDemoOptions {
    /// Output folder. (default: `fastrod-demo-octopus`)
    pub out: PathBuf,
    /// Use only this many of the protocol's 27 targets, spread over it (quick checks).
    /// (default: all 27)
    pub targets: Option<usize>,
    /// Out-of-sample reaches: grid targets outside `W` (5, 17, 20: one coordinate at
    /// 0.3 L), then random points of `W`. (default: `6`)
    pub heldout: usize,
    /// Time limit of every reach \[s\]. (default: `15.0001`, COOMM's)
    pub duration: f64,
    /// Training samples. (default: `100_000`)
    pub samples: usize,
    /// Training epochs. (default: `100`)
    pub epochs: usize,
    /// Networks trained in parallel; the best by validation loss is kept. (default: `2`)
    pub seeds: usize,
    /// Adam's peak learning rate. (default: `5e-3`)
    pub learning_rate: f64,
    /// Learning-rate schedule. (default: cosine)
    pub lr_schedule: LrSchedule,
    /// Marker noise of the training set and of the recordings. (default: 0.02 L, 0.02 rad)
    pub noise: MarkerNoise,
    /// Seed. (default: `0`)
    pub seed: u64,
    /// Compare the solvers on the worst target's recording. (default: `true`)
    pub bench: bool,
    /// Show progress. (default: `true`)
    pub progress: bool,
}

impl Default for OctopusDemoOptions {
    fn default() -> Self {
        OctopusDemoOptions {
            out: PathBuf::from("fastrod-demo-octopus"),
            targets: None,
            heldout: 6,
            duration: 15.0001,
            samples: 100_000,
            epochs: 100,
            seeds: 2,
            learning_rate: 5e-3,
            lr_schedule: LrSchedule::Cosine,
            noise: MarkerNoise::REFERENCE,
            seed: 0,
            bench: true,
            progress: true,
        }
    }
}

/// The reconstruction errors of one reach.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetErrors {
    /// The reach (its name, target, grid index).
    pub spec: ReachSpec,
    /// Whether it was in the training protocol.
    pub in_sample: bool,
    /// Whether the arm reached the target.
    pub reached: bool,
    /// Frames.
    pub frames: usize,
    /// `e_t`: the mean over the reach's frames of `Φ/N_m` (docs/conventions.md §4).
    pub e_t: f64,
    /// The mean over frames of the mean node distance, as a fraction of L.
    pub centreline: f64,
    /// The mean over frames of the tip distance, as a fraction of L.
    pub tip: f64,
    /// `e_t` of the offline smoother (`nn+map` with `--temporal smoother`; NaN when the
    /// model cannot run it).
    pub smoothed_e_t: f64,
    /// The mean centreline error of the offline smoother, as a fraction of L (NaN when the
    /// model cannot run it).
    pub smoothed_centreline: f64,
}

/// What the demo measured (also in `report.txt` and `targets.csv`).
#[derive(Clone, Debug)]
pub struct OctopusDemoReport {
    /// The report text.
    pub text: String,
    /// Per target, in-sample first.
    pub targets: Vec<TargetErrors>,
    /// Mean centreline error over the in-sample reaches (fraction of L).
    pub in_sample_centreline: f64,
    /// Mean centreline error over the out-of-sample reaches (fraction of L; NaN without).
    pub out_of_sample_centreline: f64,
    /// The same two means for the offline smoother (NaN when the model cannot run it).
    pub smoothed_centreline: [f64; 2],
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// The out-of-sample reaches: grid targets 5, 17, 20 (one coordinate at 0.3 L, the rest
/// 0.6 L), then points drawn uniformly from `W = [0.6 L, 1.2 L]³`.
fn heldout_reaches(count: usize, length: f64, seed: u64) -> Vec<ReachSpec> {
    let mut out: Vec<ReachSpec> = [5, 17, 20]
        .iter()
        .take(count)
        .map(|&i| ReachSpec::grid(i, length))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0C70_9005);
    while out.len() < count {
        let x = Vec3::new(
            length * rng.random_range(0.6..1.2),
            length * rng.random_range(0.6..1.2),
            length * rng.random_range(0.6..1.2),
        );
        out.push(ReachSpec::point(x));
    }
    out
}

/// The frames of each reach in a dataset made by [`crate::reach::dataset_of_reaches`].
fn run_ranges(dataset: &StrainDataset) -> Vec<Range<usize>> {
    let mut out: Vec<Range<usize>> = Vec::new();
    for (t, f) in dataset.frames.iter().enumerate() {
        match out.last_mut() {
            Some(r) if dataset.frames[r.start].run == f.run => r.end = t + 1,
            _ => out.push(t..t + 1),
        }
    }
    out
}

/// A part of a reconstruction.
fn slice(rec: &Reconstruction, r: Range<usize>) -> Reconstruction {
    Reconstruction {
        arm: rec.arm.clone(),
        time: rec.time[r.clone()].to_vec(),
        frames: rec.frames[r].to_vec(),
        solver: rec.solver.clone(),
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v
        .filter(|x| x.is_finite())
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Runs the demo (see the [module documentation](self)).
///
/// # Errors
/// [`DemoError`] from the stage that failed.
pub fn run(opts: &OctopusDemoOptions) -> Result<OctopusDemoReport, DemoError> {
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
    if !(opts.duration.is_finite() && opts.duration > 0.0) {
        return Err(DemoError::Option {
            option: "duration",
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
        format!(
            "fastrod demo --arm octopus: Testbed I (COOMM's muscular arm) end to end → {}",
            out.display()
        ),
    );

    // 1. simulate: the protocol's reaches and the out-of-sample ones, all in parallel
    let setup = SimulationSetup::preset("octopus").expect("the octopus setup is built in");
    let arm = setup.arm.clone();
    let l = arm.length();
    let mut protocol = ReachSpec::protocol("reach27", l)?;
    if let Some(k) = opts.targets {
        let k = k.clamp(1, protocol.len());
        let step = protocol.len() as f64 / k as f64;
        protocol = (0..k)
            .map(|i| protocol[(i as f64 * step) as usize].clone())
            .collect();
    }
    let heldout = heldout_reaches(opts.heldout, l, opts.seed);
    let options = ReachOptions {
        final_time: opts.duration,
        ..ReachOptions::default()
    };
    let all: Vec<ReachSpec> = protocol.iter().chain(&heldout).cloned().collect();
    let bar = crate::progress::steps_bar(
        opts.progress,
        options.run.steps(options.final_time) * all.len() as u64,
    );
    let progress = |e: fastrod_sim::ProgressEvent| {
        if let fastrod_sim::ProgressEvent::Steps(s) = e {
            bar.inc(s);
        }
    };
    let t = Instant::now();
    let mut outcome = simulate_reaches(&setup, &all, &options, Some(&progress))?;
    bar.finish_and_clear();
    let sim_wall = t.elapsed().as_secs_f64();
    if !outcome.failures.is_empty() {
        return Err(DemoError::Run(outcome.failures.remove(0).error));
    }
    let steps: u64 = outcome.reaches.iter().map(|r| r.run.steps).sum();
    let split = protocol.len();
    let (train_reaches, test_reaches): (Vec<_>, Vec<_>) =
        outcome.reaches.drain(..).partition(|r| r.run.index < split);
    let in_outcome = ReachOutcome {
        reaches: train_reaches,
        failures: Vec::new(),
        warnings: Vec::new(),
        wall: outcome.wall,
    };
    let out_outcome = ReachOutcome {
        reaches: test_reaches,
        failures: Vec::new(),
        warnings: Vec::new(),
        wall: outcome.wall,
    };
    let path = out.join("dataset.npz");
    let dataset = crate::reach::write_reach_dataset(&path, &arm, &in_outcome)?;
    files.push(path);
    let path = out.join("heldout_dataset.npz");
    let heldout_data = crate::reach::write_reach_dataset(&path, &arm, &out_outcome)?;
    files.push(path);
    let reached = |o: &ReachOutcome| o.reaches.iter().filter(|r| r.reached).count();
    say(
        &mut text,
        format!(
            "simulate   {} reaches of the protocol ({} reached) + {} out-of-sample ({} reached): {} + {} frames, {steps} steps in {sim_wall:.1} s ({:.0} steps/s on {} threads, controllers included)",
            in_outcome.reaches.len(),
            reached(&in_outcome),
            out_outcome.reaches.len(),
            reached(&out_outcome),
            dataset.len(),
            heldout_data.len(),
            steps as f64 / sim_wall,
            rayon::current_num_threads()
        ),
    );
    for line in crate::reach::reach_summary(&in_outcome).lines() {
        say(&mut text, format!("         {line}"));
    }
    for line in crate::reach::reach_summary(&out_outcome).lines() {
        say(&mut text, format!("   (out) {line}"));
    }

    // 2. reduce
    let t = Instant::now();
    let basis = StrainBasis::fit_dataset(&dataset, &BasisOptions::for_arm(&arm))?;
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

    // 5. reconstruct every reach from noisy markers with the default solver, `fastrod
    // reconstruct`'s choice: nn+map with a model that stores its prior on an arm whose
    // `map_refinement` is on (the octopus preset), nn+lm otherwise
    let default_solver = match crate::map_by_default(&model) {
        Ok(true) => SolverKind::NnMap,
        Ok(false) => SolverKind::NnLm,
        Err(why) => {
            say(
                &mut text,
                format!("reconstruct with nn+lm: the MAP refinement cannot use the prior ({why})"),
            );
            SolverKind::NnLm
        }
    };
    let recon_opts = ReconstructOptions::new(default_solver);
    // the offline smoother too (recordings only: it uses every frame of a reach; each
    // reach is its own take, docs/estimation.md)
    let smoother_opts = (default_solver == SolverKind::NnMap).then(|| {
        let mut o = ReconstructOptions::new(SolverKind::NnMap);
        o.frame = o.frame.with_temporal(fastrod_solve::Temporal::Smoother);
        o
    });
    let mut smoother_wall = 0.0;
    // frames beyond the prior, and the frames of their reaches the smoother served
    let (mut beyond_prior, mut served_by_smoother) = (0, 0);
    let mut targets = Vec::new();
    let mut worst: Option<(
        f64,
        Reconstruction,
        Vec<GroundTruth>,
        MarkerRecording,
        usize,
    )> = None;
    let mut recon_wall = 0.0;
    let mut frames_done = 0;
    for (data, reaches, in_sample, stem) in [
        (&dataset, &in_outcome, true, "recording"),
        (&heldout_data, &out_outcome, false, "heldout_recording"),
    ] {
        if data.is_empty() {
            continue;
        }
        let noise_seed = opts
            .seed
            .wrapping_add(if in_sample { 1_000_003 } else { 2_000_003 });
        let recording = MarkerRecording::from_dataset(data, &opts.noise, noise_seed);
        let path = out.join(format!("{stem}.npz"));
        recording.write_npz(&path)?;
        files.push(path);
        let t = Instant::now();
        let result = reconstruct_with_model(&model, &recording, &recon_opts)?;
        recon_wall += t.elapsed().as_secs_f64();
        frames_done += recording.len();
        beyond_prior += result.summary.beyond_prior;
        served_by_smoother += result.summary.smoothed;
        let rec = result.reconstruction;
        let path = out.join(if in_sample {
            "reconstruction.npz".to_string()
        } else {
            "heldout_reconstruction.npz".to_string()
        });
        rec.write_npz(&path)?;
        files.push(path);
        if !in_sample {
            // the 3-D view of the held-out (out-of-sample) reaches, as the BR2 demo writes
            let view = fastrod_view::write_reconstruction_view(
                &out.join("view.html"),
                "Octopus demo: out-of-sample reaches, default-solver reconstruction",
                ("heldout_recording.npz", &recording),
                ("heldout_reconstruction.npz", &rec),
            )?;
            files.push(view.path);
        }
        let truth = recording
            .truth
            .clone()
            .expect("simulated recordings carry truth");
        let err = figures::centreline_error(&rec, &truth);
        let smoothed = match &smoother_opts {
            Some(o) => {
                let t = Instant::now();
                let smoothed = reconstruct_with_model(&model, &recording, o);
                smoother_wall += t.elapsed().as_secs_f64();
                match smoothed {
                    Ok(r) => {
                        let e = figures::centreline_error(&r.reconstruction, &truth);
                        Some((r.reconstruction, e))
                    }
                    Err(why) => {
                        say(&mut text, format!("  no smoother: {why}"));
                        None
                    }
                }
            }
            None => None,
        };
        for (range, reach) in run_ranges(data).into_iter().zip(&reaches.reaches) {
            let e_t = mean(rec.frames[range.clone()].iter().map(|f| f.error));
            let (smoothed_e_t, smoothed_centreline) = match &smoothed {
                Some((r, e)) => (
                    mean(r.frames[range.clone()].iter().map(|f| f.error)),
                    mean(e.mean[range.clone()].iter().copied()) / l,
                ),
                None => (f64::NAN, f64::NAN),
            };
            let te = TargetErrors {
                spec: reach.spec.clone(),
                in_sample,
                reached: reach.reached,
                frames: range.len(),
                e_t,
                centreline: mean(err.mean[range.clone()].iter().copied()) / l,
                tip: mean(err.tip[range.clone()].iter().copied()) / l,
                smoothed_e_t,
                smoothed_centreline,
            };
            if in_sample && worst.as_ref().is_none_or(|w| e_t > w.0) {
                let sub = recording.frames_in(range.clone());
                worst = Some((
                    e_t,
                    slice(&rec, range.clone()),
                    truth[range.clone()].to_vec(),
                    sub,
                    targets.len(),
                ));
            }
            targets.push(te);
        }
    }
    say(
        &mut text,
        format!(
            "reconstruct {frames_done} frames with the default solver ({}) in {recon_wall:.2} s ({} per frame, frames in parallel)",
            default_solver.name(),
            format_seconds(recon_wall / frames_done.max(1) as f64)
        ),
    );
    if beyond_prior > 0 {
        say(
            &mut text,
            format!(
                "           {beyond_prior} frames lay beyond the prior (postures outside the training motions); the smoother served the {served_by_smoother} frames of their reaches (docs/estimation.md)"
            ),
        );
    }
    if smoother_opts.is_some() {
        say(
            &mut text,
            format!(
                "           and offline with the smoother (nn+map, then Rauch–Tung–Striebel over each reach) in {smoother_wall:.2} s ({} per frame, in order)",
                format_seconds(smoother_wall / frames_done.max(1) as f64)
            ),
        );
    }

    // the per-target table
    let mut table = String::new();
    let _ = writeln!(
        table,
        "{:<8} {:>5} {:>22} {:>8} {:>7} {:>10} {:>12} {:>8} {:>12} {:>14}",
        "sample",
        "grid",
        "target [m]",
        "reached",
        "frames",
        "e_t",
        "centre % L",
        "tip % L",
        "smoothed e_t",
        "smoothed % L"
    );
    let mut csv = String::from(
        "sample,grid_index,x,y,z,reached,frames,e_t,centreline_error_percent_L,tip_error_percent_L,smoothed_e_t,smoothed_centreline_error_percent_L\n",
    );
    for t in &targets {
        let x = t.spec.target;
        let grid = t
            .spec
            .grid_index
            .map_or_else(|| "-".to_string(), |i| i.to_string());
        let _ = writeln!(
            table,
            "{:<8} {:>5} ({:.3}, {:.3}, {:.3}) {:>8} {:>7} {:>10.3e} {:>12.3} {:>8.3} {:>12.3e} {:>14.3}",
            if t.in_sample { "in" } else { "out" },
            grid,
            x[0],
            x[1],
            x[2],
            if t.reached { "yes" } else { "no" },
            t.frames,
            t.e_t,
            100.0 * t.centreline,
            100.0 * t.tip,
            t.smoothed_e_t,
            100.0 * t.smoothed_centreline
        );
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{:e},{},{},{:e},{}",
            if t.in_sample { "in" } else { "out" },
            t.spec.grid_index.map_or(-1, |i| i as i64),
            x[0],
            x[1],
            x[2],
            t.reached,
            t.frames,
            t.e_t,
            100.0 * t.centreline,
            100.0 * t.tip,
            t.smoothed_e_t,
            100.0 * t.smoothed_centreline
        );
    }
    for line in table.lines() {
        say(&mut text, format!("  {line}"));
    }
    let group = |s: bool| targets.iter().filter(move |t| t.in_sample == s);
    let summary = |s: bool| {
        (
            mean(group(s).map(|t| t.e_t)),
            group(s).map(|t| t.e_t).fold(f64::NAN, f64::max),
            mean(group(s).map(|t| t.centreline)),
            group(s).map(|t| t.centreline).fold(f64::NAN, f64::max),
        )
    };
    // the smoother's means, when it ran
    let smoothed = |parts: &[&TargetErrors]| {
        let m = mean(parts.iter().map(|t| t.smoothed_centreline));
        let max = parts
            .iter()
            .map(|t| t.smoothed_centreline)
            .fold(f64::NAN, f64::max);
        if m.is_finite() {
            format!(
                "; smoothed {:.3} % of L (max {:.3} %)",
                100.0 * m,
                100.0 * max
            )
        } else {
            String::new()
        }
    };
    let (ie, ie_max, ic, ic_max) = summary(true);
    let (oe, oe_max, oc, oc_max) = summary(false);
    say(
        &mut text,
        format!(
            "  in-sample ({} reaches): e_t mean {ie:.3e} (max {ie_max:.3e}), centreline error mean {:.3} % of L (max {:.3} %){}",
            group(true).count(),
            100.0 * ic,
            100.0 * ic_max,
            smoothed(&group(true).collect::<Vec<_>>())
        ),
    );
    say(
        &mut text,
        format!(
            "  out-of-sample ({} reaches): e_t mean {oe:.3e} (max {oe_max:.3e}), centreline error mean {:.3} % of L (max {:.3} %){}",
            group(false).count(),
            100.0 * oc,
            100.0 * oc_max,
            smoothed(&group(false).collect::<Vec<_>>())
        ),
    );
    // the out-of-sample reaches apart: inside W (the protocol's workspace, which the prior
    // of its 27 reaches describes) and outside (extrapolation)
    let inside_w = |t: &TargetErrors| {
        t.spec
            .target
            .0
            .iter()
            .all(|&x| (0.6 * l - 1e-12..=1.2 * l + 1e-12).contains(&x))
    };
    for (inside, what) in [(true, "inside W"), (false, "outside W (extrapolation)")] {
        let part: Vec<&TargetErrors> = group(false).filter(|t| inside_w(t) == inside).collect();
        if part.is_empty() {
            continue;
        }
        say(
            &mut text,
            format!(
                "    {what} ({} reaches): e_t mean {:.3e}, centreline error mean {:.3} % of L (max {:.3} %){}",
                part.len(),
                mean(part.iter().map(|t| t.e_t)),
                100.0 * mean(part.iter().map(|t| t.centreline)),
                100.0 * part.iter().map(|t| t.centreline).fold(f64::NAN, f64::max),
                smoothed(&part)
            ),
        );
    }
    let path = out.join("targets.csv");
    fastrod_io::atomic::write_bytes(&path, csv.as_bytes())?;
    files.push(path);

    // 6. figures: Fig. 4 and the worst target's strains, tip and error
    let (_, wrec, wtruth, wrecording, widx) = worst.expect("at least one in-sample reach");
    let n = wrec.frames.len();
    let errors: Vec<f64> = wrec.frames.iter().map(|f| f.error).collect();
    let argmax = (0..n)
        .max_by(|&a, &b| errors[a].total_cmp(&errors[b]))
        .unwrap_or(0);
    let argmin = (0..n)
        .min_by(|&a, &b| errors[a].total_cmp(&errors[b]))
        .unwrap_or(0);
    let instants = [argmax, argmin, n - 1];
    files.extend(fig4(
        &out.join("fig4"),
        &targets,
        &wrec,
        &wtruth,
        &wrecording,
        &targets[widx],
        &instants,
    )?);
    files.extend(figures::strain_profiles(
        &out.join("strains"),
        &wrec,
        &wtruth,
        &instants,
    )?);
    files.extend(figures::tip_trajectory(&out.join("tip"), &wrec, &wtruth)?);
    files.extend(figures::error_over_time(
        &out.join("error"),
        &wrec,
        &wtruth,
    )?);
    say(
        &mut text,
        format!(
            "figures    fig4 (worst target {}: frames at t = {:.2} s (highest e), {:.2} s (lowest e), {:.2} s (final))",
            targets[widx].spec.name,
            wrec.time[argmax],
            wrec.time[argmin],
            wrec.time[n - 1]
        ),
    );

    // the solvers on the worst target's recording
    if opts.bench {
        let b = bench_reconstruct(
            &model_inputs(model.clone()),
            &wrecording,
            &crate::bench_with_model_statistics(
                &model,
                BenchOptions {
                    fb_cold_frames: 2,
                    fb_warm_frames: 3,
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
    }
    say(
        &mut text,
        format!("total      {:.1} s", started.elapsed().as_secs_f64()),
    );
    let path = out.join("report.txt");
    let mut body = text.clone();
    let _ = writeln!(body, "\nfiles:");
    for f in &files {
        let _ = writeln!(body, "  {}", f.display());
    }
    fastrod_io::atomic::write_bytes(&path, body.as_bytes())?;
    files.push(path);
    Ok(OctopusDemoReport {
        text,
        in_sample_centreline: ic,
        out_of_sample_centreline: oc,
        smoothed_centreline: [true, false].map(|s| mean(group(s).map(|t| t.smoothed_centreline))),
        targets,
        files,
    })
}

/// The publication's Fig. 4: (a) `e_t` per target over the workspace (in-sample filled,
/// out-of-sample hollow), (b) `e` over time for the worst target, (c) its posture, true and
/// estimated, with the noisy markers, at `instants`, (d) its six strains at `instants`.
fn fig4(
    stem: &Path,
    targets: &[TargetErrors],
    rec: &Reconstruction,
    truth: &[GroundTruth],
    recording: &MarkerRecording,
    worst: &TargetErrors,
    instants: &[usize],
) -> Result<[PathBuf; 2], DemoError> {
    let mm = |v: Vec3| [v[0] * 1e3, v[1] * 1e3, v[2] * 1e3];
    let rest: Vec<[f64; 3]> = {
        let arm = &rec.arm;
        let p = fastrod_core::integrate(arm, arm.rest_strain());
        p.position.iter().map(|x| mm(*x)).collect()
    };
    let set = |in_sample: bool| {
        let ts: Vec<&TargetErrors> = targets
            .iter()
            .filter(|t| t.in_sample == in_sample)
            .collect();
        Points3d {
            name: if in_sample {
                "targets of the protocol (in-sample)".into()
            } else {
                "other targets (out-of-sample)".into()
            },
            points: ts.iter().map(|t| mm(t.spec.target)).collect(),
            values: Some(ts.iter().map(|t| t.e_t).collect()),
            color: 0,
            size: if in_sample { 6 } else { 7 },
            hollow: !in_sample,
        }
    };
    let workspace = Scene3d {
        title: "(a) averaged error e_t = Φ/N_m per target (colour)".into(),
        labels: ["x [mm]".into(), "y [mm]".into(), "z [mm]".into()],
        lines: vec![Line3d {
            name: "arm at rest".into(),
            points: rest,
            color: 7,
        }],
        points: vec![set(true), set(false)],
    };
    let over_time = LineChart {
        title: format!("(b) e = Φ/N_m over time, worst target {}", worst.spec.name),
        x_label: "time [s]".into(),
        y_label: "e".into(),
        log_y: true,
        series: vec![Series::line(
            "e",
            rec.time
                .iter()
                .copied()
                .zip(rec.frames.iter().map(|f| f.error))
                .collect(),
        )],
    };
    let labels = ["highest e", "lowest e", "final"];
    let mut lines = Vec::new();
    let mut points = Vec::new();
    for (j, &t) in instants.iter().enumerate() {
        let label = format!("{} (t = {:.2} s)", labels[j.min(2)], rec.time[t]);
        lines.push(Line3d {
            name: format!("true, {label}"),
            points: truth[t].posture.position.iter().map(|x| mm(*x)).collect(),
            color: j,
        });
        lines.push(Line3d {
            name: format!("estimated, {label}"),
            points: rec.frames[t]
                .posture
                .position
                .iter()
                .map(|x| mm(*x))
                .collect(),
            color: j + 3,
        });
        points.push(Points3d {
            name: if j == 0 {
                "noisy markers".into()
            } else {
                String::new()
            },
            points: recording.frames[t]
                .position
                .iter()
                .map(|x| mm(*x))
                .collect(),
            values: None,
            color: j,
            size: 4,
            hollow: true,
        });
    }
    let posture = Scene3d {
        title: "(c) posture and markers, true vs estimated".into(),
        labels: ["x [mm]".into(), "y [mm]".into(), "z [mm]".into()],
        lines,
        points,
    };
    let mut panels = vec![
        Panel::Scene(workspace),
        Panel::Lines(over_time),
        Panel::Scene(posture),
    ];
    for p in figures::strain_panels(rec, truth, instants) {
        panels.push(match p {
            Panel::Lines(mut c) => {
                c.title = format!("(d) {}", c.title);
                Panel::Lines(c)
            }
            other => other,
        });
    }
    Ok(Figure {
        panels,
        columns: 3,
        panel_size: (760, 560),
    }
    .save(stem)?)
}

/// Where [`run`] writes with default options.
#[must_use]
pub fn default_folder() -> &'static Path {
    Path::new("fastrod-demo-octopus")
}
