//! Running protocols: one run = rod + model + schedule stepped for a duration, recorded at a
//! fixed rate; a protocol's runs execute in parallel.

use std::time::{Duration, Instant};

use fastrod_core::kinematics::strain_of_posture_into;
use fastrod_core::{Posture, Strain};
use rayon::prelude::*;

use crate::error::{SetupError, SimError};
use crate::protocol::{Protocol, RunSpec};
use crate::rotations::Fidelity;
use crate::setup::SimulationSetup;
use crate::stepper::Stepper;

/// How runs are stepped and recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// Time step \[s\]. (default: `1e-5`, as COBRA and COOMM)
    pub dt: f64,
    /// Recording rate \[Hz\]: a frame every `k = ⌊1/(fps·dt)⌋` steps, including t = 0, as
    /// PyElastica callbacks (`step % k == 0`; 3333 steps at 30 Hz and dt = 1e-5).
    /// (default: `30`)
    pub fps: f64,
    /// A node speed above this means the run exploded [m/s]. (default: `1e3`)
    pub max_speed: f64,
    /// An element angular speed above this means the run exploded [rad/s]. (default: `1e6`)
    pub max_angular_speed: f64,
    /// How the rotation kernels evaluate `sin`, `cos`, `arccos`. (default:
    /// [`Fidelity::Fast`]; `Libm` is PyElastica bit for bit, slower)
    pub fidelity: Fidelity,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            dt: 1e-5,
            fps: 30.0,
            max_speed: 1e3,
            max_angular_speed: 1e6,
            fidelity: Fidelity::Fast,
        }
    }
}

