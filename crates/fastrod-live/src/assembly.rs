//! Frame assembly: messages in, one frame per mocap frame out.
//!
//! A frame is the newest pose of every marker for one mocap frame number (when the
//! stream numbers its frames: JSON `frame`, Vicon `frame_number`) or, without numbers,
//! for one time window (PoseStamped stamps within [`AssemblyOptions::window`] of the
//! frame's first). A whole-frame message (one JSON datagram or line) is a frame by
//! itself, its missing markers occluded. Per-marker messages (one ROS 2 message per
//! segment) are collected until every marker has either reported or reported for a later
//! frame (each topic keeps its order, so it will not report for this one any more: the
//! marker is occluded), or until [`AssemblyOptions::timeout`] has passed (markers still
//! missing then are occluded). Several frames are collected at once, since independent
//! topics do not keep their order between them; frames are served in order.
//!
//! Frames go out in order: a frame number (time) equal to one already served is a
//! *duplicate*, a smaller one is *out of order*, and both are dropped and counted — unless
//! it lies more than [`AssemblyOptions::restart_frames`] frames
//! ([`AssemblyOptions::restart_seconds`]) behind, or comes after
//! [`AssemblyOptions::restart_silence`] of silence: then the sender has *restarted*
//! (a new take, a rebooted mocap PC), and the live loop starts afresh (filter and warm
//! start reset) from it.
//!
//! No backlog: ready frames wait in order, but a frame that has waited longer than
//! [`AssemblyOptions::max_lag`] while a newer one is ready is *stale* and is dropped and
//! counted, as are the oldest beyond [`AssemblyOptions::max_ready`]. A burst (a network
//! hiccup, a busy sender) is served in full; a loop that falls behind serves the newest
//! frames and drops the rest (with `max_lag = 0`, the newest frame always wins).

use std::time::{Duration, Instant};

use fastrod_core::Pose;

use crate::message::Message;

/// Settings of the [`Assembler`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssemblyOptions {
    /// Per-marker messages without frame numbers belong to one frame when their stamps
    /// lie within this of the frame's first \[s\]; keep it below half the mocap period
    /// (mocap drivers stamp a frame's markers alike; raise it when they stamp each on
    /// receipt). (default: `0.0002`, for up to 2.5 kHz)
    pub window: f64,
    /// How long an incomplete frame of per-marker messages waits for its missing
    /// markers before it is served with them occluded (wall clock); only markers that
    /// send nothing at all need it. (default: 5 ms)
    pub timeout: Duration,
    /// A frame number this many frames or more behind the last one served means the
    /// sender restarted. (default: `100`)
    pub restart_frames: i64,
    /// Without frame numbers: a stamp this many seconds or more behind the last served
    /// means the sender restarted. (default: `1.0`)
    pub restart_seconds: f64,
    /// After this long without any message, any step back in the frame numbers or
    /// stamps means the sender restarted. (default: 0.5 s)
    pub restart_silence: Duration,
    /// A ready frame that has waited longer than this while a newer one is ready is
    /// dropped as stale. `0`: only the newest frame is ever reconstructed. (default: 2 ms)
    pub max_lag: Duration,
    /// At most this many frames wait; beyond them the oldest is dropped as stale.
    /// (default: `256`)
    pub max_ready: usize,
}

impl Default for AssemblyOptions {
    fn default() -> AssemblyOptions {
        AssemblyOptions {
            window: 0.0002,
            timeout: Duration::from_millis(5),
            restart_frames: 100,
            restart_seconds: 1.0,
            restart_silence: Duration::from_millis(500),
            max_lag: Duration::from_millis(2),
            max_ready: 256,
        }
    }
}

