//! Errors of the simulator: bad settings ([`SetupError`]) and failed runs ([`SimError`]).

use fastrod_core::ArmError;
use thiserror::Error;

/// Why a simulation could not be set up: a bad setting, schedule, protocol or file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SetupError {
    /// A setting holds a value that cannot work.
    #[error("`{field}` {problem}")]
    Invalid {
        /// The setting, as written in the file or in the API (`RunOptions::fps`; a command
        /// line maps it to its flag).
        field: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// The arm could not be resolved or is invalid.
    #[error(transparent)]
    Arm(#[from] ArmError),
    /// A file could not be read.
    #[error("cannot read `{path}`: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error of the file system.
        source: std::io::Error,
    },
    /// A TOML file does not parse as what it should be.
    #[error("`{path}` is not a valid {what}: {message}")]
    Toml {
        /// The file.
        path: String,
        /// What it should have been (a simulation setup, a schedule).
        what: &'static str,
        /// The parser's message.
        message: String,
    },
    /// A schedule table (CSV) or keyframe list is malformed.
    #[error("schedule {source_name}: {problem}")]
    Schedule {
        /// Where the schedule came from (a file and line, or a signal name).
        source_name: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// No built-in protocol of that name.
    #[error("unknown protocol `{name}`: the built-in protocols are {known}")]
    UnknownProtocol {
        /// The name asked for.
        name: String,
        /// The names there are, comma-separated.
        known: String,
    },
}

impl SetupError {
    pub(crate) fn invalid(field: impl Into<String>, problem: impl Into<String>) -> SetupError {
        SetupError::Invalid {
            field: field.into(),
            problem: problem.into(),
        }
    }

    pub(crate) fn schedule(source: impl Into<String>, problem: impl Into<String>) -> SetupError {
        SetupError::Schedule {
            source_name: source.into(),
            problem: problem.into(),
        }
    }
}

/// Why a run failed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// The state stopped being finite or its velocities exploded.
    #[error(
        "run {run} (`{name}`) went unstable by t = {time:.5} s ({what}); dt too large? (dt = {dt:e} s: try a smaller `RunOptions::dt`)"
    )]
    Unstable {
        /// Index of the run in its protocol.
        run: usize,
        /// Name of the run.
        name: String,
        /// Simulation time at which it was detected \[s\].
        time: f64,
        /// The time step \[s\].
        dt: f64,
        /// What was seen (NaN, the speed reached).
        what: String,
    },
    /// The run's schedule does not fit the setup's actuators.
    #[error("run {run} (`{name}`): {source}")]
    Setup {
        /// Index of the run.
        run: usize,
        /// Name of the run.
        name: String,
        /// The problem.
        source: SetupError,
    },
}
