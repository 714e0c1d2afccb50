//! The octopus reaching protocol (`tixianw/COOMM`, `examples/icra_data_collect/run_simulation.py`
//! and `set_environment.py`; docs/models.md §2.4): per target, the energy-shaping controller's
//! static activations, then the dynamic run with the activations ramped in, stopped when the
//! arm touches the target.

use std::time::{Duration, Instant};

use fastrod_core::kinematics::strain_of_posture_into;
use fastrod_core::{Strain, Vec3};
use rayon::prelude::*;

use crate::controller::{ControllerOptions, EnergyShapingController, TargetPose};
use crate::error::{SetupError, SimError};
use crate::run::{Frame, Progress, ProgressEvent, RunOptions, RunResult};
use crate::setup::SimulationSetup;
use crate::stepper::Stepper;

/// Names of the built-in reaching protocols.
pub const REACH_PROTOCOLS: &[&str] = &["reach27", "reach64"];

/// The grid indices of the publication's 27 targets: those of the 64-target grid with every
/// coordinate above 0.3 L, i.e. in `W = [0.6 L, 1.2 L]³` (COOMM's `indices_in_corner`).
pub const REACH27_INDICES: [usize; 27] = [
    21, 22, 23, 25, 26, 27, 29, 30, 31, 37, 38, 39, 41, 42, 43, 45, 46, 47, 53, 54, 55, 57, 58, 59,
    61, 62, 63,
];

/// Target `idx` of COOMM's grid for an arm of length `length`:
/// `x* = 0.3·(i, j, k)·L` with `i, j, k ∈ {1, …, 4}` and `idx = 16(i−1) + 4(j−1) + (k−1)`.
///
/// # Panics
/// If `idx ≥ 64`.
#[must_use]
pub fn grid_target(idx: usize, length: f64) -> Vec3 {
    assert!(idx < 64, "the grid has 64 targets, got index {idx}");
    let (i, j, k) = (idx / 16 + 1, (idx / 4) % 4 + 1, idx % 4 + 1);
    // COOMM: np.array([0.3*i*L, 0.3*j*L, 0.3*k*L])
    Vec3::new(
        0.3 * i as f64 * length,
        0.3 * j as f64 * length,
        0.3 * k as f64 * length,
    )
}

/// One reach: a target position, and its grid index if it has one.
#[derive(Clone, Debug, PartialEq)]
pub struct ReachSpec {
    /// A short description (`target 21 (0.12, 0.12, 0.12) m`).
    pub name: String,
    /// The target position `x*` \[m\].
    pub target: Vec3,
    /// Index in COOMM's 64-target grid, if the target is a grid point.
    pub grid_index: Option<usize>,
}

impl ReachSpec {
    /// The reach to grid target `idx` of an arm of length `length`.
    #[must_use]
    pub fn grid(idx: usize, length: f64) -> ReachSpec {
        let x = grid_target(idx, length);
        ReachSpec {
            name: format!("target {idx} ({:.3}, {:.3}, {:.3}) m", x[0], x[1], x[2]),
            target: x,
            grid_index: Some(idx),
        }
    }

    /// A reach to any point.
    #[must_use]
    pub fn point(target: Vec3) -> ReachSpec {
        ReachSpec {
            name: format!(
                "target ({:.4}, {:.4}, {:.4}) m",
                target[0], target[1], target[2]
            ),
            target,
            grid_index: None,
        }
    }

    /// The reaches of a built-in protocol: `reach27` (the publication's 27 targets in
    /// `[0.6 L, 1.2 L]³`) or `reach64` (the whole grid).
    ///
    /// # Errors
    /// [`SetupError::UnknownProtocol`] listing the names.
    pub fn protocol(name: &str, length: f64) -> Result<Vec<ReachSpec>, SetupError> {
        match name {
            "reach27" => Ok(REACH27_INDICES
                .iter()
                .map(|&i| ReachSpec::grid(i, length))
                .collect()),
            "reach64" => Ok((0..64).map(|i| ReachSpec::grid(i, length)).collect()),
            _ => Err(SetupError::UnknownProtocol {
                name: name.into(),
                known: REACH_PROTOCOLS.join(", "),
            }),
        }
    }
}