impl AssemblyOptions {
    /// Checks the settings.
    ///
    /// # Errors
    /// A message naming the setting.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.window.is_finite() && self.window >= 0.0) {
            return Err(format!(
                "the assembly window = {} s must be ≥ 0",
                self.window
            ));
        }
        if self.restart_frames < 1 {
            return Err(format!(
                "restart after {} frames: must be ≥ 1",
                self.restart_frames
            ));
        }
        if self.max_ready == 0 {
            return Err("at most 0 waiting frames: allow at least 1 (the newest)".into());
        }
        if self.timeout.is_zero() {
            return Err("the assembly timeout must be positive".into());
        }
        if !(self.restart_seconds.is_finite() && self.restart_seconds > 0.0) {
            return Err(format!(
                "restart after {} s back in time: must be > 0",
                self.restart_seconds
            ));
        }
        Ok(())
    }
}

/// An assembled frame: marker poses in the mocap world frame, `None` for occluded.
#[derive(Clone, Debug, PartialEq)]
pub struct AssembledFrame {
    /// The mocap frame number, when the stream has them.
    pub frame: Option<i64>,
    /// The sender's stamp \[s\], when it has one.
    pub time: Option<f64>,
    /// The sender's ROS stamp, exactly, when it sent one.
    pub stamp: Option<(i32, u32)>,
    /// When the newest message of the frame was received.
    pub received: Instant,
    /// Per marker (model order), the pose, or `None` when occluded.
    pub poses: Vec<Option<Pose>>,
    /// The sender restarted before this frame: start afresh.
    pub after_restart: bool,
}

impl AssembledFrame {
    fn empty(markers: usize, now: Instant) -> AssembledFrame {
        AssembledFrame {
            frame: None,
            time: None,
            stamp: None,
            received: now,
            poses: vec![None; markers],
            after_restart: false,
        }
    }
}

/// Counts of what the assembler dropped or noticed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AssemblyCounts {
    /// Frames assembled (served to the loop, or dropped as stale).
    pub assembled: u64,
    /// Messages of a frame already served (dropped).
    pub duplicates: u64,
    /// Messages of a frame older than the last served (dropped).
    pub out_of_order: u64,
    /// Sender restarts (the loop started afresh).
    pub restarts: u64,
    /// Frames that were ready but dropped before they were taken because newer ones
    /// filled the queue (the loop fell behind).
    pub stale: u64,
    /// Frame numbers skipped in the sequence (frames the sender numbered but that never
    /// arrived).
    pub skipped: u64,
}

/// Which frame a message belongs to.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Key {
    frame: Option<i64>,
    time: Option<f64>,
}

/// How a key relates to another (`Less`: earlier).
fn compare(a: &Key, b: &Key) -> Option<std::cmp::Ordering> {
    match (a.frame, b.frame) {
        (Some(x), Some(y)) => Some(x.cmp(&y)),
        _ => match (a.time, b.time) {
            (Some(x), Some(y)) => x.partial_cmp(&y),
            _ => None,
        },
    }
}

/// Whether an open frame has a marker's message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Seen {
    /// Not yet.
    No,
    /// Yes.
    Yes,
    /// No, and a later frame's message of that marker has come: it will not.
    Missing,
}

struct Pending {
    key: Key,
    first_received: Instant,
    frame: AssembledFrame,
    seen: Vec<Seen>,
    seen_count: usize,
    missing_count: usize,
}

/// Frames of per-marker messages collected at once at most (independent topics do not
/// keep order between them, and a busy receiver delivers them in bursts).
const OPEN_FRAMES: usize = 32;

/// Turns messages into frames (see the [module documentation](self)).
pub struct Assembler {
    options: AssemblyOptions,
    markers: usize,
    open: Vec<Pending>,
    spare: Vec<Pending>,
    ready: std::collections::VecDeque<AssembledFrame>,
    spare_frames: Vec<AssembledFrame>,
    last_served: Option<Key>,
    last_activity: Option<Instant>,
    restart_next: bool,
    counts: AssemblyCounts,
}

