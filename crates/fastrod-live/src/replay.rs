//! Replay: a marker recording sent as a motion-capture system would send it, at its own
//! pace or a given rate, with faults on request (dropped messages, jitter, occluded
//! markers) — the test rig and the demo of the live path.

use std::time::{Duration, Instant};

use fastrod_core::Pose;
use fastrod_io::MarkerRecording;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::transport::TransportError;

/// A marker occluded over an interval of the recording's time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occlusion {
    /// The marker (model order).
    pub marker: usize,
    /// From this time \[s\] (inclusive).
    pub from: f64,
    /// To this time \[s\] (inclusive).
    pub to: f64,
}

impl Occlusion {
    /// Parses `MARKER` or `MARKER@T0-T1` (times in seconds of the recording), where the
    /// marker is its name or its 1-based number.
    ///
    /// # Errors
    /// A message naming the expected form.
    pub fn parse(spec: &str, names: &[String]) -> Result<Occlusion, String> {
        let (who, when) = match spec.split_once('@') {
            Some((w, t)) => (w, Some(t)),
            None => (spec, None),
        };
        let marker = names
            .iter()
            .position(|n| n == who)
            .or_else(|| {
                who.parse::<usize>()
                    .ok()
                    .filter(|k| (1..=names.len()).contains(k))
                    .map(|k| k - 1)
            })
            .ok_or_else(|| {
                format!(
                    "--occlude `{spec}`: `{who}` is no marker; use a name ({}) or a number 1–{}",
                    names.join(", "),
                    names.len()
                )
            })?;
        let (from, to) = match when {
            None => (f64::NEG_INFINITY, f64::INFINITY),
            Some(t) => {
                let parsed = t.split_once('-').and_then(|(a, b)| {
                    Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?))
                });
                match parsed {
                    Some((a, b)) if a.is_finite() && b.is_finite() && a <= b => (a, b),
                    _ => {
                        return Err(format!(
                            "--occlude `{spec}`: write MARKER@T0-T1 with times in seconds, T0 ≤ T1 (e.g. marker2@1.0-2.5)"
                        ));
                    }
                }
            }
        };
        Ok(Occlusion { marker, from, to })
    }
}

/// Settings of a replay.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayOptions {
    /// Frames per second (`None`: the recording's own time stamps, in real time).
    pub rate: Option<f64>,
    /// Probability that a message is not sent. (default: `0`)
    pub drop: f64,
    /// Each message is delayed by a uniform random time in `[0, jitter]`, which reorders
    /// messages when it exceeds the frame period. (default: 0)
    pub jitter: Duration,
    /// Markers left out over time intervals.
    pub occlusions: Vec<Occlusion>,
    /// The first frame number sent (frame `k` of the recording goes out as
    /// `first_frame + k`). (default: `0`)
    pub first_frame: i64,
    /// The pose of the arm's base in the mocap world: poses are sent in world
    /// coordinates. (default: identity)
    pub world_from_base: Pose,
    /// Seed of the faults. (default: `0`)
    pub seed: u64,
}

impl Default for ReplayOptions {
    fn default() -> ReplayOptions {
        ReplayOptions {
            rate: None,
            drop: 0.0,
            jitter: Duration::ZERO,
            occlusions: Vec::new(),
            first_frame: 0,
            world_from_base: Pose::IDENTITY,
            seed: 0,
        }
    }
}

impl ReplayOptions {
    /// Checks the settings.
    ///
    /// # Errors
    /// A message naming the setting.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(r) = self.rate
            && !(r.is_finite() && r > 0.0)
        {
            return Err(format!(
                "--rate {r}: give a positive number of frames per second"
            ));
        }
        if !(0.0..=1.0).contains(&self.drop) {
            return Err(format!(
                "--drop {}: give a probability in [0, 1]",
                self.drop
            ));
        }
        Ok(())
    }
}

/// One message to send: a whole frame, or one marker's pose of it.
pub struct Outgoing<'a> {
    /// Frame number.
    pub frame: i64,
    /// Time stamp \[s\].
    pub time: f64,
    /// `Some(m)`: only marker `m` (a per-marker format); `None`: the whole frame.
    pub marker: Option<usize>,
    /// World poses of every marker (`None`: occluded in the recording).
    pub poses: &'a [Option<Pose>],
    /// Markers to leave out of a whole frame (occlusion faults).
    pub omit: &'a [bool],
}

