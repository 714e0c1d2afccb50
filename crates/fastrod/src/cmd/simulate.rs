//! `fastrod simulate`: drive an arm with its actuators and record a strain dataset.
//!
//! ```text
//! fastrod simulate <preset|arm file|setup.toml> [--protocol <name>|--schedule file.csv|.toml]
//!                  [--duration s] [--dt s] [--fps f] [--out dataset.npz] [--exact] [--quiet]
//! fastrod simulate octopus [--protocol reach27|reach64 | --target X,Y,Z] [--duration s] …
//! ```

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use fastrod_core::Vec3;
use fastrod_sim::{
    ActuatorSpec, ControllerOptions, CoommQuirks, Fidelity, PROTOCOLS, ProgressEvent, Protocol,
    REACH_PROTOCOLS, ReachOptions, ReachSpec, RunOptions, SimulationSetup, simulate_protocol,
    simulate_reaches,
};
use indicatif::{ProgressBar, ProgressStyle};

/// Simulate an arm (PyElastica's Cosserat rod scheme) and write a strain dataset.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The arm: a preset (`br2`, `octopus`), a simulation-setup TOML (one with an `arm` key:
    /// gravity, damping, actuators) or an arm file (clamped, gravity, damper, no actuators).
    pub arm: String,
    /// A built-in protocol: br2 (the published BR2 dataset, 46 runs), br2-cw, br2-ccw, rest;
    /// for the octopus arm reach27 (the publication's 27 reaching targets in
    /// [0.6 L, 1.2 L]³) and reach64 (COOMM's whole grid).
    /// [default: br2 for an arm with the BR2 chambers, reach27 for the octopus muscles, rest
    /// otherwise]
    #[arg(long, conflicts_with = "schedule")]
    pub protocol: Option<String>,
    /// One reach of the octopus arm to the target `X,Y,Z` [m]: the energy-shaping
    /// controller, then the dynamic run until a node is within 6 mm or the time limit.
    #[arg(long, conflicts_with_all = ["schedule", "protocol"], allow_hyphen_values = true)]
    pub target: Option<String>,
    /// The controller's COOMM quirks (they decide its iteration count): `coomm` (COOMM's
    /// code) or `none` (the method as written).
    #[arg(long, default_value = "coomm")]
    pub controller_quirks: String,
    /// A schedule: CSV (`time`, then one column per actuator, e.g. bend,twist_cw,twist_ccw in
    /// psi) or TOML (keyframes per input, one or more `[[run]]`s).
    #[arg(long)]
    pub schedule: Option<PathBuf>,
    /// Duration of every run [s], overriding the protocol's or the schedule's (a reach's time
    /// limit: 15.0001 s by default, COOMM's).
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

