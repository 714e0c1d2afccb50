//! `fastrod`: the command line over the fastrod libraries.
//!
//! Each subcommand lives in `cmd/<name>.rs` as a `clap::Args` struct and a `run` function
//! that loads its inputs, calls one library function and writes its outputs.

use std::io::Write;
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Subcommand};

mod cmd;

/// Real-time reconstruction of soft continuum arms (Cosserat rods) from a few noisy marker
/// poses.
#[derive(clap::Parser)]
#[command(name = "fastrod", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in arms or show one, with its derived quantities.
    #[command(subcommand)]
    Arm(cmd::arm::ArmCommand),
    /// Integrate a strain dataset and write its marker poses (with optional noise).
    Markers(cmd::markers::Args),
    /// Simulate an arm with its actuators (PyElastica's Cosserat rod) and record a strain
    /// dataset.
    Simulate(cmd::simulate::Args),
    /// The built-in BR2 arm end to end: simulate, reduce, sample, train, reconstruct a
    /// held-out trajectory; files, report and figures in one folder.
    Demo(cmd::demo::Args),
    /// Reduce a strain dataset to a PCA basis per free strain component.
    Reduce(cmd::reduce::Args),
    /// Draw a training set of noisy marker poses from a basis.
    Sample(cmd::sample::Args),
    /// Train the network on the reconstruction objective J (no labels).
    Train(cmd::train::Args),
    /// Reconstruct a marker recording: network (nn), network + refinement (nn+lm),
    /// Levenberg–Marquardt in a basis (lm) or on the full strain (lm-full), or the
    /// forward–backward baseline (fb).
    Reconstruct(cmd::reconstruct::Args),
    /// Import a motion-capture export (Vicon, Motive, C3D, plain CSV) through a marker map
    /// into a marker recording in the arm's frame.
    Import(cmd::import::Args),
    /// Calibrate a marker map from a rest recording of the straight arm.
    Calibrate(cmd::calibrate::Args),
    /// Reconstruct a live marker stream (UDP or stdin JSON frames, or ROS 2 topics) in
    /// real time: publish the posture and strains, log every served frame.
    Live(Box<cmd::live::Args>),
    /// Publish a marker recording as a motion-capture system would (UDP, stdout, ROS 2),
    /// with faults on request.
    Replay(Box<cmd::replay::Args>),
    /// Benchmarks: `fastrod bench reconstruct` compares the solvers on a recording.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Show files in 3-D: one offline HTML page (orbit, timeline, strains, errors), or
    /// PNG/SVG snapshots of chosen frames.
    View(cmd::view::Args),
}

/// Every option that takes a value accepts a negative number as that value
/// (`--noise-position -0.1` is a value to check, not an unknown flag `-0`).
fn negative_numbers(cmd: clap::Command) -> clap::Command {
    cmd.mut_args(|a| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    })
    .mut_subcommands(negative_numbers)
}

/// Whether `s` is a negative number in any notation (`-1`, `-0.5`, `-1e-5`, `-.5E3`).
fn is_negative_number(s: &str) -> bool {
    s.starts_with('-') && s.len() > 1 && s[1..].parse::<f64>().is_ok_and(f64::is_finite)
}

/// The command line with `--option -1e-5` written `--option=-1e-5`: clap takes `-1` and
/// `-0.5` as values of options (see [`negative_numbers`]) but not exponent notation.
fn joined_negative_values(
    args: impl Iterator<Item = std::ffi::OsString>,
) -> Vec<std::ffi::OsString> {
    let mut out: Vec<std::ffi::OsString> = Vec::new();
    for a in args {
        if let (Some(s), Some(prev)) = (a.to_str(), out.last().and_then(|p| p.to_str()))
            && is_negative_number(s)
            && prev.starts_with("--")
            && prev.len() > 2
            && !prev.contains('=')
        {
            let joined = format!("{prev}={s}");
            *out.last_mut().expect("checked") = joined.into();
            continue;
        }
        out.push(a);
    }
    out
}

/// The error and its causes, each said once: `cannot read x: cannot access x: No such
/// file` rather than repeating a cause that a message already quotes.
fn message(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

fn main() -> ExitCode {
    let matches = negative_numbers(Cli::command())
        .get_matches_from(joined_negative_values(std::env::args_os()));
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    let result = match cli.command {
        Command::Arm(c) => cmd::arm::run(c),
        Command::Markers(a) => cmd::markers::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Reduce(a) => cmd::reduce::run(a),
        Command::Sample(a) => cmd::sample::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Reconstruct(a) => cmd::reconstruct::run(a),
        Command::Import(a) => cmd::import::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Live(a) => cmd::live::run(*a),
        Command::Replay(a) => cmd::replay::run(*a),
        Command::Bench(c) => cmd::bench::run(c),
        Command::View(a) => cmd::view::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // a closed pipe (`fastrod arm show br2 | head`) is not a failure
            if err.chain().any(|e| {
                e.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return ExitCode::SUCCESS;
            }
            // the libraries name their settings, the user typed flags
            let message = cmd::flags::in_cli_terms(&message(&err));
            let _ = writeln!(std::io::stderr(), "error: {message}");
            ExitCode::from(2)
        }
    }
}
