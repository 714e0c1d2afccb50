//! `fastrod simulate`: drive an arm with its actuators and record a strain dataset.
//!
//! ```text
//! fastrod simulate <preset|arm file|setup.toml> [--protocol <name>|--schedule file.csv|.toml]
//!                  [--duration s] [--dt s] [--fps f] [--out dataset.npz] [--exact] [--quiet]
//! ```

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use fastrod_sim::{
    Fidelity, PROTOCOLS, ProgressEvent, Protocol, RunOptions, SimulationSetup, simulate_protocol,
};
use indicatif::{ProgressBar, ProgressStyle};

/// Simulate an arm (PyElastica's Cosserat rod scheme) and write a strain dataset.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The arm: a preset (`br2`, `octopus`), a simulation-setup TOML (one with an `arm` key:
    /// gravity, damping, actuators) or an arm file (clamped, gravity, damper, no actuators).
    pub arm: String,
    /// A built-in protocol: br2 (the published BR2 dataset, 46 runs), br2-cw, br2-ccw, rest.
    /// [default: br2 for an arm with the BR2 chambers, rest otherwise]
    #[arg(long, conflicts_with = "schedule")]
    pub protocol: Option<String>,
    /// A schedule: CSV (`time`, then one column per actuator, e.g. bend,twist_cw,twist_ccw in
    /// psi) or TOML (keyframes per input, one or more `[[run]]`s).
    #[arg(long)]
    pub schedule: Option<PathBuf>,
    /// Duration of every run [s], overriding the protocol's or the schedule's.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Time step [s].
    #[arg(long, default_value_t = 1e-5)]
    pub dt: f64,
    /// Recording rate [Hz] (a frame every ⌊1/(fps·dt)⌋ steps, from t = 0).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// The strain dataset to write.
    #[arg(long, default_value = "dataset.npz")]
    pub out: PathBuf,
    /// Reproduce PyElastica's floating-point operations exactly (slower).
    #[arg(long)]
    pub exact: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs the command.
pub fn run(args: Args) -> Result<()> {
    let setup = SimulationSetup::resolve(&args.arm)?;
    let protocol = match (&args.schedule, &args.protocol) {
        (Some(path), _) => Protocol::from_path(path, args.duration)?,
        (None, name) => {
            let default = if setup.actuator_names() == ["bend", "twist_cw", "twist_ccw"] {
                "br2"
            } else {
                "rest"
            };
            let name = name.as_deref().unwrap_or(default);
            let p = Protocol::named(name, args.duration.unwrap_or(1.0)).with_context(|| {
                format!(
                    "choose --protocol from {} or give --schedule",
                    PROTOCOLS.join(", ")
                )
            })?;
            match args.duration {
                Some(d) => p.with_duration(d),
                None => p,
            }
        }
    };
    let options = RunOptions {
        dt: args.dt,
        fps: args.fps,
        fidelity: if args.exact {
            Fidelity::Exact
        } else {
            Fidelity::Fast
        },
        ..RunOptions::default()
    };
    options.validate()?;
    // fail before simulating, not after (a trial file that is never committed: nothing
    // appears under the output's name until the dataset is complete)
    drop(
        fastrod_io::atomic::AtomicFile::create(&args.out)
            .context("cannot write the dataset there")?,
    );

    let total: u64 = protocol
        .runs
        .iter()
        .map(|r| options.steps(r.duration))
        .sum();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {percent}% {msg} ({per_sec}, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let runs = protocol.runs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    bar.set_message(format!("0/{runs} runs"));
    let progress = |e: ProgressEvent| match e {
        ProgressEvent::Steps(s) => bar.inc(s),
        ProgressEvent::RunFinished { .. } => {
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            bar.set_message(format!("{d}/{runs} runs"));
        }
        _ => {}
    };
    let start = Instant::now();
    let outcome = simulate_protocol(&setup, &protocol, &options, Some(&progress))?;
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    for w in &outcome.warnings {
        eprintln!("warning: {w}");
    }

    let dataset = fastrod::dataset_of_protocol(&setup.arm, &outcome);
    dataset
        .write_npz(&args.out)
        .with_context(|| format!("writing `{}`", args.out.display()))?;

    let steps = outcome.steps();
    println!(
        "{} runs, {} frames, {:.2} simulated s in {wall:.1} s wall: {:.0} steps/s ({} threads) → {}",
        outcome.runs.len(),
        outcome.frame_count(),
        outcome.simulated_seconds(),
        steps as f64 / wall,
        rayon_threads(),
        args.out.display()
    );
    if let Some(r) = outcome.strain_ranges() {
        let names = ["kappa1", "kappa2", "kappa3", "nu1", "nu2", "nu3"];
        for (name, (lo, hi)) in names.iter().zip(r) {
            println!("  {name:>6}: [{lo:+.4e}, {hi:+.4e}]");
        }
    }
    if let Some(e) = outcome.first_error() {
        bail!(
            "{} of {runs} runs failed (the {} finished ones are in `{}`): {e}",
            outcome.failures.len(),
            outcome.runs.len(),
            args.out.display()
        );
    }
    Ok(())
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
