//! `fastrod replay --to ros2` → `fastrod live --input ros2` as two processes over DDS on
//! loopback (RustDDS's same-host discovery): PoseStamped topics reproduce the offline
//! `fastrod reconstruct` (filter off) to 1e-12 with no frame dropped at 100 Hz and 1 kHz;
//! vicon_receiver messages (with and without a header) are read; every output topic is
//! published and stamped with the input's stamp. Needs the `ros2` feature:
//! `cargo test --release --features ros2 --test live_ros2`.
#![cfg(feature = "ros2")]

mod common;
mod live_common;
use common::*;
use live_common::*;

use std::path::Path;
use std::time::{Duration, Instant};

use fastrod_io::npz::NpzIn;
use fastrod_io::{MarkerRecording, Reconstruction};
use fastrod_live::ros2::{Qos, RosNode, msgs};

/// A recording of the first `frames` frames of the fixture's, and its offline
/// reconstruction.
fn first_frames(dir: &Path, frames: usize) -> (std::path::PathBuf, std::path::PathBuf) {
    let f = fixture();
    let mut rec = MarkerRecording::read_npz(&f.recording).unwrap();
    rec.time.truncate(frames);
    rec.frames.truncate(frames);
    rec.truth = rec.truth.map(|mut t| {
        t.truncate(frames);
        t
    });
    let path = dir.join("recording.npz");
    rec.write_npz(&path).unwrap();
    let offline = dir.join("offline.npz");
    let o = fastrod(&[
        "reconstruct",
        path.to_str().unwrap(),
        "--model",
        f.model.to_str().unwrap(),
        // live runs nn+lm; reconstruct's default with a model that stores its prior is nn+map
        "--solver",
        "nn+lm",
        "--out",
        offline.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    (path, offline)
}

/// Real-time bounds for a test machine busy with other test binaries: the defaults (a
/// frame 2 ms stale is dropped, an incomplete frame of per-marker messages is served after
/// 20 ms) are the real-time policy, but a descheduled loop can exceed them, and a test of
/// reproduction must not turn that into a dropped frame or a marker served as occluded (the
/// sustained rates with the defaults are measured by the live bench).
const BUSY_MACHINE: &[&str] = &["--max-lag-ms", "25", "--timeout-ms", "200"];

/// Runs replay → live over DDS; `None` (with the reason printed) when discovery did not
/// complete on this machine.
fn dds_round(recording: &Path, log: &Path, rate: &str, format: &[&str]) -> Option<String> {
    let f = fixture();
    let live = Live::spawn(
        &f.model,
        "ros2",
        &[
            &[
                "--no-filter",
                "--log",
                log.to_str().unwrap(),
                "--idle-exit",
                "2",
                "--ros-qos",
                "reliable",
            ][..],
            BUSY_MACHINE,
            format,
        ]
        .concat(),
    );
    let o = fastrod(
        &[
            &[
                "replay",
                recording.to_str().unwrap(),
                "--to",
                "ros2",
                "--rate",
                rate,
                "--ros-qos",
                "reliable",
                "--wait",
                "20",
            ][..],
            format,
        ]
        .concat(),
    );
    let replay_err = stderr(&o);
    assert!(o.status.success(), "{replay_err}");
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    if replay_err.contains("no subscriber") {
        eprintln!(
            "SKIPPED: DDS discovery between two processes did not complete within 20 s on this machine (RustDDS, loopback): {replay_err}"
        );
        return None;
    }
    Some(text)
}

#[test]
fn posestamped_at_100_hz_and_1_khz_reproduce_the_offline_reconstruction() {
    let _g = serial();
    for (rate, frames) in [("100", 300usize), ("1000", 1000)] {
        let dir = tempfile::tempdir().unwrap();
        let (recording, offline) = first_frames(dir.path(), frames);
        let log = dir.path().join("live.npz");
        let Some(text) = dds_round(&recording, &log, rate, &[]) else {
            return;
        };
        assert_eq!(stat(&text, "served,"), frames as u64, "{rate} Hz: {text}");
        assert_eq!(stat(&text, "dropped (stale)"), 0, "{rate} Hz: {text}");
        assert_eq!(stat(&text, "occluded over"), 0, "{rate} Hz: {text}");
        eprintln!("DDS at {rate} Hz: {text}");
        // stamps carry nanoseconds: the times agree to 0.5 ns
        assert!(
            max_diff(
                &NpzIn::open(&log).unwrap(),
                &NpzIn::open(&offline).unwrap(),
                "time"
            ) <= 5e-10
        );
        assert_reproduces(&log, &offline, 1e-12, &["time"]);
    }
}

#[test]
fn vicon_messages_with_and_without_a_header() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let (recording, _) = first_frames(dir.path(), 200);
    let rec = MarkerRecording::read_npz(&recording).unwrap();
    for header in [false, true] {
        let log = dir.path().join(format!("vicon-{header}.npz"));
        let mut format = vec![
            "--format",
            "vicon",
            "--vicon-type",
            "vicon_receiver/msg/Position",
        ];
        if header {
            format.push("--vicon-header");
        }
        let Some(text) = dds_round(&recording, &log, "200", &format) else {
            return;
        };
        assert_eq!(stat(&text, "served,"), 200, "{text}");
        let npz = NpzIn::open(&log).unwrap();
        let frames = npz.i64("frame", "").unwrap();
        assert!(
            frames.iter().enumerate().all(|(i, k)| *k == i as i64),
            "frame numbers kept"
        );
        let x = npz.f64("raw_marker_position", "").unwrap();
        for (t, fr) in rec.frames.iter().enumerate() {
            for m in 0..3 {
                for a in 0..3 {
                    // millimetres in float32
                    assert!(
                        (x[[t, m, a]] - fr.position[m][a]).abs() < 1e-7,
                        "{t} {m} {a}"
                    );
                }
            }
        }
        let time = npz.f64("time", "").unwrap();
        if header {
            assert!(
                (time[10] - rec.time[10]).abs() < 1e-9,
                "the header's stamp is the time"
            );
        }
    }
}

/// Up to 100 messages, waiting at most 5 s in all.
fn drain<M>(rx: &std::sync::mpsc::Receiver<(M, Instant)>) -> Vec<(M, Instant)> {
    let mut v = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(5);
    while let Ok(m) = rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
        v.push(m);
        if v.len() == 100 {
            break;
        }
    }
    v
}

