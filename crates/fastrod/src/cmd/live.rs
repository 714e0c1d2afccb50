//! `fastrod live`: marker poses in from a motion-capture stream, posture and strains out,
//! in real time (docs/live.md).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Context, bail};
use fastrod::ReconstructorExt;
use fastrod_core::Pose;
use fastrod_io::{MarkerMap, Registration};
use fastrod_learn::Model;
use fastrod_live::transport::{
    JsonLineSink, LineSource, OutputFormat, Sink, Source, UdpBinarySink, UdpJsonSink, UdpSource,
    parse_udp_address, parse_udp_output,
};
use fastrod_live::{
    AssemblyOptions, FilterGains, LiveEngine, LiveEvent, LiveLog, LiveOptions, LogHeader,
    stream_names,
};
use fastrod_solve::{LmOptions, Reconstructor, ReconstructorOptions, SolverKind, Temporal};

use super::ros::RosArgs;

/// Reconstruct a live marker stream: UDP datagrams or stdin lines of JSON frames, or ROS 2
/// topics (PoseStamped or vicon_receiver messages); publish the posture and strains and
/// log every served frame.
#[derive(clap::Args)]
pub struct Args {
    /// The trained model (from `fastrod train`).
    #[arg(long, required_unless_present = "recover")]
    model: Option<PathBuf>,
    /// Where frames come from: `udp://host:port` (JSON datagrams; `udp://0.0.0.0:9870`
    /// listens on every interface), `stdin` (JSON lines) or `ros2` (needs the `ros2`
    /// build feature).
    #[arg(long, default_value = "udp://127.0.0.1:9870")]
    input: String,
    /// Where results go: `none`, `stdout` (JSON lines), `udp://host:port` (JSON
    /// datagrams), `udp://host:port?format=binary` (little-endian binary frames, for
    /// control loops: docs/live.md §7.2) or `ros2`; several, comma-separated. Default: `ros2` for ROS 2 input, `stdout` for stdin, else
    /// `none`.
    #[arg(long)]
    output: Option<String>,
    /// The log (.npz): a reconstruction file plus the raw and filtered markers, frame
    /// numbers, times and latencies of every served frame. While running, frames go to
    /// `<log>.journal`, which survives a crash (`--recover`).
    #[arg(long)]
    log: Option<PathBuf>,
    /// Turn the journal of an interrupted run (`<--log>.journal`, or this log's) into
    /// its log, then exit.
    #[arg(long, value_name = "LOG")]
    recover: Option<PathBuf>,
    /// The solver: `nn+lm` (network + refinement; serves occluded markers), `nn+map`
    /// (network + MAP refinement weighed by the marker noise, with the coefficient prior;
    /// needed by `--temporal filter`), `nn`, or `lm` (from the basis offset, warm-started).
    #[arg(long, default_value = "nn+lm")]
    solver: SolverKind,
    /// Tracking across frames: `none` or `filter` (the causal Kalman filter in coefficient
    /// space, predicting over the frames' time stamps; runs on `nn+map`, which it implies).
    /// The smoother needs a whole recording: use `fastrod reconstruct --temporal smoother`
    /// on the log.
    #[arg(long, default_value_t = Temporal::None)]
    temporal: Temporal,
    /// `nn+map` and the filter: the stated marker position noise σ_p as a fraction of L
    /// (default: the model's training noise).
    #[arg(long)]
    noise_position: Option<f64>,
    /// `nn+map` and the filter: the stated marker orientation noise σ_a in rad (default:
    /// the model's training noise).
    #[arg(long)]
    noise_angle: Option<f64>,
    /// `nn+lm`: refinement steps.
    #[arg(long, default_value_t = LmOptions::refinement().max_iterations)]
    refine_iterations: u32,
    /// Turn the per-marker SE(3) complementary filter off (it is on by default).
    #[arg(long)]
    no_filter: bool,
    /// The filter's rotation gain k_R.
    #[arg(long, default_value_t = FilterGains::default().rotation)]
    filter_rotation_gain: f64,
    /// The filter's position gain k_p.
    #[arg(long, default_value_t = FilterGains::default().position)]
    filter_position_gain: f64,
    /// The marker map (markers.toml, docs/markers.md): the stream's marker names, the
    /// mocap world → arm base registration (given, or a tracked base body) and each
    /// marker's calibration. Without one: `--names`, `--base-pose`.
    #[arg(long, conflicts_with_all = ["names", "base_pose"])]
    map: Option<PathBuf>,
    /// Without a map: the stream's marker names in the model's order, comma-separated
    /// (default: `marker1,marker2,…`, the names `fastrod replay` sends).
    #[arg(long, value_delimiter = ',')]
    names: Option<Vec<String>>,
    /// Without a map: the pose of the arm's base frame in the mocap world,
    /// `x,y,z,qx,qy,qz,qw` (metres, unit quaternion). Default: poses arrive in the base
    /// frame.
    #[arg(long, allow_hyphen_values = true)]
    base_pose: Option<String>,
    /// Calibrate from the first N frames (every marker seen) of the arm hanging straight
    /// at rest before serving: the world → base registration (without a map, or when the
    /// map's `[world]` is `rest`) and each marker's offset (`fastrod calibrate`'s method).
    #[arg(long, default_value_t = 0)]
    calibrate_rest: usize,
    /// Write the marker map in use (calibrated, with --calibrate-rest) to this file.
    #[arg(long)]
    write_map: Option<PathBuf>,
    /// Per-marker messages without frame numbers (PoseStamped) belong to one frame when
    /// their stamps lie within this [ms]; keep it below half the mocap period.
    #[arg(long, default_value_t = 0.2)]
    window_ms: f64,
    /// An incomplete frame of per-marker messages is served after this wait [ms].
    #[arg(long, default_value_t = 20.0)]
    timeout_ms: f64,
    /// A frame number this far behind the last served is a sender restart.
    #[arg(long, default_value_t = AssemblyOptions::default().restart_frames)]
    restart_frames: i64,
    /// After this much silence [ms], any step back in frame numbers is a restart.
    #[arg(long, default_value_t = 500.0)]
    restart_silence_ms: f64,
    /// A frame that has waited longer than this [ms] while a newer one is ready is
    /// dropped as stale (no backlog); `0`: only the newest frame is ever reconstructed.
    #[arg(long, default_value_t = 2.0)]
    max_lag_ms: f64,
    /// UDP input: wait for datagrams by polling the socket instead of sleeping until one
    /// arrives. The loop keeps its core busy (100 %) and its caches warm, and a frame no
    /// longer waits for the thread to wake: for a loop with a core of its own.
    #[arg(long)]
    busy_poll: bool,
    /// Stop after this many seconds without input (once input came).
    #[arg(long)]
    idle_exit: Option<f64>,
    /// Stop after serving this many frames.
    #[arg(long)]
    frames: Option<u64>,
    #[command(flatten)]
    ros: RosArgs,
    /// No messages while running (the statistics are still printed at the end).
    #[arg(long)]
    quiet: bool,
}

