//! `fastrod replay` → `fastrod live` as two processes on loopback: the live log reproduces
//! the offline `fastrod reconstruct` of the same recording (filter off) to 1e-12 with no
//! frame dropped at 100 Hz and 1 kHz, and every fault of issue 11 (malformed datagrams,
//! a marker missing, unknown names, duplicate and out-of-order frame numbers, a sender
//! that stops and restarts, SIGINT mid-stream, a crash) is handled.
//!
//! The tests share one model and run one at a time (a real-time stream wants the cores).

mod common;
mod live_common;
use common::*;
use live_common::*;

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use fastrod_io::npz::NpzIn;
use fastrod_io::{MarkerRecording, Reconstruction};

fn udp_round(rate: &str, frames: usize) {
    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("live.npz");
    let live = Live::start(
        &f.model,
        &[
            "--no-filter",
            "--log",
            log.to_str().unwrap(),
            "--idle-exit",
            "1",
            // the default 2 ms lag bound is the real-time policy; a test machine busy with
            // other test binaries can deschedule the loop for longer than that, so this
            // test of reproduction allows 25 ms (the sustained 1 kHz rate with the default
            // bound is measured by the live bench)
            "--max-lag-ms",
            "25",
        ],
    );
    replay(&f.recording, &live.url(), &["--rate", rate]);
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    assert_eq!(stat(&text, "served,"), frames as u64, "{text}");
    assert_eq!(stat(&text, "dropped"), 0, "{text}");
    assert_eq!(stat(&text, "malformed"), 0, "{text}");
    assert!(text.contains("p99"), "{text}");
    assert_reproduces(&log, &f.offline, 1e-12, &[]);
    assert!(
        !fastrod_live::journal_path(&log).exists(),
        "the journal is removed"
    );
    // the log is also a marker recording of what was reconstructed
    let rec = MarkerRecording::read_npz(&log).unwrap();
    let orig = MarkerRecording::read_npz(&f.recording).unwrap();
    assert_eq!(rec.len(), orig.len());
    for (a, b) in rec.frames.iter().zip(&orig.frames) {
        for m in 0..a.len() {
            assert_eq!(a.position[m], b.position[m]);
            assert!((a.lab_from_material[m] - b.lab_from_material[m]).max_abs() < 1e-14);
        }
    }
}