impl Assembler {
    /// An assembler for `markers` markers.
    #[must_use]
    pub fn new(markers: usize, options: AssemblyOptions) -> Assembler {
        Assembler {
            options,
            markers,
            open: Vec::with_capacity(OPEN_FRAMES),
            spare: Vec::with_capacity(OPEN_FRAMES),
            ready: std::collections::VecDeque::with_capacity(options.max_ready + 1),
            spare_frames: Vec::with_capacity(options.max_ready + 2),
            last_served: None,
            last_activity: None,
            restart_next: false,
            counts: AssemblyCounts::default(),
        }
    }

    /// What was dropped or noticed so far.
    #[must_use]
    pub fn counts(&self) -> AssemblyCounts {
        self.counts
    }

    /// When the oldest incomplete frame times out, if there is one.
    #[must_use]
    pub fn deadline(&self) -> Option<Instant> {
        self.open
            .first()
            .map(|p| p.first_received + self.options.timeout)
    }

    /// Serves the incomplete frames that have waited past their timeout.
    pub fn poll(&mut self, now: Instant) {
        while self.deadline().is_some_and(|d| now >= d) {
            self.flush_oldest();
        }
    }

    /// Whether a frame is ready.
    #[must_use]
    pub fn has_ready(&self) -> bool {
        !self.ready.is_empty()
    }

    /// Frames ready.
    #[must_use]
    pub fn ready_count(&self) -> usize {
        self.ready.len()
    }

    /// Takes the oldest ready frame that is not stale at `now` (see the [module
    /// documentation](self)), swapping buffers with `into` (no allocation once warm).
    pub fn take_ready(&mut self, into: &mut AssembledFrame, now: Instant) -> bool {
        while self.ready.len() > 1
            && self
                .ready
                .front()
                .is_some_and(|f| now.saturating_duration_since(f.received) > self.options.max_lag)
        {
            self.drop_oldest();
        }
        match self.ready.pop_front() {
            Some(mut f) => {
                std::mem::swap(into, &mut f);
                if f.poses.len() == self.markers {
                    self.spare_frames.push(f);
                }
                true
            }
            None => false,
        }
    }

