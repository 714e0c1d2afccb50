//! PyElastica's discrete Cosserat rod in Rust: the simulator that drives an arm with its
//! actuators and records strain trajectories (the dataset the strain basis is fitted to).
//!
//! # Brief overview
//!
//! A [`Rod`] holds the state on PyElastica's staggered grid (node positions and velocities,
//! element directors and angular velocities) and the constants of an
//! [`Arm`](fastrod_core::Arm). A [`Model`] says what acts on it: the [`OneEndFixed`] clamp,
//! [`Forcing`]s ([`Gravity`], [`EndpointForces`], [`UniformTorques`]), [`Damping`]s and
//! [`Actuator`]s, which add internal stresses (the BR2 arm's [`FreeChamber`]s). A
//! [`Stepper`] advances the rod by PyElastica 1.0's position-Verlet step, operation by
//! operation (docs/models.md §3), so that its results agree with PyElastica's to round-off.
//!
//! The octopus arm of COOMM adds [`MuscleGroup`]s (13 muscles in 7 groups, internal
//! stresses like the chambers', [`octopus_muscle_groups`]) and [`WaterDrag`]; its
//! [`EnergyShapingController`] computes the static activations for a target, and
//! [`simulate_reach`] / [`simulate_reaches`] run COOMM's reaching protocol (`reach27`,
//! `reach64`, or any [`ReachSpec`]).
//!
//! On top of that: a [`Schedule`] gives the actuator inputs as functions of time, a
//! [`Protocol`] is a list of runs (the built-in `br2` protocol reproduces the published BR2
//! dataset's 46 runs), and [`simulate_protocol`] executes the runs in parallel and records
//! frames (posture and its exact strains) at a fixed rate. A [`SimulationSetup`] (a preset
//! or a TOML file) builds the rod and model for an arm.
//!
//! Layer: above `fastrod-core` only (no file format, no other algorithm crate); progress
//! goes to a callback ([`ProgressEvent`]).
//!
//! ```
//! use fastrod_sim::{Protocol, RunOptions, Schedule, SimulationSetup, simulate_protocol};
//!
//! let setup = SimulationSetup::preset("br2").unwrap();
//! // 30 psi in the bending chamber, ramped over 50 ms, 0.1 s in all, 100 frames per second
//! let schedule = Schedule::from_keyframes(&[("bend", vec![(0.0, 0.0), (0.05, 30.0)])]);
//! let protocol = Protocol::single("bend", schedule, 0.1);
//! let options = RunOptions { fps: 100.0, ..RunOptions::default() };
//! let outcome = simulate_protocol(&setup, &protocol, &options, None).unwrap();
//! let run = &outcome.runs[0];
//! assert_eq!(run.frames.len(), 11); // t = 0, 10 ms, …, 100 ms
//! let tip = run.frames.last().unwrap().posture.tip();
//! assert!(tip[0] > 0.01); // the bending chamber curls the arm toward +d1 = +x
//! ```
#![deny(missing_docs)]

pub mod actuators;
mod boundary;
pub mod controller;
mod damping;
mod error;
mod fast;
mod forcing;
pub mod internal_forces;
mod model;
pub mod operators;
mod protocol;
mod reach;
mod rod;
pub mod rotations;
mod run;
mod schedule;
mod setup;
mod simd;
mod stepper;
mod testbed;

pub use actuators::{
    Actuator, BR2_MAX_PRESSURE_PSI, FreeChamber, InternalStress, Muscle, MuscleGeometry,
    MuscleGroup, MuscleKind, OCTOPUS_MUSCLE_GROUPS, UniformInternalCouple, br2_chambers,
    force_length_weight, octopus_muscle_groups,
};
pub use boundary::OneEndFixed;
pub use controller::{
    ControllerOptions, ControllerResult, CoommQuirks, EnergyShapingController, StaticRod,
    TargetPose,
};
pub use damping::{Damping, PerElement};
pub use error::{SetupError, SimError};
pub use forcing::{
    EndpointForces, ExternalLoads, Forcing, Gravity, SEA_WATER_DENSITY, UniformTorques, WaterDrag,
};
pub use model::Model;
pub use protocol::{PROTOCOLS, Protocol, RunSpec};
pub use reach::{
    REACH_PROTOCOLS, REACH27_INDICES, ReachOptions, ReachOutcome, ReachResult, ReachSpec,
    grid_target, out_of_reach, simulate_reach, simulate_reaches, target_pose,
};
pub use rod::{Rod, RodFields};
pub use rotations::Fidelity;
pub use run::{
    Frame, Progress, ProgressEvent, ProtocolOutcome, RunFailure, RunOptions, RunResult,
    simulate_protocol, simulate_run,
};
pub use schedule::{Schedule, Signal};
pub use setup::{
    ActuatorSpec, DragSpec, EndpointForceSpec, SETUP_PRESETS, SimulationSetup, SimulationSpec,
};
pub use stepper::Stepper;
pub use testbed::{
    BR2_INFERENCE_CYCLE, BR2_INFERENCE_POSTURES, br2_inference_protocol, br2_inference_schedule,
};