/// `X,Y,Z` in metres.
fn parse_target(text: &str) -> Result<Vec3> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let values: Option<Vec<f64>> = parts.iter().map(|p| p.parse::<f64>().ok()).collect();
    let Some(v) = values.filter(|v| v.len() == 3) else {
        bail!(
            "--target expects three coordinates in metres, `X,Y,Z` (e.g. 0.12,0.12,0.12), got `{text}`"
        );
    };
    if v.iter().any(|x| !x.is_finite()) {
        bail!("--target `{text}` holds NaN or infinity; give three finite coordinates in metres");
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

fn all_protocols() -> String {
    PROTOCOLS
        .iter()
        .chain(REACH_PROTOCOLS)
        .copied()
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs the command.
pub fn run(args: Args) -> Result<()> {
    let arm_path = std::path::Path::new(&args.arm);
    if arm_path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
    {
        bail!(
            "`{}` is a CSV file, which simulate reads as a schedule, not as an arm: pass the arm first and the schedule with --schedule (fastrod simulate br2 --schedule {})",
            args.arm,
            args.arm
        );
    }
    let mut inputs: Vec<&std::path::Path> = Vec::new();
    if arm_path.is_file() {
        inputs.push(arm_path);
    }
    inputs.extend(args.schedule.as_deref());
    super::distinct(&args.out, &inputs)?;
    let setup = SimulationSetup::resolve(&args.arm)?;
    let muscles = setup
        .spec
        .actuators
        .iter()
        .any(|a| matches!(a, ActuatorSpec::OctopusMuscles));
    let reach_protocol = args
        .protocol
        .as_deref()
        .is_some_and(|p| REACH_PROTOCOLS.contains(&p));
    if args.target.is_some()
        || reach_protocol
        || (muscles && args.protocol.is_none() && args.schedule.is_none())
    {
        return run_reaches(&args, &setup);
    }
    let protocol = match (&args.schedule, &args.protocol) {
        (Some(path), _) => Protocol::from_path(path, args.duration)?,
        (None, name) => {
            let default = if setup.actuator_names() == ["bend", "twist_cw", "twist_ccw"] {
                "br2"
            } else {
                "rest"
            };
            let name = name.as_deref().unwrap_or(default);
            let Some(p) = Protocol::builtin(name, args.duration.unwrap_or(1.0)) else {
                bail!(
                    "unknown protocol `{name}`: the built-in protocols are {}; or give --schedule",
                    all_protocols()
                );
            };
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
    let bar = if args.quiet || !fastrod::progress::on_terminal() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    fastrod::progress::stage(
        !args.quiet,
        format!(
            "simulate: {} runs of `{}`, {total} steps of {} s …",
            protocol.runs.len(),
            setup.arm.name(),
            options.dt
        ),
    );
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

    if outcome.runs.is_empty() {
        // nothing to keep: no file at all rather than an empty dataset
        let e = outcome
            .first_error()
            .map_or_else(|| "no run finished".to_string(), |e| e.to_string());
        bail!("all {runs} runs failed, so no dataset was written: {e}");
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

/// `fastrod simulate octopus --protocol reach27|reach64` or `--target X,Y,Z`.
fn run_reaches(args: &Args, setup: &SimulationSetup) -> Result<()> {
    let length = setup.arm.length();
    let reaches = match (&args.target, &args.protocol) {
        (Some(t), _) => vec![ReachSpec::point(parse_target(t)?)],
        (None, name) => {
            let name = name.as_deref().unwrap_or("reach27");
            ReachSpec::protocol(name, length).map_err(|_| {
                anyhow::anyhow!(
                    "unknown protocol `{name}`: the built-in protocols are {}",
                    all_protocols()
                )
            })?
        }
    };
    let quirks = match args.controller_quirks.as_str() {
        "coomm" => CoommQuirks::COOMM,
        "none" => CoommQuirks::NONE,
        other => bail!("--controller-quirks must be `coomm` or `none`, got `{other}`"),
    };
    let mut options = ReachOptions {
        run: RunOptions {
            dt: args.dt,
            fps: args.fps,
            fidelity: if args.exact {
                Fidelity::Exact
            } else {
                Fidelity::Fast
            },
            ..RunOptions::default()
        },
        controller: ControllerOptions {
            quirks,
            ..ControllerOptions::default()
        },
        ..ReachOptions::default()
    };
    if let Some(d) = args.duration {
        options.final_time = d;
    }
    options.validate()?;
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(&args.out)
        .with_context(|| format!("cannot write the dataset to `{}`", args.out.display()))?;
    for r in &reaches {
        // a target the controller cannot take fails here, before any simulation
        fastrod_sim::target_pose(setup, r.target, &options.controller)?;
    }
    let outside: Vec<String> = reaches
        .iter()
        .filter_map(|r| fastrod_sim::out_of_reach(setup, r.target, options.target_radius))
        .collect();
    if let [one] = outside.as_slice() {
        eprintln!("warning: {one}");
    } else if !outside.is_empty() {
        eprintln!(
            "warning: {} of {} targets are beyond the arm's reach (1.2 L + target radius from the base) and run to the time limit",
            outside.len(),
            reaches.len()
        );
    }
    let total = options.run.steps(options.final_time) * reaches.len() as u64;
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
    let runs = reaches.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    bar.set_message(format!("0/{runs} reaches"));
    let progress = |e: ProgressEvent| match e {
        ProgressEvent::Steps(s) => bar.inc(s),
        ProgressEvent::RunFinished { .. } => {
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            bar.set_message(format!("{d}/{runs} reaches"));
        }
        _ => {}
    };
    let start = Instant::now();
    let outcome = simulate_reaches(setup, &reaches, &options, Some(&progress))?;
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let dataset = fastrod::reach::write_reach_dataset(&args.out, &setup.arm, &outcome)
        .with_context(|| format!("writing `{}`", args.out.display()))?;
    let reached = outcome.reaches.iter().filter(|r| r.reached).count();
    println!(
        "{} reaches ({reached} reached), {} frames, {:.2} simulated s in {wall:.1} s wall ({} threads) → {}",
        outcome.reaches.len(),
        dataset.len(),
        outcome.reaches.iter().map(|r| r.run.simulated).sum::<f64>(),
        rayon_threads(),
        args.out.display()
    );
    print!("{}", fastrod::reach::reach_summary(&outcome));
    if let Some(f) = outcome.failures.first() {
        bail!(
            "{} of {runs} reaches failed (the {} finished ones are in `{}`): {}",
            outcome.failures.len(),
            outcome.reaches.len(),
            args.out.display(),
            f.error
        );
    }
    Ok(())
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