    /// Feeds one message received at `received`.
    pub fn push(&mut self, message: &Message, received: Instant) {
        let key = Key {
            frame: message.frame,
            time: message.time,
        };
        let silent = self
            .last_activity
            .is_some_and(|t| received.saturating_duration_since(t) >= self.options.restart_silence);
        self.last_activity = Some(received);
        // against the last served frame: duplicate, out of order, or a restart
        if let Some(last) = self.last_served {
            // a straggler of the frame just served (stamps within the window)
            if !message.whole_frame
                && key.frame.is_none()
                && let (Some(t), Some(l)) = (key.time, last.time)
                && (t - l).abs() <= self.options.window
            {
                self.counts.duplicates += 1;
                return;
            }
            match compare(&key, &last) {
                Some(std::cmp::Ordering::Greater) | None => {}
                Some(order) => {
                    if silent || self.is_restart(&key, &last) {
                        self.restart();
                    } else {
                        if order == std::cmp::Ordering::Equal {
                            self.counts.duplicates += 1;
                        } else {
                            self.counts.out_of_order += 1;
                        }
                        return;
                    }
                }
            }
        }
        if message.whole_frame {
            // a frame by itself: serve what was open before it, then it
            while !self.open.is_empty() {
                self.flush_oldest();
            }
            let mut f = self.fresh_frame(received);
            f.frame = key.frame;
            f.time = key.time;
            f.stamp = message.stamp;
            for r in &message.readings {
                f.poses[r.marker] = r.pose;
            }
            self.serve(key, f);
            return;
        }
        // one marker's part of a frame: join the open frame of its key, or open one
        let same = |a: &Key, b: &Key| match (a.frame, b.frame) {
            (Some(x), Some(y)) => x == y,
            _ => match (a.time, b.time) {
                (Some(x), Some(y)) => (x - y).abs() <= self.options.window,
                _ => false,
            },
        };
        let index = match self.open.iter().position(|p| same(&key, &p.key)) {
            Some(i) => i,
            None => {
                if self
                    .open
                    .first()
                    .is_some_and(|p| compare(&key, &p.key) == Some(std::cmp::Ordering::Less))
                {
                    // a late part of a frame that later ones have overtaken
                    self.counts.out_of_order += 1;
                    return;
                }
                if self.open.len() == OPEN_FRAMES {
                    self.flush_oldest();
                }
                let mut p = self.spare.pop().unwrap_or_else(|| Pending {
                    key,
                    first_received: received,
                    frame: AssembledFrame::empty(self.markers, received),
                    seen: vec![Seen::No; self.markers],
                    seen_count: 0,
                    missing_count: 0,
                });
                p.key = key;
                p.first_received = received;
                p.frame.frame = key.frame;
                p.frame.time = key.time;
                p.frame.stamp = message.stamp;
                p.frame.poses.fill(None);
                p.seen.fill(Seen::No);
                p.seen_count = 0;
                p.missing_count = 0;
                // keep the open frames in order
                let at = self
                    .open
                    .iter()
                    .position(|q| compare(&key, &q.key) == Some(std::cmp::Ordering::Less))
                    .unwrap_or(self.open.len());
                self.open.insert(at, p);
                at
            }
        };
        let p = &mut self.open[index];
        p.frame.received = received;
        for r in &message.readings {
            p.frame.poses[r.marker] = r.pose;
            if p.seen[r.marker] != Seen::Yes {
                if p.seen[r.marker] == Seen::Missing {
                    p.missing_count -= 1;
                }
                p.seen[r.marker] = Seen::Yes;
                p.seen_count += 1;
            }
        }
        // each topic keeps its order: older frames still without these markers will not
        // get them
        for older in &mut self.open[..index] {
            for r in &message.readings {
                if older.seen[r.marker] == Seen::No {
                    older.seen[r.marker] = Seen::Missing;
                    older.missing_count += 1;
                }
            }
        }
        // serve, in order, the frames whose every marker has come or is known missing
        while self
            .open
            .first()
            .is_some_and(|p| p.seen_count + p.missing_count == self.markers)
        {
            self.flush_oldest();
        }
    }

    fn is_restart(&self, key: &Key, last: &Key) -> bool {
        match (key.frame, last.frame) {
            (Some(a), Some(b)) => b - a >= self.options.restart_frames,
            _ => match (key.time, last.time) {
                (Some(a), Some(b)) => b - a >= self.options.restart_seconds,
                _ => false,
            },
        }
    }

    fn restart(&mut self) {
        self.counts.restarts += 1;
        self.last_served = None;
        self.spare.append(&mut self.open);
        self.restart_next = true;
    }

    fn fresh_frame(&mut self, received: Instant) -> AssembledFrame {
        let mut f = self
            .spare_frames
            .pop()
            .unwrap_or_else(|| AssembledFrame::empty(self.markers, received));
        f.received = received;
        f.poses.fill(None);
        f.frame = None;
        f.time = None;
        f.stamp = None;
        f.after_restart = false;
        f
    }

    fn flush_oldest(&mut self) {
        if self.open.is_empty() {
            return;
        }
        let mut p = self.open.remove(0);
        let mut f = self.fresh_frame(p.frame.received);
        std::mem::swap(&mut f, &mut p.frame);
        let key = p.key;
        self.spare.push(p);
        self.serve(key, f);
    }

    fn serve(&mut self, key: Key, mut frame: AssembledFrame) {
        if let (Some(last), Some(now)) = (self.last_served.and_then(|k| k.frame), key.frame)
            && now > last + 1
        {
            self.counts.skipped += (now - last - 1) as u64;
        }
        self.last_served = Some(key);
        self.counts.assembled += 1;
        frame.after_restart = std::mem::take(&mut self.restart_next);
        self.ready.push_back(frame);
        while self.ready.len() > self.options.max_ready {
            self.drop_oldest();
        }
    }

