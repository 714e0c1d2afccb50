//! `fastrod demo`: the built-in BR2 arm end to end (`--arm octopus`: the octopus testbed).

use std::path::PathBuf;

use anyhow::Context;
use fastrod::demo::{DemoOptions, run as run_demo};
use fastrod_core::MarkerNoise;
use fastrod_learn::LrSchedule;

/// Simulate, reduce, sample, train and reconstruct a held-out trajectory on the BR2 arm;
/// files, report and figures go into one folder. `--arm octopus`: the publication's
/// Testbed I (27 reaches of COOMM's muscular arm, in- and out-of-sample reconstruction,
/// Fig. 4).
#[derive(clap::Args)]
pub struct Args {
    /// The testbed: `br2` (the BR2 pneumatic arm) or `octopus` (COOMM's muscular arm).
    #[arg(long, default_value = "br2")]
    arm: String,
    /// Output folder. [default: fastrod-demo, fastrod-demo-octopus for --arm octopus]
    #[arg(long)]
    out: Option<PathBuf>,
    /// Octopus: use only this many of the 27 reaching targets (a quick check).
    #[arg(long)]
    targets: Option<usize>,
    /// Octopus: out-of-sample reaches (the grid targets 5, 17, 20 outside W, then random
    /// points of W; the report gives both groups apart).
    #[arg(long, default_value_t = 6)]
    heldout: usize,
    /// Octopus: time limit of every reach [s] (COOMM's 15.0001 s).
    #[arg(long, default_value_t = 15.0001)]
    duration: f64,
    /// Simulate every second run of the BR2 protocol (23 runs) instead of all 46.
    #[arg(long)]
    short_protocol: bool,
    /// Use only this many runs of the protocol (a quick check).
    #[arg(long)]
    runs: Option<usize>,
    /// Elements of the BR2 arm (100; fewer for a quick check).
    #[arg(long, default_value_t = 100)]
    elements: usize,
    /// Training samples.
    #[arg(long, default_value_t = 100_000)]
    samples: usize,
    /// Training epochs.
    #[arg(long, default_value_t = 100)]
    epochs: usize,
    /// Networks trained in parallel (the best is kept).
    #[arg(long, default_value_t = 2)]
    seeds: usize,
    /// Adam's peak learning rate.
    #[arg(long, default_value_t = 5e-3)]
    lr: f64,
    /// Learning-rate schedule: `cosine` (from --lr down to 1 % of it) or `constant`.
    #[arg(long, default_value_t = LrSchedule::Cosine)]
    lr_schedule: LrSchedule,
    /// Duration of the held-out trajectory [s].
    #[arg(long, default_value_t = 3.0)]
    heldout_duration: f64,
    /// Marker noise: position σ_p as a fraction of L.
    #[arg(long, default_value_t = 0.02)]
    noise_position: f64,
    /// Marker noise: orientation σ_a [rad].
    #[arg(long, default_value_t = 0.02)]
    noise_angle: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Skip the comparison of the solvers (nn, nn+lm, lm, lm-full, fb).
    #[arg(long)]
    no_bench: bool,
    /// BR2: the reference publication's basis (bend and twist, 3 functions each, as
    /// `fastrod reduce --publication`) instead of the recommended one (`reduce`'s default:
    /// the stretch ν3 too, sizes from the dataset).
    #[arg(long)]
    publication_basis: bool,
    /// Then the live path as the publication's Testbed II: the BR2 inference motion
    /// (bend, add twist, release, three times) simulated, replayed over loopback UDP into
    /// the live loop at the mocap's rate (24 s), and the Fig. 5 figures from its log.
    #[arg(long)]
    live: bool,
    /// With --live: use this trained model and skip the rest of the demo.
    #[arg(long, requires = "live")]
    model: Option<PathBuf>,
    /// With --live: cycles of the motion.
    #[arg(long, default_value_t = 3)]
    live_cycles: usize,
    /// With --live: replay this many times faster than real time.
    #[arg(long, default_value_t = 1.0)]
    live_speed: f64,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

/// Runs `fastrod demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let noise = MarkerNoise {
        position: args.noise_position,
        angle: args.noise_angle,
    };
    anyhow::ensure!(
        noise.is_valid(),
        "--noise-position and --noise-angle must be finite and non-negative"
    );
    match args.arm.as_str() {
        "br2" => {}
        "octopus" if args.live => anyhow::bail!(
            "--live runs the BR2 arm's live path (the publication's Testbed II); drop --live or --arm octopus"
        ),
        "octopus" if args.publication_basis => anyhow::bail!(
            "--publication-basis chooses the BR2 demo's basis; the octopus demo always reduces to the publication's 4 functions per strain: drop --publication-basis"
        ),
        "octopus" => return run_octopus(args, noise),
        other => anyhow::bail!("--arm must be `br2` or `octopus`, got `{other}`"),
    }
    let live = args.live.then(|| fastrod::live_demo::LiveDemoOptions {
        cycles: args.live_cycles,
        speed: args.live_speed,
        ..fastrod::live_demo::LiveDemoOptions::default()
    });
    if let (Some(lo), Some(path)) = (&live, &args.model) {
        let live_out = args
            .out
            .clone()
            .unwrap_or_else(|| fastrod::demo::default_folder().to_path_buf());
        // the live demo alone, with a model at hand
        let model = fastrod_learn::Model::load(path)
            .with_context(|| format!("cannot load the model `{}`", path.display()))?;
        std::fs::create_dir_all(&live_out)
            .with_context(|| format!("cannot create `{}`", live_out.display()))?;
        let setup = fastrod::live_demo::br2_setup_for(model.arm())?;
        let r = fastrod::live_demo::run(&live_out, &setup, &model, &noise, args.seed, lo)
            .context("the live demo stopped")?;
        for line in &r.lines {
            println!("{line}");
        }
        println!("files and figures in {}", live_out.display());
        return Ok(());
    }
    let opts = DemoOptions {
        out: args
            .out
            .unwrap_or_else(|| fastrod::demo::default_folder().to_path_buf()),
        short_protocol: args.short_protocol,
        runs: args.runs,
        elements: args.elements,
        samples: args.samples,
        epochs: args.epochs,
        seeds: args.seeds,
        learning_rate: args.lr,
        lr_schedule: args.lr_schedule,
        heldout_duration: args.heldout_duration,
        noise,
        seed: args.seed,
        bench: !args.no_bench,
        publication_basis: args.publication_basis,
        progress: !args.quiet,
        live,
    };
    let report = run_demo(&opts).context("the demo stopped")?;
    if args.quiet {
        print!("{}", report.text);
    }
    println!("report and figures in {}", opts.out.display());
    Ok(())
}

/// `fastrod demo --arm octopus`.
fn run_octopus(args: Args, noise: MarkerNoise) -> anyhow::Result<()> {
    let opts = fastrod::demo_octopus::OctopusDemoOptions {
        out: args
            .out
            .unwrap_or_else(|| fastrod::demo_octopus::default_folder().to_path_buf()),
        targets: args.targets,
        heldout: args.heldout,
        duration: args.duration,
        samples: args.samples,
        epochs: args.epochs,
        seeds: args.seeds,
        learning_rate: args.lr,
        lr_schedule: args.lr_schedule,
        noise,
        seed: args.seed,
        bench: !args.no_bench,
        progress: !args.quiet,
    };
    let report = fastrod::demo_octopus::run(&opts).context("the octopus demo stopped")?;
    if args.quiet {
        print!("{}", report.text);
    }
    println!("report and figures in {}", opts.out.display());
    Ok(())
}
