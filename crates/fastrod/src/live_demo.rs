//! The live path end to end, as the reference publication's Testbed II: the BR2 inference
//! motion (bend, add twist, release the bend, release the twist, three times) simulated,
//! its noisy markers replayed over loopback UDP at the mocap's rate into the live loop
//! (network + refinement, the per-marker filter on, the crash-safe log), and the figures
//! of the publication's Fig. 5 drawn from the live log: the reconstructed tip against the
//! tip marker, the tip error `e_t` over a cycle with the cycles overlaid, and three
//! postures (pure bend, bend + twist, pure twist) with their strains.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use fastrod_core::{Arm, MarkerNoise, StrainComponent, Vec3};
use fastrod_io::plot::{Figure, LineChart, Panel, PlotError, Series};
use fastrod_io::{GroundTruth, MarkerRecording, Reconstruction};
use fastrod_learn::Model;
use fastrod_live::replay::{ReplayOptions, replay};
use fastrod_live::transport::{UdpJsonSender, UdpSource};
use fastrod_live::{LiveEngine, LiveLog, LiveOptions, LiveStats, LogHeader, MarkerNames};
use fastrod_sim::{
    BR2_INFERENCE_CYCLE, BR2_INFERENCE_POSTURES, RunOptions, SimulationSetup,
    br2_inference_protocol, simulate_protocol,
};
use fastrod_solve::{Reconstructor, ReconstructorOptions, SolverKind};

use crate::ReconstructorExt;

use crate::demo::DemoError;

/// Settings of the live demo.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveDemoOptions {
    /// Cycles of the motion. (default: `3`, as the publication)
    pub cycles: usize,
    /// The mocap's frame rate: the recording's and the replay's \[Hz\]. (default: `100`, the
    /// publication's Vicon rate)
    pub fps: f64,
    /// Replay this many times faster than real time (a quick check). (default: `1`)
    pub speed: f64,
}

impl Default for LiveDemoOptions {
    fn default() -> LiveDemoOptions {
        LiveDemoOptions {
            cycles: 3,
            fps: 100.0,
            speed: 1.0,
        }
    }
}

/// What the live demo did.
#[derive(Clone, Debug)]
pub struct LiveDemoReport {
    /// The live loop's statistics.
    pub stats: LiveStats,
    /// Mean tip error `e_t = |x̂(s_tip) − x_tip marker| / L` per cycle.
    pub tip_error: Vec<f64>,
    /// Report lines.
    pub lines: Vec<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
}

fn live_error(e: impl std::fmt::Display) -> DemoError {
    DemoError::Live(e.to_string())
}

/// The BR2 simulation setup for the arm of a model (its number of elements).
///
/// # Errors
/// [`DemoError::Setup`] when the arm does not fit the BR2 actuators.
pub fn br2_setup_for(arm: &Arm) -> Result<SimulationSetup, DemoError> {
    let preset = SimulationSetup::preset("br2").expect("the br2 setup is built in");
    if arm.difference(&preset.arm).is_none() {
        return Ok(preset);
    }
    Ok(SimulationSetup::new(arm.clone(), preset.spec)?)
}

