//! `fastrod replay`: a marker recording published as a motion-capture system would, with
//! faults on request (docs/live.md).

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use fastrod_core::Pose;
use fastrod_io::MarkerRecording;
use fastrod_live::MarkerNames;
use fastrod_live::replay::{MocapSender, Occlusion, ReplayOptions, replay};
use fastrod_live::transport::{JsonLineSender, UdpJsonSender, parse_udp_address};

use super::live::{parse_pose, stop_flag};
use super::ros::RosArgs;

/// Publish a marker recording as a mocap system would: JSON datagrams over UDP, JSON lines
/// on stdout, or ROS 2 topics (PoseStamped or vicon_receiver messages), at the recording's
/// pace or a given rate, with dropped messages, jitter and occluded markers on request.
#[derive(clap::Args)]
pub struct Args {
    /// The marker recording (.npz).
    recording: PathBuf,
    /// Where to send: `udp://host:port`, `stdout` or `ros2`.
    #[arg(long, default_value = "udp://127.0.0.1:9870")]
    to: String,
    /// Frames per second (default: the recording's own time stamps, in real time).
    #[arg(long)]
    rate: Option<f64>,
    /// Probability that a message is not sent (a frame for JSON, one marker's message
    /// for ROS 2).
    #[arg(long, default_value_t = 0.0)]
    drop: f64,
    /// Delay each message by a random time up to this [ms] (reorders messages when it
    /// exceeds the frame period).
    #[arg(long, default_value_t = 0.0)]
    jitter: f64,
    /// Leave a marker out: `MARKER` (always) or `MARKER@T0-T1` (recording time in s),
    /// by name or 1-based number; repeat for more.
    #[arg(long)]
    occlude: Vec<String>,
    /// Marker names, comma-separated, base to tip (default: `marker1,marker2,…`).
    #[arg(long, value_delimiter = ',')]
    names: Option<Vec<String>>,
    /// The first frame number sent.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    first_frame: i64,
    /// Send the poses in a mocap world in which the arm's base sits at
    /// `x,y,z,qx,qy,qz,qw` (default: the base frame itself).
    #[arg(long, allow_hyphen_values = true)]
    base_pose: Option<String>,
    /// ROS 2: wait up to this long [s] for a subscriber before sending.
    #[arg(long, default_value_t = 10.0)]
    wait: f64,
    /// Seed of the faults.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    ros: RosArgs,
    /// No summary at the end.
    #[arg(long)]
    quiet: bool,
}

/// Runs `fastrod replay`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let recording = MarkerRecording::read_npz(&args.recording)
        .with_context(|| format!("cannot read the recording `{}`", args.recording.display()))?;
    let m = recording.marker_s.len();
    let names = match &args.names {
        Some(n) if n.len() != m => bail!(
            "--names gives {} names but the recording has {m} markers; name every marker, base to tip",
            n.len()
        ),
        Some(n) => MarkerNames::new(n.clone()).map_err(|e| anyhow::anyhow!("--names: {e}"))?,
        None => MarkerNames::default_for(m),
    };
    let occlusions = args
        .occlude
        .iter()
        .map(|s| Occlusion::parse(s, names.names()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    if !(args.jitter.is_finite() && args.jitter >= 0.0) {
        bail!(
            "--jitter {}: give a non-negative number of milliseconds",
            args.jitter
        );
    }
    let options = ReplayOptions {
        rate: args.rate,
        drop: args.drop,
        jitter: Duration::from_secs_f64(args.jitter / 1e3),
        occlusions,
        first_frame: args.first_frame,
        world_from_base: match &args.base_pose {
            Some(s) => parse_pose(s, "--base-pose")?,
            None => Pose::IDENTITY,
        },
        seed: args.seed,
    };
    options.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    let format = args.ros.format.as_str();
    let ros = args.to == "ros2";
    match (ros, format) {
        (false, "auto" | "json") | (true, "auto" | "posestamped" | "vicon") => {}
        (false, f) => bail!("--format {f} is for ROS 2 (--to ros2); UDP and stdout carry json"),
        (true, f) => bail!("--format {f} for ROS 2: use posestamped or vicon"),
    }
    let node = if ros {
        Some(args.ros.node("fastrod_replay")?)
    } else {
        None
    };
    let mut sender: Box<dyn MocapSender + '_> = match args.to.as_str() {
        "stdout" | "-" => Box::new(JsonLineSender::new(
            std::io::stdout(),
            names.clone(),
            "stdout",
        )),
        "ros2" => {
            let s = args
                .ros
                .sender(node.as_ref().expect("made for ros2"), &names)?;
            if !s.wait_for_subscribers(Duration::from_secs_f64(args.wait.max(0.0))) && !args.quiet {
                eprintln!(
                    "replay: no subscriber after {} s; sending anyway",
                    args.wait
                );
            }
            Box::new(s)
        }
        to if to.starts_with("udp://") => Box::new(
            UdpJsonSender::new(parse_udp_address(to)?, names.clone())
                .context("cannot open the UDP socket")?,
        ),
        to => bail!("--to `{to}`: use udp://host:port, stdout or ros2"),
    };
    let stop = stop_flag()?;
    let started = Instant::now();
    let report = replay(&recording, sender.as_mut(), &options, &|| {
        stop.load(Ordering::Relaxed)
    })
    .context("the replay stopped")?;
    if node.is_some() {
        // let reliable DDS delivery finish (the last samples, repeats of lost ones) while
        // the writers still exist: a writer dropped first takes its unsent samples with it
        // (the last frame's messages were seen lost that way)
        std::thread::sleep(Duration::from_millis(1000));
    }
    drop(sender);
    if !args.quiet {
        eprintln!(
            "replay: sent {} messages for {} frames to {} in {:.2} s ({} dropped, {} markers occluded by the faults, {} sent late)",
            report.sent,
            report.frames,
            args.to,
            started.elapsed().as_secs_f64(),
            report.dropped,
            report.occluded,
            report.late
        );
    }
    Ok(())
}