/// How reaches are run (COOMM's `run_simulation.py` by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReachOptions {
    /// Time step, recording rate, stability limits, arithmetic (default: 1e-5 s, 30 Hz).
    pub run: RunOptions,
    /// Time limit of a reach \[s\]. (default: `15.0001`, COOMM's `final_time`)
    pub final_time: f64,
    /// The run stops after the first step in which a node is closer than this to the
    /// target \[m\]. (default: `0.006`, the target sphere's radius)
    pub target_radius: f64,
    /// The activations ramp in as `min(1, t/ramp_time)·a*` \[s\]. (default: `1`)
    pub ramp_time: f64,
    /// Steps between activation updates (COOMM's 500 Hz controller). (default: `200`)
    pub activation_every: u64,
    /// The controller's settings.
    pub controller: ControllerOptions,
}

impl Default for ReachOptions {
    fn default() -> Self {
        ReachOptions {
            run: RunOptions::default(),
            final_time: 15.0001,
            target_radius: 0.006,
            ramp_time: 1.0,
            activation_every: 200,
            controller: ControllerOptions::default(),
        }
    }
}

impl ReachOptions {
    /// Checks the options.
    ///
    /// # Errors
    /// [`SetupError::Invalid`] naming the option and the fix.
    pub fn validate(&self) -> Result<(), SetupError> {
        self.run.validate()?;
        let positive = |field: &str, v: f64, unit: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SetupError::invalid(
                    field,
                    format!("must be a positive {unit}, got {v}"),
                ))
            }
        };
        positive("duration", self.final_time, "number of seconds")?;
        positive("target_radius", self.target_radius, "distance in metres")?;
        positive("ramp_time", self.ramp_time, "number of seconds")?;
        if self.activation_every == 0 {
            return Err(SetupError::invalid(
                "activation_every",
                "must be at least 1 step",
            ));
        }
        let c = &self.controller;
        positive("controller.stepsize", c.stepsize, "step size")?;
        if !c.activation_diff_tolerance.is_finite() || c.activation_diff_tolerance < 0.0 {
            return Err(SetupError::invalid(
                "controller.activation_diff_tolerance",
                format!("must be ≥ 0, got {}", c.activation_diff_tolerance),
            ));
        }
        Ok(())
    }
}

/// A finished reach: the recorded run and what the controller and the run found.
#[derive(Clone, Debug)]
pub struct ReachResult {
    /// The recorded frames (30 Hz from t = 0 until the stop) and timings.
    pub run: RunResult,
    /// The reach asked for.
    pub spec: ReachSpec,
    /// The controller's activations per group (the setup's group order) and element.
    pub activations: Vec<Vec<f64>>,
    /// The groups' names, in that order.
    pub groups: Vec<String>,
    /// Controller iterations.
    pub controller_iterations: usize,
    /// Whether the controller converged within its iteration limit.
    pub controller_converged: bool,
    /// Tip of the controller's static rod \[m\].
    pub static_tip: Vec3,
    /// Wall time of the controller.
    pub controller_wall: Duration,
    /// Whether a node came within the target radius.
    pub reached: bool,
    /// When it did \[s\] (the run stopped then).
    pub reach_time: Option<f64>,
    /// Smallest node–target distance over the run \[m\].
    pub min_distance: f64,
}

/// The controller's target pose for `target` on the arm of `setup` (COOMM's frame,
/// [`TargetPose::coomm`], from the rest arm's base and tip).
///
/// # Errors
/// [`SetupError::Invalid`] if the target is not finite, or lies on the rest arm's axis
/// (where COOMM's frame is undefined).
pub fn target_pose(
    setup: &SimulationSetup,
    target: Vec3,
    options: &ControllerOptions,
) -> Result<TargetPose, SetupError> {
    if !target.is_finite() {
        return Err(SetupError::invalid(
            "target",
            format!(
                "must be three finite coordinates in metres, got ({}, {}, {})",
                target[0], target[1], target[2]
            ),
        ));
    }
    let (rod, _) = setup.build();
    let n = rod.elements();
    TargetPose::coomm(
        target,
        rod.position[0],
        rod.position[n],
        options.quirks.unnormalised_target_frame,
    )
    .ok_or_else(|| {
        SetupError::invalid(
            "target",
            format!(
                "({}, {}, {}) m lies on the rest arm's axis, where the controller's target frame is undefined; move it off the line through base and tip",
                target[0], target[1], target[2]
            ),
        )
    })
}