/// Parses `x,y,z,qx,qy,qz,qw` into a pose.
pub fn parse_pose(spec: &str, option: &str) -> anyhow::Result<Pose> {
    let v: Vec<f64> = spec
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{option} `{spec}`: write x,y,z,qx,qy,qz,qw (seven numbers)"))?;
    if v.len() != 7 {
        bail!(
            "{option} `{spec}`: write x,y,z,qx,qy,qz,qw (seven numbers, got {})",
            v.len()
        );
    }
    fastrod_live::json::pose_of([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]], option)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

fn seconds(ms: f64, option: &str) -> anyhow::Result<Duration> {
    if !(ms.is_finite() && ms >= 0.0) {
        bail!("{option} {ms}: give a non-negative number of milliseconds");
    }
    Ok(Duration::from_secs_f64(ms / 1e3))
}

/// Installs the SIGINT/SIGTERM handler: the returned flag is set on either.
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    ctrlc::set_handler(move || s.store(true, std::sync::atomic::Ordering::SeqCst))
        .context("cannot install the SIGINT/SIGTERM handler")?;
    Ok(stop)
}

/// Runs `fastrod live`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(log) = &args.recover {
        let r = fastrod_live::recover(log)
            .with_context(|| format!("cannot recover the log `{}`", log.display()))?;
        eprintln!(
            "recovered {} frames into {}{}",
            r.frames,
            r.log.display(),
            if r.discarded_bytes > 0 {
                format!(
                    " ({} bytes at the end of the journal were a record cut short, dropped)",
                    r.discarded_bytes
                )
            } else {
                String::new()
            }
        );
        return Ok(());
    }
    let model_path = args.model.as_deref().expect("clap requires --model");
    let model = Model::load(model_path)
        .with_context(|| format!("cannot load the model `{}`", model_path.display()))?;
    let arm = model.arm().clone();
    let m = arm.marker_count();
    let map = match &args.map {
        Some(path) => {
            let map = MarkerMap::read(path)
                .with_context(|| format!("cannot read the marker map `{}`", path.display()))?;
            map.check_for(&arm, &path.display().to_string())?;
            Some(map)
        }
        None if args.names.is_some() || args.base_pose.is_some() => {
            let names = match &args.names {
                Some(n) if n.len() != m => bail!(
                    "--names gives {} names but the arm `{}` has {m} markers; name every marker, base to tip",
                    n.len(),
                    arm.name()
                ),
                Some(n) => {
                    fastrod_live::MarkerNames::new(n.clone())
                        .map_err(|e| anyhow::anyhow!("--names: {e}"))?;
                    n.clone()
                }
                None => MarkerMap::default_names(m),
            };
            let base_from_world = match &args.base_pose {
                Some(s) => parse_pose(s, "--base-pose")?.inverse(),
                None => Pose::IDENTITY,
            };
            Some(MarkerMap::for_arm(&arm, &names, base_from_world))
        }
        None => None,
    };
    let names = match &map {
        Some(map) => stream_names(map),
        None => stream_names(&MarkerMap::for_arm(
            &arm,
            &MarkerMap::default_names(m),
            Pose::IDENTITY,
        )),
    };
    let filter = (!args.no_filter).then_some(FilterGains {
        rotation: args.filter_rotation_gain,
        position: args.filter_position_gain,
    });
    let options = LiveOptions {
        assembly: AssemblyOptions {
            window: seconds(args.window_ms, "--window-ms")?.as_secs_f64(),
            timeout: seconds(args.timeout_ms, "--timeout-ms")?,
            restart_frames: args.restart_frames,
            restart_silence: seconds(args.restart_silence_ms, "--restart-silence-ms")?,
            max_lag: seconds(args.max_lag_ms, "--max-lag-ms")?,
            ..AssemblyOptions::default()
        },
        filter,
        map,
        calibrate_rest: args.calibrate_rest,
        idle_exit: args
            .idle_exit
            .map(|s| seconds(s * 1e3, "--idle-exit"))
            .transpose()?,
        max_frames: args.frames,
        ..LiveOptions::default()
    };
    options.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    if !matches!(
        args.solver,
        SolverKind::Nn | SolverKind::NnLm | SolverKind::NnMap | SolverKind::Lm
    ) {
        bail!(
            "--solver {}: live reconstruction runs nn+lm, nn+map, nn or lm (lm-full and fb take milliseconds to seconds per frame)",
            args.solver
        );
    }
    let solver = match args.temporal {
        Temporal::None => args.solver,
        Temporal::Filter => match args.solver {
            // the filter runs on the MAP refinement: the default solver gives way to it
            SolverKind::NnLm | SolverKind::NnMap => SolverKind::NnMap,
            other => bail!(
                "--temporal filter runs on the MAP refinement: use --solver nn+map (or leave --solver out), not {other}"
            ),
        },
        Temporal::Smoother => bail!(
            "--temporal smoother needs the whole recording, which a stream never is: run `fastrod live --temporal filter`, or smooth the log afterwards with `fastrod reconstruct <log> --temporal smoother`"
        ),
    };
    let noise =
        super::reconstruct::stated_noise(args.noise_position, args.noise_angle, Some(&model))?;
    let reconstructor_options = ReconstructorOptions::new(solver)
        .with_refine(LmOptions {
            max_iterations: args.refine_iterations,
            ..LmOptions::refinement()
        })
        .with_noise(noise)
        .with_temporal(args.temporal);
    let reconstructor_options = fastrod::with_model_statistics(&model, reconstructor_options)
        .context("the model's estimation statistics are unusable")?;
    let parameters = model.basis().parameters();
    let reconstructor = Reconstructor::from_model(model, reconstructor_options)
        .context("cannot set up the reconstruction")?;

    // the input
    if args.busy_poll && !args.input.starts_with("udp://") {
        bail!(
            "--busy-poll polls a UDP socket: it works with --input udp://host:port, not `{}`",
            args.input
        );
    }
    let mut ros_node = None;
    let mut source: Box<dyn Source> = match args.input.as_str() {
        "stdin" | "-" => Box::new(LineSource::stdin(names.clone())),
        "ros2" => {
            let node = args.ros.node("fastrod_live")?;
            let s = args.ros.source(&node, &names)?;
            ros_node = Some(node);
            s
        }
        other if other.starts_with("udp://") => Box::new(
            UdpSource::bind(parse_udp_address(other)?, names.clone())
                .context("cannot listen for frames")?
                .with_busy_poll(args.busy_poll),
        ),
        other => bail!("--input `{other}`: use udp://host:port, stdin or ros2"),
    };
    // the outputs
    let output = args.output.clone().unwrap_or_else(|| {
        match args.input.as_str() {
            "ros2" => "ros2",
            "stdin" | "-" => "stdout",
            _ => "none",
        }
        .to_string()
    });
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    for out in output.split(',').map(str::trim) {
        match out {
            "none" => {}
            "stdout" | "-" => sinks.push(Box::new(JsonLineSink::stdout())),
            "ros2" => {
                if ros_node.is_none() {
                    ros_node = Some(args.ros.node("fastrod_live")?);
                }
                let node = ros_node.as_ref().expect("just made");
                sinks.push(args.ros.sink(node, &arm)?);
            }
            o if o.starts_with("udp://") => match parse_udp_output(o)? {
                (to, OutputFormat::Json) => sinks.push(Box::new(
                    UdpJsonSink::new(to).context("cannot open the UDP output")?,
                )),
                (to, OutputFormat::Binary) => sinks.push(Box::new(
                    UdpBinarySink::new(to).context("cannot open the UDP output")?,
                )),
            },
            o => bail!(
                "--output `{o}`: use none, stdout, udp://host:port (JSON), udp://host:port?format=binary or ros2"
            ),
        }
    }
    // the log
    let log = match &args.log {
        Some(path) => {
            let header = LogHeader {
                arm: arm.to_json_string(),
                // as `fastrod reconstruct` names it: `nn+map+filter` with the filter
                solver: match args.temporal {
                    Temporal::None => solver.name().to_string(),
                    temporal => format!("{}+{temporal}", solver.name()),
                },
                parameters,
                marker_names: names.names().to_vec(),
                settings: serde_json::json!({
                    "model": model_path.display().to_string(),
                    "input": args.input,
                    "output": output,
                    "filter": filter.map(|g| serde_json::json!({"rotation": g.rotation, "position": g.position})),
                    "refine_iterations": args.refine_iterations,
                    "temporal": args.temporal.name(),
                    "noise": noise.map(|n| serde_json::json!({"position": n.position, "angle": n.angle})),
                    "map": args.map.as_ref().map(|p| p.display().to_string()),
                    "base_pose": args.base_pose,
                    "calibrate_rest": args.calibrate_rest,
                }),
            };
            Some(LiveLog::create(path, &header).context("cannot start the log")?)
        }
        None => None,
    };
    let stop = stop_flag()?;
    let quiet = args.quiet;
    let mut events = |e: LiveEvent<'_>| {
        if quiet {
            return;
        }
        match e {
            LiveEvent::Malformed { count, error } => {
                eprintln!("live: malformed message #{count}: {error}");
            }
            LiveEvent::UnknownName(n) => {
                eprintln!(
                    "live: ignoring the unknown marker name `{n}` (known: {})",
                    names.names().join(", ")
                );
            }
            LiveEvent::Restart => {
                eprintln!("live: the sender restarted; filter and warm start reset")
            }
            LiveEvent::Calibrated(map) => {
                if let Some(c) = &map.calibration {
                    eprintln!(
                        "live: calibrated from {} frames at rest{}: offsets spread {:.2} mm, {:.3} rad RMS; largest offset {:.1} mm",
                        c.frames,
                        if c.fitted_world {
                            " (the world → base registration too)"
                        } else {
                            ""
                        },
                        c.position_rms_m * 1e3,
                        c.angle_rms_rad,
                        c.largest_offset_m * 1e3
                    );
                }
                if let Registration::Given { base_from_world } = &map.registration {
                    let w = base_from_world.inverse();
                    let q =
                        fastrod_live::quaternion::quaternion_from_rotation(&w.lab_from_material);
                    let p = w.position;
                    eprintln!(
                        "live: the arm's base in the mocap world: --base-pose {},{},{},{},{},{},{}",
                        p[0], p[1], p[2], q[0], q[1], q[2], q[3]
                    );
                }
            }
            LiveEvent::Refused(err) => eprintln!("live: frame refused: {err}"),
            LiveEvent::PublishFailed { sink, error } => {
                eprintln!("live: publishing to {sink} failed: {error}");
            }
        }
    };
    if !quiet {
        eprintln!(
            "live: {solver}{} on `{}` ({m} markers: {}), listening on {}, publishing to {}{}; Ctrl-C stops",
            if args.temporal == Temporal::Filter {
                " with the temporal filter"
            } else {
                ""
            },
            arm.name(),
            names.names().join(", "),
            source.describe(),
            if sinks.is_empty() {
                "nothing".to_string()
            } else {
                sinks
                    .iter()
                    .map(|s| s.describe())
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            args.log
                .as_ref()
                .map(|p| format!(", logging to {}", p.display()))
                .unwrap_or_default()
        );
    }
    let mut engine = LiveEngine::new(reconstructor, sinks, log, options)?;
    let outcome = engine.run(source.as_mut(), &stop, &mut events);
    let final_map = engine.map().clone();
    // always close the log, also after an error of the transport
    let (stats, written) = engine.finish()?;
    if let Some(path) = &args.write_map {
        final_map
            .write(path)
            .with_context(|| format!("cannot write the marker map `{}`", path.display()))?;
        eprintln!("wrote the marker map in use to {}", path.display());
    }
    // the subscriptions go before their node (locals drop in reverse order)
    drop(source);
    eprintln!("{}", stats.report());
    if let Some(w) = written {
        eprintln!("wrote {} frames to {}", w.frames, w.log.display());
    }
    outcome?;
    Ok(())
}