    /// Drops the oldest waiting frame as stale; a restart flag carries over to the frame
    /// after it.
    fn drop_oldest(&mut self) {
        let old = self.ready.pop_front().expect("not empty");
        self.counts.stale += 1;
        if old.after_restart
            && let Some(next) = self.ready.front_mut()
        {
            next.after_restart = true;
        }
        self.spare_frames.push(old);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::Reading;
    use fastrod_core::Vec3;

    fn pose(x: f64) -> Option<Pose> {
        Some(Pose {
            position: Vec3::new(x, 0.0, 0.0),
            ..Pose::IDENTITY
        })
    }

    fn whole(frame: Option<i64>, time: Option<f64>, markers: &[usize]) -> Message {
        Message {
            frame,
            time,
            whole_frame: true,
            stamp: None,
            readings: markers
                .iter()
                .map(|&m| Reading {
                    marker: m,
                    pose: pose(m as f64),
                })
                .collect(),
            unknown: vec![],
        }
    }

    fn part(frame: Option<i64>, time: Option<f64>, marker: usize) -> Message {
        Message {
            whole_frame: false,
            ..whole(frame, time, &[marker])
        }
    }

    fn take(a: &mut Assembler) -> Option<AssembledFrame> {
        let mut f = AssembledFrame::empty(3, Instant::now());
        a.take_ready(&mut f, Instant::now()).then_some(f)
    }

    #[test]
    fn whole_frames_duplicates_out_of_order_skips_and_restarts() {
        let t0 = Instant::now();
        let mut a = Assembler::new(3, AssemblyOptions::default());
        a.push(&whole(Some(1000), Some(10.0), &[0, 1, 2]), t0);
        let f = take(&mut a).unwrap();
        assert_eq!((f.frame, f.poses.iter().flatten().count()), (Some(1000), 3));
        assert!(!f.after_restart);
        // a marker left out is occluded
        a.push(&whole(Some(1001), Some(10.01), &[0, 2]), t0);
        let f = take(&mut a).unwrap();
        assert!(f.poses[1].is_none() && f.poses[2].is_some());
        // duplicate, out of order, then two frames skipped
        a.push(&whole(Some(1001), Some(10.01), &[0, 1, 2]), t0);
        a.push(&whole(Some(999), Some(9.99), &[0, 1, 2]), t0);
        assert!(take(&mut a).is_none());
        a.push(&whole(Some(1004), Some(10.04), &[0, 1, 2]), t0);
        assert_eq!(take(&mut a).unwrap().frame, Some(1004));
        // a restart: far behind
        a.push(&whole(Some(0), Some(0.0), &[0, 1, 2]), t0);
        let f = take(&mut a).unwrap();
        assert!(f.after_restart && f.frame == Some(0));
        // a restart: slightly behind but after silence
        a.push(&whole(Some(5), Some(0.05), &[0, 1, 2]), t0);
        take(&mut a).unwrap();
        a.push(
            &whole(Some(1), Some(0.01), &[0, 1, 2]),
            t0 + Duration::from_secs(1),
        );
        assert!(take(&mut a).unwrap().after_restart);
        let c = a.counts();
        assert_eq!(
            (c.duplicates, c.out_of_order, c.restarts, c.skipped, c.stale),
            (1, 1, 2, 2 + 4, 0),
            "{c:?}"
        );
    }

    #[test]
    fn no_backlog_and_the_newest_frame_wins() {
        let t0 = Instant::now();
        let strict = AssemblyOptions {
            max_lag: Duration::ZERO,
            ..AssemblyOptions::default()
        };
        let mut a = Assembler::new(3, strict);
        for k in 0..5 {
            a.push(&whole(Some(k), None, &[0, 1, 2]), t0);
        }
        assert_eq!(take(&mut a).unwrap().frame, Some(4));
        assert!(take(&mut a).is_none());
        assert_eq!(a.counts().stale, 4);
        assert_eq!(a.counts().assembled, 5);
        // a burst is served in full and in order while it is fresh …
        let mut a = Assembler::new(3, AssemblyOptions::default());
        let now = Instant::now();
        for k in 0..5 {
            a.push(&whole(Some(k), None, &[0, 1, 2]), now);
        }
        let mut f = AssembledFrame::empty(3, now);
        assert!(a.take_ready(&mut f, now + Duration::from_millis(1)));
        assert_eq!(f.frame, Some(0));
        // … but what waited past the lag while newer frames are ready is stale
        assert!(a.take_ready(&mut f, now + Duration::from_millis(3)));
        assert_eq!(f.frame, Some(4));
        assert_eq!(a.counts().stale, 3);
        // and the queue is bounded
        let mut a = Assembler::new(
            3,
            AssemblyOptions {
                max_ready: 3,
                ..AssemblyOptions::default()
            },
        );
        for k in 0..5 {
            a.push(&whole(Some(k), None, &[0, 1, 2]), now);
        }
        assert_eq!(a.ready_count(), 3);
        let order: Vec<_> = (0..3)
            .map(|_| {
                a.take_ready(&mut f, now);
                f.frame.unwrap()
            })
            .collect();
        assert_eq!(order, vec![2, 3, 4]);
        assert_eq!(a.counts().stale, 2);
    }

    #[test]
    fn per_marker_messages_by_frame_number_and_by_time() {
        let t0 = Instant::now();
        let mut a = Assembler::new(3, AssemblyOptions::default());
        a.push(&part(Some(1), None, 0), t0);
        a.push(&part(Some(1), None, 2), t0);
        assert!(!a.has_ready());
        a.push(&part(Some(1), None, 1), t0);
        assert_eq!(take(&mut a).unwrap().poses.iter().flatten().count(), 3);
        // a marker of frame 2 that comes after frame 3 has begun is still taken
        a.push(&part(Some(2), None, 0), t0);
        a.push(&part(Some(2), None, 2), t0);
        a.push(&part(Some(3), None, 0), t0);
        a.push(&part(Some(2), None, 1), t0);
        let f = take(&mut a).unwrap();
        assert_eq!(f.frame, Some(2));
        assert!(f.poses.iter().all(Option::is_some));
        // marker 1 missing from frame 3: served as soon as marker 1 reports for frame 4 …
        a.push(&part(Some(3), None, 2), t0);
        a.push(&part(Some(4), None, 0), t0);
        assert!(!a.has_ready());
        a.push(&part(Some(4), None, 1), t0);
        let f = take(&mut a).unwrap();
        assert_eq!(f.frame, Some(3));
        assert!(f.poses[1].is_none() && f.poses[2].is_some());
        assert!(!a.has_ready());
        // … or when its timeout passes (a marker that sends nothing)
        a.push(&part(Some(5), None, 0), t0);
        assert!(a.deadline().is_some());
        a.poll(t0 + Duration::from_millis(100));
        assert_eq!(take(&mut a).unwrap().frame, Some(4));
        assert_eq!(take(&mut a).unwrap().frame, Some(5));
        // by time window
        let mut a = Assembler::new(3, AssemblyOptions::default());
        a.push(&part(None, Some(1.0), 0), t0);
        a.push(&part(None, Some(1.0001), 1), t0);
        a.push(&part(None, Some(1.01), 2), t0);
        // marker 2 reported for a later frame: the first is complete as it is
        let f = take(&mut a).unwrap();
        assert_eq!(f.time, Some(1.0));
        assert!(f.poses[2].is_none() && f.poses[1].is_some());
        a.push(&part(None, Some(1.01005), 0), t0);
        a.push(&part(None, Some(1.00015), 1), t0); // a straggler of the first frame
        a.push(&part(None, Some(1.0101), 1), t0);
        assert_eq!(take(&mut a).unwrap().time, Some(1.01));
        assert_eq!(a.counts().duplicates, 1);
        // a late part of a frame overtaken by a later one
        a.push(&part(None, Some(1.005), 2), t0);
        assert_eq!(a.counts().out_of_order, 1);
    }
}