/// Simulates the Testbed II motion on `setup`, replays its markers (noise `noise`) into
/// the live loop over loopback UDP and draws the Fig. 5 figures into `out`.
///
/// # Errors
/// [`DemoError`] from the stage that failed.
pub fn run(
    out: &Path,
    setup: &SimulationSetup,
    model: &Model,
    noise: &MarkerNoise,
    seed: u64,
    opts: &LiveDemoOptions,
) -> Result<LiveDemoReport, DemoError> {
    if opts.cycles == 0 || !(opts.fps > 0.0 && opts.speed > 0.0) {
        return Err(DemoError::Option {
            option: "live",
            problem: "needs at least one cycle and a positive rate and speed".into(),
        });
    }
    let mut files = Vec::new();
    let mut lines = Vec::new();
    // 1. the motion, simulated, and its noisy markers
    let protocol = br2_inference_protocol(opts.cycles);
    let run_opts = RunOptions {
        fps: opts.fps,
        ..RunOptions::default()
    };
    let mut sim = simulate_protocol(setup, &protocol, &run_opts, None)?;
    if !sim.failures.is_empty() {
        return Err(DemoError::Run(sim.failures.remove(0).error));
    }
    let data = crate::dataset_of_protocol(&setup.arm, &sim);
    let recording = MarkerRecording::from_dataset(&data, noise, seed.wrapping_add(2_000_003));
    let rec_path = out.join("testbed2_recording.npz");
    recording.write_npz(&rec_path)?;
    files.push(rec_path);
    lines.push(format!(
        "live       Testbed II motion: {} cycle(s) of bend → + twist → release bend → release twist, {} frames at {} Hz",
        opts.cycles,
        recording.len(),
        opts.fps
    ));

    // 2. the live loop, fed over loopback UDP by a replay on another thread
    let arm = model.arm().clone();
    let reconstructor =
        Reconstructor::from_model(model.clone(), ReconstructorOptions::new(SolverKind::NnLm))?;
    let names = MarkerNames::default_for(arm.marker_count());
    let mut source =
        UdpSource::bind(([127, 0, 0, 1], 0).into(), names.clone()).map_err(live_error)?;
    let to = source.local_addr();
    let log_path = out.join("live_log.npz");
    let header = LogHeader {
        arm: arm.to_json_string(),
        solver: SolverKind::NnLm.name().into(),
        parameters: reconstructor.parameters(),
        marker_names: names.names().to_vec(),
        settings: serde_json::json!({"demo": "testbed2", "fps": opts.fps, "speed": opts.speed, "filter": "0.1/0.1"}),
    };
    let _ = std::fs::remove_file(fastrod_live::journal_path(&log_path));
    let log = LiveLog::create(&log_path, &header).map_err(live_error)?;
    let mut engine = LiveEngine::new(reconstructor, Vec::new(), Some(log), LiveOptions::default())
        .map_err(live_error)?;
    let stop = Arc::new(AtomicBool::new(false));
    let replayed = {
        let recording = recording.clone();
        let stop = Arc::clone(&stop);
        let names = names.clone();
        let rate = opts.fps * opts.speed;
        std::thread::spawn(move || {
            let mut sender = UdpJsonSender::new(to, names).expect("a local UDP socket");
            let r = replay(
                &recording,
                &mut sender,
                &ReplayOptions {
                    rate: Some(rate),
                    ..ReplayOptions::default()
                },
                &|| false,
            );
            // let the last frames through, then stop the loop
            std::thread::sleep(Duration::from_millis(300));
            stop.store(true, Ordering::Relaxed);
            r
        })
    };
    let mut quiet = |_e: fastrod_live::LiveEvent<'_>| {};
    let outcome = engine.run(&mut source, &stop, &mut quiet);
    let (stats, _) = engine.finish().map_err(live_error)?;
    outcome.map_err(live_error)?;
    let sent = replayed
        .join()
        .expect("the replay thread")
        .map_err(live_error)?;
    files.push(log_path.clone());
    lines.push(format!(
        "           replayed {} frames over loopback UDP at {} Hz into the live loop (nn+lm, filter on)",
        sent.sent,
        opts.fps * opts.speed
    ));
    for l in stats.report().lines() {
        lines.push(format!("           {l}"));
    }

    // 3. the figures of Fig. 5, from the live log
    let log = Reconstruction::read_npz(&log_path)?;
    let npz = fastrod_io::npz::NpzIn::open(&log_path)?;
    let raw = npz.f64("raw_marker_position", "")?;
    let m = arm.marker_count();
    let tip_marker: Vec<Vec3> = (0..log.frames.len())
        .map(|t| Vec3::new(raw[[t, m - 1, 0]], raw[[t, m - 1, 1]], raw[[t, m - 1, 2]]))
        .collect();
    let truth: Vec<GroundTruth> = recording.truth.clone().unwrap_or_default();
    let frame_of: Vec<usize> = log
        .time
        .iter()
        .map(|t| {
            recording
                .time
                .iter()
                .position(|r| (r - t).abs() < 1e-9)
                .unwrap_or(0)
        })
        .collect();
    let figs = Fig5 {
        arm: &arm,
        log: &log,
        tip_marker: &tip_marker,
        truth: &truth,
        frame_of: &frame_of,
    };
    files.extend(figs.tip_trajectory(&out.join("live_tip"))?);
    let (fig, tip_error) = figs.tip_error(&out.join("live_tip_error"), opts.cycles)?;
    files.extend(fig);
    files.extend(figs.postures(&out.join("live_postures"), opts.cycles)?);
    lines.push(format!(
        "           tip error e_t = |x̂(s_tip) − tip marker| / L per cycle: {}",
        tip_error
            .iter()
            .map(|e| format!("{:.2} %", 100.0 * e))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    Ok(LiveDemoReport {
        stats,
        tip_error,
        lines,
        files,
    })
}

/// The figures of the publication's Fig. 5, from a live log.
struct Fig5<'a> {
    arm: &'a Arm,
    log: &'a Reconstruction,
    /// The tip marker as received, per log frame.
    tip_marker: &'a [Vec3],
    /// Ground truth of the recording (empty without).
    truth: &'a [GroundTruth],
    /// The recording's frame of each log frame.
    frame_of: &'a [usize],
}

impl Fig5<'_> {
    /// The reconstruction's point at the tip marker's arc length.
    fn tip(&self, t: usize) -> Vec3 {
        let s = *self.arm.marker_arc_lengths().last().expect("markers");
        point_at(self.arm, &self.log.frames[t].posture.position, s)
    }

    fn tip_trajectory(&self, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
        let views = [
            ("top view", 0, 1),
            ("side view", 0, 2),
            ("front view", 1, 2),
        ];
        let axis = ["x", "y", "z"];
        let panels = views
            .iter()
            .map(|(title, a, b)| {
                let est = (0..self.log.frames.len())
                    .map(|t| {
                        let p = self.tip(t);
                        (p[*a] * 1e3, p[*b] * 1e3)
                    })
                    .collect();
                let marker = self
                    .tip_marker
                    .iter()
                    .map(|p| (p[*a] * 1e3, p[*b] * 1e3))
                    .collect();
                Panel::Lines(LineChart {
                    title: format!("tip trajectory, {title}"),
                    x_label: format!("{} [mm]", axis[*a]),
                    y_label: format!("{} [mm]", axis[*b]),
                    log_y: false,
                    series: vec![
                        Series::markers("tip marker (measured)", marker),
                        Series::line("reconstruction (live, nn+lm)", est),
                    ],
                })
            })
            .collect();
        Figure {
            panels,
            columns: 3,
            panel_size: (560, 480),
        }
        .save(stem)
    }

    fn tip_error(&self, stem: &Path, cycles: usize) -> Result<([PathBuf; 2], Vec<f64>), PlotError> {
        let l = self.arm.length();
        let mut vs_marker = Vec::new();
        let mut vs_truth = Vec::new();
        let mut per_cycle = vec![(0.0, 0usize); cycles];
        for (c, sum) in per_cycle.iter_mut().enumerate() {
            let mut pm = Vec::new();
            let mut pt = Vec::new();
            for (t, time) in self.log.time.iter().enumerate() {
                let k = (time / BR2_INFERENCE_CYCLE).floor() as usize;
                if k != c || self.log.frames[t].flagged {
                    continue;
                }
                let phase = time - c as f64 * BR2_INFERENCE_CYCLE;
                let e = (self.tip(t) - self.tip_marker[t]).norm() / l;
                sum.0 += e;
                sum.1 += 1;
                pm.push((phase, 100.0 * e));
                if let Some(g) = self.truth.get(self.frame_of[t]) {
                    let s = *self.arm.marker_arc_lengths().last().expect("markers");
                    let true_tip = point_at(self.arm, &g.posture.position, s);
                    pt.push((phase, 100.0 * (self.tip(t) - true_tip).norm() / l));
                }
            }
            vs_marker.push(Series::line(format!("cycle {}", c + 1), pm).with_color(c));
            vs_truth.push(Series::line(format!("cycle {}", c + 1), pt).with_color(c));
        }
        let mut panels = vec![Panel::Lines(LineChart {
            title: "tip error e_t against the tip marker".into(),
            x_label: "time in the cycle [s]".into(),
            y_label: "e_t [% of L]".into(),
            log_y: false,
            series: vs_marker,
        })];
        if !self.truth.is_empty() {
            panels.push(Panel::Lines(LineChart {
                title: "tip error against the simulated truth".into(),
                x_label: "time in the cycle [s]".into(),
                y_label: "[% of L]".into(),
                log_y: false,
                series: vs_truth,
            }));
        }
        let columns = panels.len();
        let files = Figure {
            panels,
            columns,
            panel_size: (640, 440),
        }
        .save(stem)?;
        let means = per_cycle
            .iter()
            .map(|(s, k)| if *k > 0 { s / *k as f64 } else { f64::NAN })
            .collect();
        Ok((files, means))
    }

    fn postures(&self, stem: &Path, cycles: usize) -> Result<[PathBuf; 2], PlotError> {
        // the middle cycle's (or the only one's) three postures
        let c = (cycles / 2) as f64;
        let frames: Vec<(&str, usize)> = BR2_INFERENCE_POSTURES
            .iter()
            .map(|(name, at)| {
                let want = c * BR2_INFERENCE_CYCLE + at;
                let t = (0..self.log.time.len())
                    .min_by(|a, b| {
                        (self.log.time[*a] - want)
                            .abs()
                            .total_cmp(&(self.log.time[*b] - want).abs())
                    })
                    .unwrap_or(0);
                (*name, t)
            })
            .collect();
        // about 20 markers of the truth per line
        let stride = (self.arm.elements() / 20).max(1);
        let mut panels = Vec::new();
        for (title, a, b) in [("posture, side view", 0, 2), ("posture, front view", 1, 2)] {
            let axis = ["x", "y", "z"];
            let mut series = Vec::new();
            for (j, (name, t)) in frames.iter().enumerate() {
                let est = self.log.frames[*t]
                    .posture
                    .position
                    .iter()
                    .map(|p| (p[a] * 1e3, p[b] * 1e3))
                    .collect();
                series.push(Series::line(format!("{name} (live)"), est).with_color(j));
                if let Some(g) = self.truth.get(self.frame_of[*t]) {
                    let tr = g
                        .posture
                        .position
                        .iter()
                        .step_by(stride)
                        .map(|p| (p[a] * 1e3, p[b] * 1e3))
                        .collect();
                    series.push(Series::markers(format!("{name} (true)"), tr).with_color(j));
                }
            }
            panels.push(Panel::Lines(LineChart {
                title: title.into(),
                x_label: format!("{} [mm]", axis[a]),
                y_label: format!("{} [mm]", axis[b]),
                log_y: false,
                series,
            }));
        }
        let s = &self.arm.node_arc_lengths()[1..self.arm.elements()];
        for c in [
            StrainComponent::Kappa1,
            StrainComponent::Kappa2,
            StrainComponent::Kappa3,
        ] {
            let mut series = Vec::new();
            for (j, (name, t)) in frames.iter().enumerate() {
                let est = s
                    .iter()
                    .enumerate()
                    .map(|(i, s)| (*s, self.log.frames[*t].strain.get(c, i)))
                    .collect();
                series.push(Series::line(format!("{name} (live)"), est).with_color(j));
                if let Some(g) = self.truth.get(self.frame_of[*t]) {
                    let tr = s
                        .iter()
                        .enumerate()
                        .step_by(stride)
                        .map(|(i, s)| (*s, g.strain.get(c, i)))
                        .collect();
                    series.push(Series::markers(format!("{name} (true)"), tr).with_color(j));
                }
            }
            panels.push(Panel::Lines(LineChart {
                title: format!("{c} along the arm"),
                x_label: "arc length s [m]".into(),
                y_label: format!("{c} [1/m]"),
                log_y: false,
                series,
            }));
        }
        Figure {
            panels,
            columns: 3,
            panel_size: (560, 440),
        }
        .save(stem)
    }
}

/// The point at arc length `s` on the node polygon (docs/conventions.md §3).
fn point_at(arm: &Arm, nodes: &[Vec3], s: f64) -> Vec3 {
    let sn = arm.node_arc_lengths();
    let j = sn.partition_point(|x| *x < s).clamp(1, sn.len() - 1);
    let (a, b) = (sn[j - 1], sn[j]);
    let w = if b > a {
        ((s - a) / (b - a)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    nodes[j - 1] + (nodes[j] - nodes[j - 1]) * w
}