impl RunOptions {
    /// Checks the options.
    ///
    /// # Errors
    /// [`SetupError::Invalid`] naming the option and the fix.
    pub fn validate(&self) -> Result<(), SetupError> {
        if !self.dt.is_finite() || self.dt <= 0.0 {
            return Err(SetupError::invalid(
                "RunOptions::dt",
                format!(
                    "must be a positive time step in seconds (e.g. 1e-5), got {}",
                    self.dt
                ),
            ));
        }
        if !self.fps.is_finite() || self.fps <= 0.0 {
            return Err(SetupError::invalid(
                "RunOptions::fps",
                format!("must be a positive recording rate in Hz, got {}", self.fps),
            ));
        }
        if self.fps * self.dt > 1.0 + 1e-9 {
            return Err(SetupError::invalid(
                "RunOptions::fps",
                format!(
                    "= {} Hz is faster than one frame per step (1/dt = {} Hz); lower `RunOptions::fps` or `RunOptions::dt`",
                    self.fps,
                    1.0 / self.dt
                ),
            ));
        }
        for (field, v) in [
            ("RunOptions::max_speed", self.max_speed),
            ("RunOptions::max_angular_speed", self.max_angular_speed),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(SetupError::invalid(
                    field,
                    format!("must be positive, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// Steps between frames, `⌊1/(fps·dt)⌋` (with a relative 1e-9 allowance so that e.g.
    /// 100 Hz at 1e-5 s gives 1000, not 999).
    #[must_use]
    pub fn record_every(&self) -> u64 {
        let k = 1.0 / (self.fps * self.dt);
        ((k * (1.0 + 1e-9)).floor() as u64).max(1)
    }

    /// Steps of a run of `duration` seconds, `round(duration/dt)`.
    #[must_use]
    pub fn steps(&self, duration: f64) -> u64 {
        (duration / self.dt).round() as u64
    }
}

/// One recorded frame: the pose and its exact strains (docs/conventions.md §2 inverted, not the
/// half-step-old strains of the last force evaluation).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Simulation time \[s\] (PyElastica's accumulated time).
    pub time: f64,
    /// Node positions and element frames (column form).
    pub posture: Posture,
    /// `κ`, `ν` of the posture.
    pub strain: Strain,
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Index of the run in its protocol (the dataset's `run`).
    pub index: usize,
    /// The run's name.
    pub name: String,
    /// Frames at the recording rate, t = 0 first.
    pub frames: Vec<Frame>,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time \[s\].
    pub simulated: f64,
    /// Wall time of the stepping \[s\].
    pub wall: Duration,
}

/// A run that failed.
#[derive(Debug)]
pub struct RunFailure {
    /// Index of the run in its protocol.
    pub index: usize,
    /// What happened.
    pub error: SimError,
}

/// The runs of a protocol: those that finished (in protocol order) and those that failed.
#[derive(Debug)]
pub struct ProtocolOutcome {
    /// Finished runs, by index.
    pub runs: Vec<RunResult>,
    /// Failed runs, by index.
    pub failures: Vec<RunFailure>,
    /// Things said once (e.g. pressures outside an actuator's range, which are clamped).
    pub warnings: Vec<String>,
    /// Wall time of the whole protocol.
    pub wall: Duration,
}

impl ProtocolOutcome {
    /// The first failure's error, if any.
    #[must_use]
    pub fn first_error(&self) -> Option<&SimError> {
        self.failures.first().map(|f| &f.error)
    }

    /// Frames of all finished runs.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.runs.iter().map(|r| r.frames.len()).sum()
    }

    /// Steps of all finished runs.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.runs.iter().map(|r| r.steps).sum()
    }

    /// Simulated time of all finished runs \[s\].
    #[must_use]
    pub fn simulated_seconds(&self) -> f64 {
        self.runs.iter().map(|r| r.simulated).sum()
    }

    /// `(min, max)` of each strain component `κ1, κ2, κ3, ν1, ν2, ν3` over all frames and
    /// grid points (`None` without frames).
    #[must_use]
    pub fn strain_ranges(&self) -> Option<[(f64, f64); 6]> {
        let mut r = [(f64::INFINITY, f64::NEG_INFINITY); 6];
        let mut any = false;
        for f in self.runs.iter().flat_map(|r| &r.frames) {
            any = true;
            for k in &f.strain.kappa {
                for a in 0..3 {
                    r[a] = (r[a].0.min(k[a]), r[a].1.max(k[a]));
                }
            }
            for v in &f.strain.nu {
                for a in 0..3 {
                    r[3 + a] = (r[3 + a].0.min(v[a]), r[3 + a].1.max(v[a]));
                }
            }
        }
        any.then_some(r)
    }
}

/// What a progress callback hears.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ProgressEvent {
    /// Some more steps of some run are done.
    Steps(u64),
    /// A run finished (`ok = false`: it failed).
    RunFinished {
        /// Its index.
        index: usize,
        /// Whether it completed.
        ok: bool,
    },
}

/// A progress callback (called from worker threads).
pub type Progress<'a> = &'a (dyn Fn(ProgressEvent) + Sync);

pub(crate) fn unstable_check(rod: &crate::rod::Rod, options: &RunOptions) -> Option<String> {
    if !rod.pose_is_finite() {
        return Some("the pose holds NaN or infinity".into());
    }
    let (v, w) = rod.max_rates();
    if v.is_nan() || w.is_nan() {
        return Some("the velocities hold NaN or infinity".into());
    }
    if v > options.max_speed {
        return Some(format!("a node moves at {v:.3e} m/s"));
    }
    if w > options.max_angular_speed {
        return Some(format!("an element spins at {w:.3e} rad/s"));
    }
    None
}

/// Simulates one run of a setup: a fresh rod in the rest pose, the schedule evaluated at the
/// start of every step, frames every [`RunOptions::record_every`] steps (t = 0 included).
/// Checks for NaN and exploding velocities at every frame (and at least every 1000 steps).
///
/// # Errors
/// [`SimError::Setup`] if the schedule drives an actuator the setup does not have or the
/// options are invalid; [`SimError::Unstable`] naming run, time and the likely cause.
pub fn simulate_run(
    setup: &SimulationSetup,
    run: &RunSpec,
    index: usize,
    options: &RunOptions,
    progress: Option<Progress<'_>>,
) -> Result<RunResult, SimError> {
    let setup_err = |source| SimError::Setup {
        run: index,
        name: run.name.clone(),
        source,
    };
    options.validate().map_err(setup_err)?;
    if !run.duration.is_finite() || run.duration <= 0.0 {
        return Err(setup_err(SetupError::invalid(
            "duration",
            format!("must be a positive number of seconds, got {}", run.duration),
        )));
    }
    let (mut rod, model) = setup.build();
    let binding = run
        .schedule
        .bind(&model.actuator_names())
        .map_err(setup_err)?;
    let mut stepper = Stepper::new(&rod, &model, options.dt).with_fidelity(options.fidelity);
    let arm = &setup.arm;
    let n = arm.elements();
    let steps = options.steps(run.duration);
    let every = options.record_every();
    let check_every = every.min(1000);
    let mut frames = Vec::with_capacity((steps / every + 1) as usize);
    let mut record = |rod: &crate::rod::Rod, time: f64| {
        let posture = rod.posture();
        let mut strain = Strain::zeros(n);
        strain_of_posture_into(arm, &posture, &mut strain);
        frames.push(Frame {
            time,
            posture,
            strain,
        });
    };
    let mut inputs = vec![0.0; model.actuators.len()];
    let mut t = 0.0_f64;
    record(&rod, t);
    let start = Instant::now();
    let mut reported = 0;
    for step in 1..=steps {
        run.schedule.evaluate_into(&binding, t, &mut inputs);
        t = stepper.step(&mut rod, &model, &inputs, t);
        if step % check_every == 0 || step == steps {
            if let Some(what) = unstable_check(&rod, options) {
                return Err(SimError::Unstable {
                    run: index,
                    name: run.name.clone(),
                    time: t,
                    dt: options.dt,
                    what,
                });
            }
            if let Some(p) = progress {
                p(ProgressEvent::Steps(step - reported));
                reported = step;
            }
        }
        if step % every == 0 {
            record(&rod, t);
        }
    }
    Ok(RunResult {
        index,
        name: run.name.clone(),
        frames,
        steps,
        simulated: t,
        wall: start.elapsed(),
    })
}

/// Simulates every run of a protocol in parallel (rayon), deterministically: the result
/// depends only on the inputs, not on the scheduling. Returns the finished runs and the
/// failed ones; a failure does not stop the other runs.
///
/// # Errors
/// Only for settings that make every run impossible (invalid options, a schedule that drives
/// an actuator the setup does not have); per-run failures are in the outcome.
pub fn simulate_protocol(
    setup: &SimulationSetup,
    protocol: &Protocol,
    options: &RunOptions,
    progress: Option<Progress<'_>>,
) -> Result<ProtocolOutcome, SetupError> {
    options.validate()?;
    let names = setup.actuator_names();
    let mut warnings = Vec::new();
    let (_, model) = setup.build();
    for run in &protocol.runs {
        run.schedule.bind(&names)?;
        if !run.duration.is_finite() || run.duration <= 0.0 {
            return Err(SetupError::invalid(
                format!("duration of run `{}`", run.name),
                format!("must be a positive number of seconds, got {}", run.duration),
            ));
        }
    }
    // pressures outside an actuator's range: clamped, said once per actuator
    for a in &model.actuators {
        let (lo, hi) = a.input_range();
        let mut seen = (f64::INFINITY, f64::NEG_INFINITY);
        for run in &protocol.runs {
            if let Some(s) = run.schedule.signal(a.name()) {
                let (l, h) = s.range();
                seen = (seen.0.min(l), seen.1.max(h));
            }
        }
        if seen.0 < lo || seen.1 > hi {
            warnings.push(format!(
                "input `{}` ranges over [{}, {}] {unit} but the actuator takes [{lo}, {hi}] {unit}; values outside are clamped",
                a.name(),
                seen.0,
                seen.1,
                unit = a.input_unit()
            ));
        }
    }
    let start = Instant::now();
    // one run per task, so that the runs are shared out one at a time (see
    // `simulate_reaches`)
    let results: Vec<Result<RunResult, SimError>> = protocol
        .runs
        .par_iter()
        .with_max_len(1)
        .enumerate()
        .map(|(i, run)| {
            let r = simulate_run(setup, run, i, options, progress);
            if let Some(p) = progress {
                p(ProgressEvent::RunFinished {
                    index: i,
                    ok: r.is_ok(),
                });
            }
            r
        })
        .collect();
    let mut outcome = ProtocolOutcome {
        runs: Vec::new(),
        failures: Vec::new(),
        warnings,
        wall: Duration::ZERO,
    };
    for (index, r) in results.into_iter().enumerate() {
        match r {
            Ok(run) => outcome.runs.push(run),
            Err(error) => outcome.failures.push(RunFailure { index, error }),
        }
    }
    outcome.wall = start.elapsed();
    Ok(outcome)
}
