//! `fastrod`: the command line over the fastrod libraries.
//!
//! Each subcommand lives in `cmd/<name>.rs` as a `clap::Args` struct and a `run` function
//! that loads its inputs, calls one library function and writes its outputs.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

/// Real-time reconstruction of soft continuum arms (Cosserat rods) from a few noisy marker
/// poses.
#[derive(Parser)]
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
    /// Benchmarks: `fastrod bench reconstruct` compares the solvers on a recording.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Arm(c) => cmd::arm::run(c),
        Command::Markers(a) => cmd::markers::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Reduce(a) => cmd::reduce::run(a),
        Command::Sample(a) => cmd::sample::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Reconstruct(a) => cmd::reconstruct::run(a),
        Command::Bench(c) => cmd::bench::run(c),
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
            let message = cmd::flags::in_cli_terms(&format!("{err:#}"));
            let _ = writeln!(std::io::stderr(), "error: {message}");
            ExitCode::from(2)
        }
    }
}