#[test]
fn every_output_topic_is_published_with_the_input_stamp() {
    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let (recording, offline) = first_frames(dir.path(), 100);
    let node = RosNode::new("fastrod_test_listener", 0).unwrap();
    let poses = node
        .listen::<msgs::PoseArray>(
            "/fastrod/poses",
            "geometry_msgs/msg/PoseArray",
            Qos::Reliable,
        )
        .unwrap();
    let path = node
        .listen::<msgs::Path>("/fastrod/path", "nav_msgs/msg/Path", Qos::Reliable)
        .unwrap();
    let markers = node
        .listen::<msgs::MarkerArray>(
            "/fastrod/markers",
            "visualization_msgs/msg/MarkerArray",
            Qos::Reliable,
        )
        .unwrap();
    let kappa = node
        .listen::<msgs::Float64MultiArray>(
            "/fastrod/kappa",
            "std_msgs/msg/Float64MultiArray",
            Qos::Reliable,
        )
        .unwrap();
    let nu = node
        .listen::<msgs::Float64MultiArray>(
            "/fastrod/nu",
            "std_msgs/msg/Float64MultiArray",
            Qos::Reliable,
        )
        .unwrap();
    let coefficients = node
        .listen::<msgs::Float64MultiArray>(
            "/fastrod/coefficients",
            "std_msgs/msg/Float64MultiArray",
            Qos::Reliable,
        )
        .unwrap();
    let live = Live::spawn(
        &f.model,
        "ros2",
        &[
            &["--no-filter", "--idle-exit", "2", "--ros-qos", "reliable"][..],
            BUSY_MACHINE,
        ]
        .concat(),
    );
    // let the listener discover the live node's publishers before frames flow
    std::thread::sleep(Duration::from_secs(2));
    let o = fastrod(&[
        "replay",
        recording.to_str().unwrap(),
        "--to",
        "ros2",
        "--rate",
        "100",
        "--ros-qos",
        "reliable",
        "--wait",
        "20",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    if stderr(&o).contains("no subscriber") {
        eprintln!(
            "SKIPPED: DDS discovery did not complete within 20 s on this machine: {}",
            stderr(&o)
        );
        return;
    }
    let poses = drain(&poses);
    let path = drain(&path);
    let markers = drain(&markers);
    let kappa = drain(&kappa);
    let nu = drain(&nu);
    let coefficients = drain(&coefficients);
    let offline = Reconstruction::read_npz(&offline).unwrap();
    let rec = MarkerRecording::read_npz(&recording).unwrap();
    let n = offline.arm.elements();
    for (name, k) in [
        ("poses", poses.len()),
        ("path", path.len()),
        ("markers", markers.len()),
        ("kappa", kappa.len()),
        ("nu", nu.len()),
        ("coefficients", coefficients.len()),
    ] {
        assert_eq!(k, 100, "/fastrod/{name}: {k} of 100 messages ({text})");
    }
    for (i, (msg, _)) in poses.iter().enumerate() {
        let want = fastrod_live::transport::stamp_of(rec.time[i]);
        assert_eq!(
            (msg.header.stamp.sec, msg.header.stamp.nanosec),
            want,
            "stamped with the input"
        );
        assert_eq!(msg.header.frame_id, "fastrod_base");
        assert_eq!(msg.poses.len(), n + 1);
        let tip = offline.frames[i].posture.tip();
        let p = msg.poses[n].position;
        assert!(
            (p.x - tip[0]).abs() < 1e-12
                && (p.y - tip[1]).abs() < 1e-12
                && (p.z - tip[2]).abs() < 1e-12,
            "frame {i}: published tip ({}, {}, {}), offline {tip:?} ({text})",
            p.x,
            p.y,
            p.z
        );
    }
    assert_eq!(path[5].0.poses.len(), n + 1);
    assert_eq!(path[5].0.header.stamp, poses[5].0.header.stamp);
    let arm = &markers[5].0.markers;
    assert_eq!(arm.len(), 2);
    assert_eq!(arm[0].type_, msgs::Marker::LINE_STRIP);
    assert_eq!(arm[0].points.len(), n + 1);
    assert_eq!(arm[1].points.len(), 3);
    assert_eq!(kappa[5].0.data.len(), 3 * (n - 1));
    assert_eq!(kappa[5].0.layout.dim[1].size as usize, n - 1);
    assert!((kappa[5].0.data[n - 1 + 3] - offline.frames[5].strain.kappa[3][1]).abs() < 1e-12);
    assert_eq!(nu[5].0.data.len(), 3 * n);
    for (a, b) in coefficients[5]
        .0
        .data
        .iter()
        .zip(&offline.frames[5].coefficients)
    {
        assert!((a - b).abs() < 1e-12 * b.abs().max(1.0), "{a} vs {b}");
    }
}
