//! What the two-process live tests share: one small BR2 model, a recording and its offline
//! reconstruction; a running `fastrod live`; comparisons of its log with the offline file.
#![allow(dead_code)] // each test file uses its own part

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

use fastrod_core::{Arm, MarkerNoise};
use fastrod_io::npz::NpzIn;
use fastrod_io::{MarkerRecording, Reconstruction};
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{BasisOptions, SampleOptions, StrainBasis, TrainOptions, sample, train};

use super::common::{fastrod, stderr};

/// One test at a time: the loopback streams are real time.
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

pub struct Fixture {
    _dir: tempfile::TempDir,
    /// The model.
    pub model: PathBuf,
    /// 1000 frames with noise and ground truth.
    pub recording: PathBuf,
    /// Its offline `fastrod reconstruct` (nn+lm).
    pub offline: PathBuf,
}

/// A small BR2 model, a recording and its offline reconstruction, made once.
pub fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let arm = Arm::preset("br2").unwrap();
        let ds = br2_like(&arm, 12, 20, 1);
        let basis = StrainBasis::fit_dataset(&ds, &BasisOptions::for_arm(&arm)).unwrap();
        let noise = MarkerNoise {
            position: 0.005,
            angle: 0.01,
        };
        let set = sample(
            &basis,
            &SampleOptions {
                count: 2000,
                seed: 1,
                noise,
                ..SampleOptions::default()
            },
        )
        .unwrap();
        let model = train(
            &set,
            &TrainOptions {
                epochs: 5,
                learning_rate: 3e-3,
                ..TrainOptions::default()
            },
        )
        .unwrap()
        .model;
        let model_path = dir.path().join("model.fastrod");
        model.save(&model_path).unwrap();
        let held = br2_like(&arm, 1, 1000, 42);
        let rec = MarkerRecording::from_dataset(&held, &noise, 3);
        let recording = dir.path().join("recording.npz");
        rec.write_npz(&recording).unwrap();
        let offline = offline_nn_lm(dir.path(), &recording, &model_path);
        Fixture {
            _dir: dir,
            model: model_path,
            recording,
            offline,
        }
    })
}

/// `fastrod reconstruct --solver nn+lm <recording> --model <model>` into
/// `dir/offline.npz`.
pub fn offline_nn_lm(dir: &Path, recording: &Path, model: &Path) -> PathBuf {
    let offline = dir.join("offline.npz");
    let o = fastrod(&[
        "reconstruct",
        "--solver",
        "nn+lm",
        recording.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--out",
        offline.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    offline
}

/// A running `fastrod live`, with the address it listens on.
pub struct Live {
    /// The process.
    pub child: Child,
    /// Where it listens (UDP), or the line it printed.
    pub address: String,
    stderr: std::sync::mpsc::Receiver<String>,
}

impl Live {
    /// Starts `fastrod live --input udp://127.0.0.1:0 <extra>` and waits until it listens.
    pub fn start(model: &Path, extra: &[&str]) -> Live {
        Live::spawn(model, "udp://127.0.0.1:0", extra)
    }

    /// Starts `fastrod live --input <input> <extra>` and waits until it listens.
    pub fn spawn(model: &Path, input: &str, extra: &[&str]) -> Live {
        let mut child = Command::new(env!("CARGO_BIN_EXE_fastrod"))
            .args(["live", "--model", model.to_str().unwrap(), "--input", input])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let deadline = Instant::now() + Duration::from_secs(30);
        let address = loop {
            let line = rx
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .expect("fastrod live prints where it listens");
            if let Some(rest) = line.split("listening on udp://").nth(1) {
                break rest.split([',', ' ']).next().unwrap().to_string();
            }
            if line.contains("listening on") {
                break line;
            }
        };
        Live {
            child,
            address,
            stderr: rx,
        }
    }

    pub fn url(&self) -> String {
        format!("udp://{}", self.address)
    }

    /// Waits for the process to end (it stops by --idle-exit) and returns its stderr.
    pub fn wait(mut self) -> (std::process::ExitStatus, String) {
        let status = self.child.wait().unwrap();
        let mut text = String::new();
        while let Ok(l) = self.stderr.recv_timeout(Duration::from_secs(5)) {
            text.push_str(&l);
            text.push('\n');
        }
        (status, text)
    }
}

pub fn replay(recording: &Path, to: &str, extra: &[&str]) {
    let o = fastrod(
        &[
            &["replay", recording.to_str().unwrap(), "--to", to][..],
            extra,
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `max |a − b| / max(1, max |b|)` of two arrays of the same name in two .npz files:
/// the difference relative to the array's scale (κ runs to ~20 1/m, J to ~1e3).
pub fn max_diff(a: &NpzIn, b: &NpzIn, name: &str) -> f64 {
    let x = a.f64(name, "").unwrap();
    let y = b.f64(name, "").unwrap();
    assert_eq!(x.shape(), y.shape(), "{name}");
    let scale = y
        .iter()
        .filter(|v| v.is_finite())
        .fold(1.0f64, |m, v| m.max(v.abs()));
    x.iter()
        .zip(y.iter())
        .map(|(p, q)| {
            if p.is_nan() && q.is_nan() {
                0.0
            } else {
                (p - q).abs()
            }
        })
        .fold(0.0, f64::max)
        / scale
}

/// The log reproduces the offline reconstruction: same keys, same frames, to `tol`.
pub fn assert_reproduces(log: &Path, offline: &Path, tol: f64, skip: &[&str]) {
    let a = NpzIn::open(log).unwrap();
    let b = NpzIn::open(offline).unwrap();
    for name in b.names() {
        assert!(a.has(name), "the log lacks `{name}` of fastrod reconstruct");
    }
    assert_eq!(
        a.string("solver", "").unwrap(),
        b.string("solver", "").unwrap()
    );
    for name in [
        "time",
        "position",
        "director",
        "kappa",
        "nu",
        "coefficients",
        "J",
        "error",
        "normalized_loss",
    ] {
        if skip.contains(&name) {
            continue;
        }
        let d = max_diff(&a, &b, name);
        assert!(d <= tol, "`{name}` differs by {d:e} of its scale");
        eprintln!("{name}: max difference {d:.1e} of its scale");
    }
    assert_eq!(
        a.i64("iterations", "").unwrap(),
        b.i64("iterations", "").unwrap()
    );
    assert_eq!(
        a.bool("flagged", "").unwrap(),
        b.bool("flagged", "").unwrap()
    );
    let r = Reconstruction::read_npz(log).unwrap();
    assert!(r.frames.iter().all(|f| f.latency_s > 0.0));
}

pub fn stat(text: &str, what: &str) -> u64 {
    // "… 1000 served, 0 dropped (stale), …" (the report comes last)
    let i = text
        .rfind(what)
        .unwrap_or_else(|| panic!("no `{what}` in {text}"));
    text[..i]
        .trim_end()
        .rsplit([' ', ',', '('])
        .next()
        .unwrap()
        .parse()
        .unwrap_or_else(|_| panic!("no count before `{what}` in {text}"))
}