/// Whether the arm of `setup` cannot reach `target` at all: farther from the base than
/// `1.2 L + r` (the arm stretches by a few per cent at most, and a node has to come within
/// the target radius `r`). `Some(message)` if so.
#[must_use]
pub fn out_of_reach(setup: &SimulationSetup, target: Vec3, target_radius: f64) -> Option<String> {
    let base = setup.arm.base().position;
    let d = (target - base).norm();
    let l = setup.arm.length();
    (d > 1.2 * l + target_radius).then(|| {
        format!(
            "target ({:.4}, {:.4}, {:.4}) m is {:.4} m from the base, beyond the arm's reach (length {l} m): it cannot be reached; the run goes to the time limit",
            target[0], target[1], target[2], d
        )
    })
}

/// One reach (COOMM's `run_simulation.main`): the controller on the rest arm, then a fresh
/// arm stepped with activations `min(1, t/ramp)·a*` updated every `activation_every`
/// steps, recorded at the frame rate from t = 0, until a node is within the target radius
/// (checked after every step) or the time limit.
///
/// # Errors
/// [`SimError::Setup`] for a setup without muscle groups or a target the controller cannot
/// take; [`SimError::Unstable`] if the run blows up.
pub fn simulate_reach(
    setup: &SimulationSetup,
    spec: &ReachSpec,
    index: usize,
    options: &ReachOptions,
    progress: Option<Progress<'_>>,
) -> Result<ReachResult, SimError> {
    let setup_err = |source| SimError::Setup {
        run: index,
        name: spec.name.clone(),
        source,
    };
    options.validate().map_err(setup_err)?;
    let (mut rod, mut model) = setup.build();
    let groups: Vec<_> = model.muscle_groups().into_iter().cloned().collect();
    if groups.is_empty() {
        return Err(setup_err(SetupError::invalid(
            "arm",
            format!(
                "`{}` has no muscle groups; reaches need the octopus muscles (setup `octopus`, or `[[actuator]] kind = \"octopus_muscles\"`)",
                setup.arm.name()
            ),
        )));
    }
    let pose = target_pose(setup, spec.target, &options.controller).map_err(setup_err)?;
    let t0 = Instant::now();
    let mut controller = EnergyShapingController::new(&rod, &groups, pose, options.controller);
    let c = controller.run();
    let controller_wall = t0.elapsed();
    for (g, a) in groups.iter().zip(&c.activations) {
        let group = model
            .muscle_group_mut(&g.name)
            .expect("the model has its groups");
        group.set_activation(a);
    }
    // every actuator that is a muscle group is driven by the ramp, the rest stay at 0
    let driven: Vec<bool> = model
        .actuators
        .iter()
        .map(|a| a.as_muscle_group().is_some())
        .collect();

    let run = &options.run;
    let mut stepper = Stepper::new(&rod, &model, run.dt).with_fidelity(run.fidelity);
    let arm = &setup.arm;
    let n = arm.elements();
    let steps = run.steps(options.final_time);
    let every = run.record_every();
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
    let target = spec.target;
    let r2 = options.target_radius * options.target_radius;
    let min_distance2 = |rod: &crate::rod::Rod| {
        rod.position
            .iter()
            .map(|x| (*x - target).norm_squared())
            .fold(f64::INFINITY, f64::min)
    };
    let mut closest = min_distance2(&rod);
    let mut inputs = vec![0.0; model.actuators.len()];
    let mut t = 0.0_f64;
    record(&rod, t);
    let start = Instant::now();
    let mut reported = 0;
    let mut reach_time = None;
    let mut taken = 0;
    for step in 0..steps {
        if step % options.activation_every == 0 {
            let u = (t / options.ramp_time).min(1.0);
            for (i, d) in inputs.iter_mut().zip(&driven) {
                *i = if *d { u } else { 0.0 };
            }
        }
        t = stepper.step(&mut rod, &model, &inputs, t);
        taken = step + 1;
        let d2 = min_distance2(&rod);
        closest = closest.min(d2);
        if taken % check_every == 0 || taken == steps {
            if let Some(what) = crate::run::unstable_check(&rod, run) {
                return Err(SimError::Unstable {
                    run: index,
                    name: spec.name.clone(),
                    time: t,
                    dt: run.dt,
                    what,
                });
            }
            if let Some(p) = progress {
                p(ProgressEvent::Steps(taken - reported));
                reported = taken;
            }
        }
        if taken % every == 0 {
            record(&rod, t);
        }
        if d2 < r2 {
            reach_time = Some(t);
            break;
        }
    }
    if let Some(p) = progress {
        // an early stop skips the rest of the run's steps
        p(ProgressEvent::Steps(steps - reported));
    }
    Ok(ReachResult {
        run: RunResult {
            index,
            name: spec.name.clone(),
            frames,
            steps: taken,
            simulated: t,
            wall: start.elapsed(),
        },
        spec: spec.clone(),
        groups: groups.iter().map(|g| g.name.clone()).collect(),
        activations: c.activations,
        controller_iterations: c.iterations,
        controller_converged: c.converged,
        static_tip: c.static_tip,
        controller_wall,
        reached: reach_time.is_some(),
        reach_time,
        min_distance: closest.sqrt(),
    })
}