/// `fastrod reconstruct <offline>` of the fixture's first 300 frames, and the same frames
/// replayed at 100 Hz into `fastrod live --no-filter <live>`: every frame served, none
/// dropped, the log equal to the offline file to 1e-12. Returns the live log (in `dir`).
fn reproduces_at_100_hz(
    dir: &std::path::Path,
    offline_args: &[&str],
    live_args: &[&str],
) -> std::path::PathBuf {
    let f = fixture();
    let short = shortened(dir, 300);
    let offline = dir.join("offline.npz");
    let mut args = vec!["reconstruct"];
    args.extend_from_slice(offline_args);
    args.extend_from_slice(&[
        short.to_str().unwrap(),
        "--model",
        f.model.to_str().unwrap(),
        "--out",
        offline.to_str().unwrap(),
    ]);
    let o = fastrod(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = dir.join("live.npz");
    let mut args = vec![
        "--no-filter",
        "--log",
        log.to_str().unwrap(),
        "--idle-exit",
        "1",
    ];
    args.extend_from_slice(live_args);
    let live = Live::start(&f.model, &args);
    replay(&short, &live.url(), &["--rate", "100"]);
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    assert_eq!(stat(&text, "served,"), 300, "{text}");
    assert_eq!(stat(&text, "dropped"), 0, "{text}");
    assert_reproduces(&log, &offline, 1e-12, &[]);
    log
}

#[test]
fn udp_at_100_hz_reproduces_the_offline_reconstruction() {
    // 300 frames at 100 Hz: 3 s
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    reproduces_at_100_hz(dir.path(), &["--solver", "nn+lm"], &[]);
}

/// The first `frames` frames of the fixture's recording, written to `dir/short.npz`.
fn shortened(dir: &std::path::Path, frames: usize) -> std::path::PathBuf {
    let f = fixture();
    let short = dir.join("short.npz");
    let mut rec = MarkerRecording::read_npz(&f.recording).unwrap();
    rec.time.truncate(frames);
    rec.frames.truncate(frames);
    rec.truth = rec.truth.map(|mut t| {
        t.truncate(frames);
        t
    });
    rec.write_npz(&short).unwrap();
    short
}

#[test]
fn udp_with_the_temporal_filter_reproduces_the_offline_filter() {
    // nn+map with the Kalman filter in coefficient space: the live path predicts over the
    // stream's time stamps as the offline pass does over the recording's
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let log = reproduces_at_100_hz(
        dir.path(),
        &["--solver", "nn+map", "--temporal", "filter"],
        &["--temporal", "filter", "--max-lag-ms", "25"],
    );
    let live_rec = Reconstruction::read_npz(&log).unwrap();
    assert_eq!(live_rec.solver, "nn+map+filter");
}

/// `--output udp://…?format=binary --busy-poll`: every served frame arrives as one binary
/// datagram (docs/live.md §7.2) whose numbers are the log's, bit for bit, and the log
/// still reproduces the offline reconstruction.
#[test]
fn binary_output_with_busy_poll_carries_the_logged_frames_bit_for_bit() {
    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let short = shortened(dir.path(), 300);
    let listener = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let output = format!("udp://{}?format=binary", listener.local_addr().unwrap());
    listener
        .set_read_timeout(Some(Duration::from_secs(4)))
        .unwrap();
    // collects until 4 s pass without a datagram
    let collector = std::thread::spawn(move || {
        let mut datagrams = Vec::new();
        let mut buffer = vec![0u8; 1 << 16];
        while let Ok(n) = listener.recv(&mut buffer) {
            datagrams.push(buffer[..n].to_vec());
        }
        datagrams
    });
    let log = dir.path().join("live.npz");
    let live = Live::start(
        &f.model,
        &[
            "--no-filter",
            "--log",
            log.to_str().unwrap(),
            "--idle-exit",
            "1",
            "--busy-poll",
            "--output",
            &output,
            // as in udp_round: a test machine may deschedule the loop for a while
            "--max-lag-ms",
            "25",
        ],
    );
    replay(&short, &live.url(), &["--rate", "100"]);
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    assert_eq!(stat(&text, "served,"), 300, "{text}");
    assert_eq!(stat(&text, "dropped"), 0, "{text}");
    let datagrams = collector.join().unwrap();
    assert_eq!(datagrams.len(), 300, "one datagram per served frame");
    let logged = Reconstruction::read_npz(&log).unwrap();
    let live_log = NpzIn::open(&log).unwrap();
    let frame_numbers = live_log.i64("frame", "").unwrap();
    for (k, (d, r)) in datagrams.iter().zip(&logged.frames).enumerate() {
        let o = fastrod_live::binary::decode_output(d).unwrap();
        assert_eq!(o.frame, Some(frame_numbers[k]), "frame {k}");
        assert_eq!(o.time.to_bits(), logged.time[k].to_bits(), "frame {k}");
        assert_eq!(o.position, r.posture.position, "frame {k}");
        assert_eq!(o.kappa, r.strain.kappa, "frame {k}");
        assert_eq!(o.nu, r.strain.nu, "frame {k}");
        assert_eq!(o.coefficients, r.coefficients, "frame {k}");
        assert_eq!(o.objective.to_bits(), r.objective.to_bits(), "frame {k}");
        assert_eq!(o.error.to_bits(), r.error.to_bits(), "frame {k}");
        assert_eq!(o.iterations, r.iterations, "frame {k}");
        assert_eq!((o.flagged, o.beyond_prior), (r.flagged, r.beyond_prior));
        assert_eq!(o.valid, [true; 3], "frame {k}");
        assert!(o.latency_s > 0.0 && o.solve_latency_s > 0.0 && o.latency_s < 1.0);
    }
    let offline = offline_nn_lm(dir.path(), &short, &f.model);
    assert_reproduces(&log, &offline, 1e-12, &[]);
}

#[test]
fn busy_poll_and_binary_output_are_refused_where_they_do_not_apply() {
    let f = fixture();
    let o = fastrod(&[
        "live",
        "--model",
        f.model.to_str().unwrap(),
        "--input",
        "stdin",
        "--busy-poll",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--busy-poll"), "{}", stderr(&o));
    let o = fastrod(&[
        "live",
        "--model",
        f.model.to_str().unwrap(),
        "--output",
        "udp://127.0.0.1:9?format=msgpack",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("format=msgpack") && stderr(&o).contains("?format=binary"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_smoother_and_slow_solvers_are_refused_on_a_stream() {
    let f = fixture();
    for (extra, says) in [
        (&["--temporal", "smoother"][..], "needs the whole recording"),
        (
            &["--temporal", "filter", "--solver", "nn"][..],
            "runs on the MAP refinement",
        ),
        (&["--solver", "fb"][..], "live reconstruction runs"),
        (&["--noise-position", "-0.1"][..], "--noise-position"),
    ] {
        let mut args = vec![
            "live",
            "--model",
            f.model.to_str().unwrap(),
            "--input",
            "udp://127.0.0.1:0",
        ];
        args.extend_from_slice(extra);
        let o = fastrod(&args);
        assert!(!o.status.success(), "{extra:?} was accepted");
        assert!(stderr(&o).contains(says), "{extra:?}: {}", stderr(&o));
    }
}

#[test]
fn udp_at_1_khz_reproduces_the_offline_reconstruction() {
    udp_round("1000", 1000);
}

/// Sends crafted datagrams: every fault of the input side, in one stream.
#[test]
fn malformed_unknown_missing_duplicate_out_of_order_and_restart() {
    use fastrod_core::Pose;
    use fastrod_live::MarkerNames;
    use fastrod_live::json::encode_frame;
    use fastrod_live::transport::{UdpJsonSender, parse_udp_address};

    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("live.npz");
    let live = Live::start(
        &f.model,
        &["--log", log.to_str().unwrap(), "--idle-exit", "1.5"],
    );
    let rec = MarkerRecording::read_npz(&f.recording).unwrap();
    let names = MarkerNames::default_for(3);
    let tx = UdpJsonSender::new(parse_udp_address(&live.url()).unwrap(), names.clone()).unwrap();
    let poses = |k: usize| -> Vec<Option<Pose>> {
        let fr = &rec.frames[k];
        (0..3)
            .map(|m| {
                Some(Pose {
                    lab_from_material: fr.lab_from_material[m],
                    position: fr.position[m],
                })
            })
            .collect()
    };
    let mut buf = Vec::new();
    let send = |frame: i64, k: usize, omit: [bool; 3], buf: &mut Vec<u8>| {
        encode_frame(Some(frame), rec.time[k], &names, &poses(k), &omit, buf);
        tx.send_raw(buf).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    };
    for k in 0..=10 {
        send(k as i64, k, [false; 3], &mut buf);
    }
    for bad in [
        &b"{"[..],
        b"{\"frame\": 11}",
        b"{\"frame\": 11, \"markers\": [{\"name\": \"marker1\", \"p\": [0, 0], \"q\": [0, 0, 0, 1]}]}",
        b"{\"frame\": 11, \"markers\": [{\"name\": \"marker1\", \"p\": [NaN, 0, 0], \"q\": [0, 0, 0, 1]}]}",
        b"{\"frame\": 11, \"markers\": [{\"name\": \"marker1\", \"p\": [0, 0, 0], \"q\": [0, 0, 0, 0]}]}",
        b"{\"frame\": 11, \"markers\": [{\"name\": \"marker1\", \"p\": [0, 0, 0], \"q\": [0.5, 0, 0, 0.5]}]}",
        &[0xde, 0xad, 0xbe, 0xef, 0x00][..],
    ] {
        tx.send_raw(bad).unwrap();
    }
    // an unknown marker alongside the known ones
    encode_frame(
        Some(11),
        rec.time[11],
        &names,
        &poses(11),
        &[false; 3],
        &mut buf,
    );
    let text = String::from_utf8(buf.clone()).unwrap().replacen(
        "\"markers\":[",
        "\"markers\":[{\"name\":\"wand\",\"p\":[1,2,3],\"q\":[0,0,0,1]},",
        1,
    );
    tx.send_raw(text.as_bytes()).unwrap();
    std::thread::sleep(Duration::from_millis(2));
    send(11, 11, [false; 3], &mut buf); // duplicate
    send(9, 9, [false; 3], &mut buf); // out of order
    send(12, 12, [false, true, false], &mut buf); // marker2 missing
    for k in 13..=20 {
        send(k as i64, k, [false; 3], &mut buf);
    }
    // the sender stops, then starts again from frame 0
    std::thread::sleep(Duration::from_millis(800));
    for k in 0..6 {
        send(k as i64, k, [false; 3], &mut buf);
    }
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    assert_eq!(stat(&text, "served,"), 21 + 6, "{text}");
    assert_eq!(stat(&text, "malformed"), 7, "{text}");
    assert_eq!(stat(&text, "duplicate"), 1, "{text}");
    assert_eq!(stat(&text, "out of order"), 1, "{text}");
    assert_eq!(stat(&text, "restart(s)"), 1, "{text}");
    assert_eq!(stat(&text, "occluded over"), 1, "{text}");
    assert!(text.contains("`wand` ×1"), "{text}");
    assert!(text.contains("the sender restarted"), "{text}");
    for why in [
        "markers",
        "length 3",
        "expected value",
        "markers[0].q",
        "norm",
        "UTF-8",
    ] {
        assert!(
            text.contains(why),
            "no malformed message mentions `{why}`: {text}"
        );
    }
    let npz = NpzIn::open(&log).unwrap();
    let frames = npz.i64("frame", "").unwrap();
    let expected: Vec<i64> = (0..=20).chain(0..6).collect();
    assert_eq!(frames.iter().copied().collect::<Vec<_>>(), expected);
    let valid = npz.bool("valid", "").unwrap();
    assert!(!valid[[12, 1]] && valid[[12, 0]] && valid[[11, 1]]);
    let r = Reconstruction::read_npz(&log).unwrap();
    assert!(
        !r.frames[12].flagged,
        "nn+lm serves a frame with a marker missing"
    );
    assert!(r.frames.iter().all(|f| f.objective.is_finite()));
    // raw and filtered poses differ (the filter is on) but agree on the first frame
    let raw = npz.f64("raw_marker_position", "").unwrap();
    let filtered = npz.f64("marker_position", "").unwrap();
    assert_eq!(raw[[0, 2, 0]], filtered[[0, 2, 0]]);
    assert_ne!(raw[[5, 2, 0]], filtered[[5, 2, 0]]);
    assert!(raw[[12, 1, 0]].is_nan() && filtered[[12, 1, 0]].is_nan());
}

/// The replay's own faults: dropped messages, jitter that reorders frames, an occluded
/// marker over an interval.
#[test]
fn replay_faults_drop_jitter_and_occlusion() {
    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("live.npz");
    let live = Live::start(
        &f.model,
        &["--log", log.to_str().unwrap(), "--idle-exit", "1"],
    );
    let o = fastrod(&[
        "replay",
        f.recording.to_str().unwrap(),
        "--to",
        &live.url(),
        "--rate",
        "500",
        "--drop",
        "0.05",
        "--jitter",
        "4",
        "--occlude",
        "marker2@0.2-0.4",
        "--seed",
        "7",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sent_text = stderr(&o);
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    // "replay: sent 951 messages for 1000 frames … (49 dropped, 190 markers occluded …"
    let sent: u64 = sent_text
        .split("sent ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let dropped = stat(&sent_text, "dropped,");
    assert!(dropped > 20 && dropped < 90, "{sent_text}");
    assert_eq!(sent + dropped, 1000);
    let served = stat(&text, "served,");
    let late = stat(&text, "out of order");
    assert!(late > 0, "a 4 ms jitter at 500 Hz reorders frames: {text}");
    assert_eq!(
        served + late + stat(&text, "dropped (stale)"),
        sent,
        "{text}"
    );
    assert!(stat(&text, "skipped") >= dropped, "{text}");
    let npz = NpzIn::open(&log).unwrap();
    let time = npz.f64("time", "").unwrap();
    let valid = npz.bool("valid", "").unwrap();
    for (i, t) in time.iter().enumerate() {
        let inside = (0.2..=0.4).contains(t);
        assert_eq!(valid[[i, 1]], !inside, "frame at t = {t}");
        assert!(valid[[i, 0]] && valid[[i, 2]]);
    }
    let frames: Vec<i64> = npz.i64("frame", "").unwrap().iter().copied().collect();
    assert!(
        frames.windows(2).all(|w| w[1] > w[0]),
        "frames are served in order"
    );
}

/// JSON lines in on stdin, JSON lines out on stdout, through a pipe.
#[test]
fn stdin_lines_in_json_lines_out() {
    let _g = serial();
    let f = fixture();
    let mut replay = Command::new(env!("CARGO_BIN_EXE_fastrod"))
        .args([
            "replay",
            f.recording.to_str().unwrap(),
            "--to",
            "stdout",
            "--rate",
            "2000",
            "--quiet",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let live = Command::new(env!("CARGO_BIN_EXE_fastrod"))
        // a pipe fills while the model loads: serve the frames that waited, too
        .args([
            "live",
            "--model",
            f.model.to_str().unwrap(),
            "--input",
            "stdin",
            "--no-filter",
            "--quiet",
            "--max-lag-ms",
            "10000",
        ])
        .stdin(replay.stdout.take().unwrap())
        .output()
        .unwrap();
    replay.wait().unwrap();
    assert!(live.status.success(), "{}", stderr(&live));
    let out = String::from_utf8(live.stdout.clone()).unwrap();
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 1000, "{}", stderr(&live));
    let offline = Reconstruction::read_npz(&f.offline).unwrap();
    for (k, line) in lines.iter().enumerate().step_by(97) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["frame"], k as i64);
        let tip = &v["position"][offline.arm.elements()];
        let want = offline.frames[k].posture.tip();
        for a in 0..3 {
            assert!((tip[a].as_f64().unwrap() - want[a]).abs() < 1e-12);
        }
        assert_eq!(
            v["kappa"].as_array().unwrap().len(),
            offline.arm.elements() - 1
        );
        assert!(v["latency_s"].as_f64().unwrap() > 0.0);
    }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

/// SIGINT mid-stream: a clean stop, and the log holds every served frame.
#[test]
fn sigint_mid_stream_keeps_every_served_frame() {
    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("live.npz");
    let live = Live::start(&f.model, &["--log", log.to_str().unwrap(), "--no-filter"]);
    let mut replay = Command::new(env!("CARGO_BIN_EXE_fastrod"))
        .args([
            "replay",
            f.recording.to_str().unwrap(),
            "--to",
            &live.url(),
            "--rate",
            "200",
            "--quiet",
        ])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    signal(&live.child, "-INT");
    let (status, text) = live.wait();
    let _ = replay.kill();
    let _ = replay.wait();
    assert!(status.success(), "{text}");
    let served = stat(&text, "served,");
    assert!(served > 100 && served < 1000, "{text}");
    let r = Reconstruction::read_npz(&log).unwrap();
    assert_eq!(r.frames.len() as u64, served);
    assert!(!fastrod_live::journal_path(&log).exists());
    let offline = Reconstruction::read_npz(&f.offline).unwrap();
    let frames = NpzIn::open(&log).unwrap().i64("frame", "").unwrap();
    for (i, k) in frames.iter().enumerate() {
        let d = (r.frames[i].posture.tip() - offline.frames[*k as usize].posture.tip()).norm();
        assert!(d < 1e-12, "frame {k}: {d:e}");
    }
}

/// A crash (SIGKILL) leaves the journal; `--recover` writes the log from it, also when the
/// last record was cut short.
#[test]
fn a_crash_keeps_the_journal_and_recover_writes_the_log() {
    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("live.npz");
    let mut live = Live::start(&f.model, &["--log", log.to_str().unwrap(), "--no-filter"]);
    let mut replay = Command::new(env!("CARGO_BIN_EXE_fastrod"))
        .args([
            "replay",
            f.recording.to_str().unwrap(),
            "--to",
            &live.url(),
            "--rate",
            "200",
            "--quiet",
        ])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    live.child.kill().unwrap();
    live.child.wait().unwrap();
    let _ = replay.kill();
    let _ = replay.wait();
    let journal = fastrod_live::journal_path(&log);
    assert!(journal.exists() && !log.exists());
    // a torn last write
    {
        use std::io::Write;
        let mut j = std::fs::OpenOptions::new()
            .append(true)
            .open(&journal)
            .unwrap();
        j.write_all(&[7u8; 1000]).unwrap();
    }
    // a new run refuses to overwrite the journal
    let o = fastrod(&[
        "live",
        "--model",
        f.model.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
        "--input",
        "udp://127.0.0.1:0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--recover"), "{}", stderr(&o));
    let o = fastrod(&["live", "--recover", log.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("1000 bytes"), "{}", stderr(&o));
    assert!(!journal.exists());
    let r = Reconstruction::read_npz(&log).unwrap();
    assert!(r.frames.len() > 100, "{}", r.frames.len());
    let offline = Reconstruction::read_npz(&f.offline).unwrap();
    let frames = NpzIn::open(&log).unwrap().i64("frame", "").unwrap();
    for (i, k) in frames.iter().enumerate() {
        assert_eq!(
            r.frames[i].coefficients.len(),
            offline.frames[0].coefficients.len()
        );
        let d = (r.frames[i].posture.tip() - offline.frames[*k as usize].posture.tip()).norm();
        assert!(d < 1e-12, "frame {k}: {d:e}");
    }
    let live_json = NpzIn::open(&log).unwrap().string("live", "").unwrap();
    assert!(live_json.contains("recovered"), "{live_json}");
}

/// `fastrod demo --live` on a 10-element arm, one cycle replayed ten times faster.
#[test]
fn demo_live_on_a_small_arm() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = fastrod(&[
        "demo",
        "--elements",
        "10",
        "--runs",
        "2",
        "--samples",
        "2000",
        "--epochs",
        "3",
        "--seeds",
        "1",
        "--heldout-duration",
        "0.5",
        "--no-bench",
        "--quiet",
        "--live",
        "--live-cycles",
        "1",
        "--live-speed",
        "10",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(
        report.contains("Testbed II") && report.contains("801 served"),
        "{report}"
    );
    assert!(report.contains("tip error e_t"), "{report}");
    for f in [
        "testbed2_recording.npz",
        "live_log.npz",
        "live_tip.png",
        "live_tip.svg",
        "live_tip_error.png",
        "live_postures.png",
        "live_postures.svg",
    ] {
        assert!(out.join(f).exists(), "the live demo did not write {f}");
    }
    let log = Reconstruction::read_npz(&out.join("live_log.npz")).unwrap();
    assert_eq!(log.frames.len(), 801, "8 s at 100 Hz, t = 0 included");
    // the live demo alone, with the model just trained
    let o = fastrod(&[
        "demo",
        "--live",
        "--model",
        out.join("model.fastrod").to_str().unwrap(),
        "--live-cycles",
        "1",
        "--live-speed",
        "20",
        "--out",
        dir.path().join("again").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("again/live_postures.png").exists());
}

/// A marker map whose world → base registration is calibrated from the stream's first
/// frames at rest: the arm's markers arrive under their rig names in a mocap world where
/// the base sits somewhere else, and the log reproduces the offline reconstruction of the
/// base-frame recording.
#[test]
fn marker_map_calibrated_from_the_first_frames_at_rest() {
    use fastrod_core::{Arm, MarkerFrame};
    let _g = serial();
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let arm = Arm::preset("br2").unwrap();
    let noisy = MarkerRecording::read_npz(&f.recording).unwrap();
    // 60 frames hanging at rest, then 200 frames of motion
    let mut rec = noisy.clone();
    rec.truth = None;
    rec.frames = vec![MarkerFrame::exact(&arm, arm.rest_strain()); 60];
    rec.frames.extend(noisy.frames[..200].iter().cloned());
    rec.time = (0..260).map(|k| k as f64 * 0.005).collect();
    let stream = dir.path().join("stream.npz");
    rec.write_npz(&stream).unwrap();
    let mut motion = rec.clone();
    motion.frames.drain(..60);
    motion.time.drain(..60);
    let motion_path = dir.path().join("motion.npz");
    motion.write_npz(&motion_path).unwrap();
    let offline = offline_nn_lm(dir.path(), &motion_path, &f.model);
    let map = dir.path().join("markers.toml");
    std::fs::write(
        &map,
        "arm = \"br2\"\n\n[world]\nsource = \"rest\"\n\n[[marker]]\nname = \"ring1\"\ns = 0.096\n\n[[marker]]\nname = \"ring2\"\ns = 0.192\n\n[[marker]]\nname = \"tip\"\ns = 0.288\n",
    )
    .unwrap();
    let log = dir.path().join("live.npz");
    let written = dir.path().join("calibrated.toml");
    let live = Live::start(
        &f.model,
        &[
            "--map",
            map.to_str().unwrap(),
            "--calibrate-rest",
            "50",
            "--write-map",
            written.to_str().unwrap(),
            "--no-filter",
            "--log",
            log.to_str().unwrap(),
            "--idle-exit",
            "1",
        ],
    );
    let base = "0.5,-1.25,2.0,0.2,-0.3,0.4,0.843_274_042_711_568".replace('_', "");
    replay(
        &stream,
        &live.url(),
        &[
            "--rate",
            "200",
            "--names",
            "ring1,ring2,tip",
            "--base-pose",
            &base,
        ],
    );
    let (status, text) = live.wait();
    assert!(status.success(), "{text}");
    assert!(
        text.contains("calibrated from 50 frames at rest (the world → base registration too)"),
        "{text}"
    );
    assert!(text.contains("--base-pose 0.5"), "{text}");
    assert_eq!(stat(&text, "served,"), 210, "{text}");
    let calibrated = fastrod_io::MarkerMap::read(&written).unwrap();
    assert!(calibrated.is_registered());
    // the last 200 served frames are the motion
    let a = NpzIn::open(&log).unwrap();
    let b = NpzIn::open(&offline).unwrap();
    for name in ["position", "kappa", "coefficients"] {
        let x = a.f64(name, "").unwrap();
        let y = b.f64(name, "").unwrap();
        let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let per = y.len() / 200;
        let d = x
            .iter()
            .skip(10 * per)
            .zip(y.iter())
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
            / scale;
        assert!(d < 1e-9, "`{name}` differs by {d:e} of its scale");
    }
}