/// A mocap-like sender: JSON datagrams, JSON lines, ROS 2 messages.
pub trait MocapSender {
    /// Whether it sends one message per marker (ROS 2 topics) rather than per frame.
    fn per_marker(&self) -> bool;
    /// Sends one message.
    ///
    /// # Errors
    /// [`TransportError`].
    fn send(&mut self, message: &Outgoing<'_>) -> Result<(), TransportError>;
}

/// What a replay sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplayReport {
    /// Frames of the recording.
    pub frames: usize,
    /// Messages sent.
    pub sent: u64,
    /// Messages not sent (the drop fault).
    pub dropped: u64,
    /// Markers left out (the occlusion faults; markers already occluded in the recording
    /// are not counted).
    pub occluded: u64,
    /// Messages sent later than planned by more than a millisecond (a busy machine).
    pub late: u64,
}

struct Planned {
    at: f64,
    frame: usize,
    marker: Option<usize>,
}

/// Sends `recording` through `sender` (see the [module documentation](self)), stopping
/// early when `stop` says so.
///
/// # Errors
/// A message for options out of range, and the sender's errors.
pub fn replay(
    recording: &MarkerRecording,
    sender: &mut dyn MocapSender,
    options: &ReplayOptions,
    stop: &dyn Fn() -> bool,
) -> Result<ReplayReport, ReplayError> {
    options.validate().map_err(ReplayError::Option)?;
    let t = recording.len();
    let m = recording.marker_s.len();
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let t0 = recording.time.first().copied().unwrap_or(0.0);
    let mut plan = Vec::with_capacity(if sender.per_marker() { t * m } else { t });
    let mut report = ReplayReport {
        frames: t,
        ..ReplayReport::default()
    };
    let occluded = |k: usize, i: usize| {
        let time = recording.time[k];
        options
            .occlusions
            .iter()
            .any(|o| o.marker == i && o.from <= time && time <= o.to)
    };
    for k in 0..t {
        let base = match options.rate {
            Some(r) => k as f64 / r,
            None => recording.time[k] - t0,
        };
        let markers: Vec<Option<usize>> = if sender.per_marker() {
            (0..m).map(Some).collect()
        } else {
            vec![None]
        };
        for marker in markers {
            if let Some(i) = marker
                && (occluded(k, i) || !recording.frames[k].valid[i])
            {
                // a per-marker stream says nothing of an occluded marker
                report.occluded += u64::from(occluded(k, i) && recording.frames[k].valid[i]);
                continue;
            }
            if options.drop > 0.0 && rng.random::<f64>() < options.drop {
                report.dropped += 1;
                continue;
            }
            let jitter = if options.jitter.is_zero() {
                0.0
            } else {
                rng.random::<f64>() * options.jitter.as_secs_f64()
            };
            plan.push(Planned {
                at: base + jitter,
                frame: k,
                marker,
            });
        }
    }
    plan.sort_by(|a, b| a.at.total_cmp(&b.at));
    let mut poses = vec![None; m];
    let mut omit = vec![false; m];
    let start = Instant::now();
    for p in &plan {
        if stop() {
            break;
        }
        let due = start + Duration::from_secs_f64(p.at.max(0.0));
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        } else if now - due > Duration::from_millis(1) {
            report.late += 1;
        }
        let f = &recording.frames[p.frame];
        for i in 0..m {
            poses[i] = f.valid[i].then(|| {
                options.world_from_base.compose(&Pose {
                    lab_from_material: f.lab_from_material[i],
                    position: f.position[i],
                })
            });
            omit[i] = p.marker.is_none() && occluded(p.frame, i);
            if omit[i] && f.valid[i] {
                report.occluded += 1;
            }
        }
        sender
            .send(&Outgoing {
                frame: options.first_frame + p.frame as i64,
                time: recording.time[p.frame],
                marker: p.marker,
                poses: &poses,
                omit: &omit,
            })
            .map_err(ReplayError::Send)?;
        report.sent += 1;
    }
    Ok(report)
}

/// Why a replay stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// A setting is out of range.
    #[error("{0}")]
    Option(String),
    /// Sending failed.
    #[error(transparent)]
    Send(#[from] TransportError),
}