/// The reaches of a protocol.
#[derive(Debug)]
pub struct ReachOutcome {
    /// Finished reaches, in protocol order (reached or not).
    pub reaches: Vec<ReachResult>,
    /// Reaches that failed (unstable, or a target the controller cannot take).
    pub failures: Vec<crate::run::RunFailure>,
    /// Things said once (targets out of reach, …).
    pub warnings: Vec<String>,
    /// Wall time of the whole protocol.
    pub wall: Duration,
}

impl ReachOutcome {
    /// The reaches that did not touch their target.
    #[must_use]
    pub fn unreached(&self) -> Vec<&ReachResult> {
        self.reaches.iter().filter(|r| !r.reached).collect()
    }
}

/// Runs reaches in parallel (rayon), deterministically; a failed or unreachable reach does
/// not stop the others.
///
/// # Errors
/// Only for settings that make every reach impossible (invalid options, a setup without
/// muscles).
pub fn simulate_reaches(
    setup: &SimulationSetup,
    reaches: &[ReachSpec],
    options: &ReachOptions,
    progress: Option<Progress<'_>>,
) -> Result<ReachOutcome, SetupError> {
    options.validate()?;
    let (_, model) = setup.build();
    if model.muscle_groups().is_empty() {
        return Err(SetupError::invalid(
            "arm",
            format!(
                "`{}` has no muscle groups; reaches need the octopus muscles (setup `octopus`)",
                setup.arm.name()
            ),
        ));
    }
    let warnings = reaches
        .iter()
        .filter_map(|r| out_of_reach(setup, r.target, options.target_radius))
        .collect();
    let start = Instant::now();
    // one reach per task (`with_max_len(1)`): rayon's default leaves of several reaches
    // left one thread alone with the last of them, ending 27 reaches on 2 threads a whole
    // reach (~20 s) later than taking them one at a time does
    let results: Vec<Result<ReachResult, SimError>> = reaches
        .par_iter()
        .with_max_len(1)
        .enumerate()
        .map(|(i, spec)| {
            let r = simulate_reach(setup, spec, i, options, progress);
            if let Some(p) = progress {
                p(ProgressEvent::RunFinished {
                    index: i,
                    ok: r.is_ok(),
                });
            }
            r
        })
        .collect();
    let mut outcome = ReachOutcome {
        reaches: Vec::new(),
        failures: Vec::new(),
        warnings,
        wall: Duration::ZERO,
    };
    for (index, r) in results.into_iter().enumerate() {
        match r {
            Ok(run) => outcome.reaches.push(run),
            Err(error) => outcome
                .failures
                .push(crate::run::RunFailure { index, error }),
        }
    }
    outcome.wall = start.elapsed();
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_and_protocols() {
        let x = grid_target(21, 0.2);
        assert!((x - Vec3::new(0.12, 0.12, 0.12)).max_abs() < 1e-15);
        assert_eq!(
            grid_target(0, 0.2),
            Vec3::new(0.3 * 0.2, 0.3 * 0.2, 0.3 * 0.2)
        );
        let p = ReachSpec::protocol("reach27", 0.2).unwrap();
        assert_eq!(p.len(), 27);
        // every target of reach27 is inside W = [0.6 L, 1.2 L]³, every other grid point not
        for i in 0..64 {
            let x = grid_target(i, 0.2);
            let inside = (0..3).all(|a| x[a] > 0.3 * 0.2 + 1e-12);
            assert_eq!(inside, REACH27_INDICES.contains(&i), "index {i}");
        }
        assert_eq!(ReachSpec::protocol("reach64", 0.2).unwrap().len(), 64);
        let e = ReachSpec::protocol("reach99", 0.2).unwrap_err().to_string();
        assert!(e.contains("reach27") && e.contains("reach64"), "{e}");
    }
}
