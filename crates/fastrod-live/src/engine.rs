//! The real-time loop: receive, assemble, filter, reconstruct, publish, log.
//!
//! One thread does it all, so a frame goes from the socket to the published output
//! without a hand-over between threads. After a frame is ready, everything already
//! waiting in the transport is read first, and a frame that has waited longer than
//! [`AssemblyOptions::max_lag`] while a newer one is ready is dropped and counted as
//! stale: a burst is served in full, a loop that falls behind serves the newest frames,
//! and no backlog builds up (with `max_lag = 0`, the newest frame always wins). The log is written after publication, off
//! the latency path; it is synced to disk by a thread of its own.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use fastrod_core::{MarkerFrame, Pose};
use fastrod_io::{MarkerMap, Registration};
use fastrod_solve::{FrameResult, Reconstructor, SolveError};

use crate::assembly::{AssembledFrame, Assembler, AssemblyOptions};
use crate::filter::{FilterGains, PoseFilter};
use crate::log::{LiveLog, LogError, LogRecord};
use crate::message::{DecodeError, MarkerNames, Message};
use crate::stats::{LiveStats, Quantiles};
use crate::transport::{Published, Receipt, Sink, Source, TransportError, stamp_of};

/// Why the loop stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LiveError {
    /// The input or an output failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The log could not be written.
    #[error(transparent)]
    Log(#[from] LogError),
    /// A setting is out of range.
    #[error("{0}")]
    Option(String),
}

/// Settings of the live loop.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveOptions {
    /// Frame assembly.
    pub assembly: AssemblyOptions,
    /// The per-marker filter (`None`: off, `--no-filter`). (default: the reference's gains
    /// 0.1)
    pub filter: Option<FilterGains>,
    /// The marker map (docs/markers.md): the stream's marker names, the registration
    /// `base_from_world` (given, or from a tracked base body) and each marker's
    /// calibration `body_from_material`. (default: `None`: the markers in the model's
    /// order under `marker1` … `markerM`, in the arm's base frame)
    pub map: Option<MarkerMap>,
    /// Calibrate the map from this many frames of the arm at rest first (every marker
    /// seen), with `MarkerMap::calibrate`: the registration when the map's `[world]` is
    /// `"rest"` (or there is no map), and each marker's offset. `0`: off. (default: `0`)
    pub calibrate_rest: usize,
    /// Stop after this long without any message (once one came). (default: never)
    pub idle_exit: Option<Duration>,
    /// Stop after serving this many frames. (default: never)
    pub max_frames: Option<u64>,
    /// How often the loop looks at the stop flag while nothing arrives. (default: 50 ms)
    pub poll: Duration,
}

impl Default for LiveOptions {
    fn default() -> LiveOptions {
        LiveOptions {
            assembly: AssemblyOptions::default(),
            filter: Some(FilterGains::default()),
            map: None,
            calibrate_rest: 0,
            idle_exit: None,
            max_frames: None,
            poll: Duration::from_millis(50),
        }
    }
}

impl LiveOptions {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`LiveError::Option`] naming it.
    pub fn validate(&self) -> Result<(), LiveError> {
        self.assembly.validate().map_err(LiveError::Option)?;
        if let Some(g) = &self.filter {
            g.validate().map_err(LiveError::Option)?;
        }
        if let Some(map) = &self.map
            && !map.is_registered()
            && self.calibrate_rest == 0
        {
            return Err(LiveError::Option(
                "the marker map's [world] is `rest`: calibrate the map first (`fastrod calibrate`), or from the stream's first frames at rest (--calibrate-rest N)".into(),
            ));
        }
        if self.poll.is_zero() {
            return Err(LiveError::Option(
                "the poll interval must be positive".into(),
            ));
        }
        Ok(())
    }
}

/// Something the operator should hear about (the binary prints these).
#[derive(Debug)]
pub enum LiveEvent<'a> {
    /// A malformed message (the first ten of a run, then every 1000th).
    Malformed {
        /// How many so far.
        count: u64,
        /// Why.
        error: &'a DecodeError,
    },
    /// A marker name the layout does not know, the first time it is seen.
    UnknownName(&'a str),
    /// The sender restarted: filter and warm start were reset.
    Restart,
    /// The map was calibrated from the first frames at rest.
    Calibrated(&'a MarkerMap),
    /// A frame the reconstructor refused.
    Refused(&'a SolveError),
    /// A publication failed (the first few, then every 1000th).
    PublishFailed {
        /// The sink.
        sink: String,
        /// Why.
        error: &'a TransportError,
    },
}

/// What one [`LiveEngine::step`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Nothing arrived within the wait.
    Idle,
    /// Messages arrived; no frame was served.
    Received,
    /// A frame was served.
    Served,
    /// The input ended, an output closed, or a limit was reached: stop.
    Finished,
}

/// The names a stream must use for `map`: its markers in order, then, for a `rigid-body`
/// registration, the base body.
#[must_use]
pub fn stream_names(map: &MarkerMap) -> MarkerNames {
    let mut names = map.names();
    if let Registration::RigidBody { name, .. } = &map.registration {
        names.push(name.clone());
    }
    MarkerNames::new(names).expect("a map's names are unique and not empty")
}

/// The live loop's state (see the [module documentation](self)).
pub struct LiveEngine<'a> {
    reconstructor: Reconstructor,
    sinks: Vec<Box<dyn Sink + 'a>>,
    log: Option<LiveLog>,
    options: LiveOptions,
    map: MarkerMap,
    names: MarkerNames,
    assembler: Assembler,
    filters: Vec<PoseFilter>,
    /// Rest frames (world body poses) and base bodies, while calibrating.
    calibration: Option<(Vec<MarkerFrame>, Vec<Option<Pose>>)>,
    message: Message,
    ready: AssembledFrame,
    /// One frame of body poses in the mocap world.
    world: MarkerFrame,
    /// The frame registered into the base frame.
    base: MarkerFrame,
    raw: Vec<Option<Pose>>,
    filtered: Vec<Option<Pose>>,
    frame: MarkerFrame,
    stats: LiveStats,
    latencies: Vec<f64>,
    solve_latencies: Vec<f64>,
    stale_published: u64,
    started: Instant,
    last_message: Option<Instant>,
    /// The input has ended.
    closed: bool,
    finished: bool,
}

impl<'a> LiveEngine<'a> {
    /// A loop over `reconstructor`, publishing to `sinks` and logging to `log`.
    ///
    /// # Errors
    /// [`LiveError::Option`] for settings out of range or a map made for another arm.
    pub fn new(
        reconstructor: Reconstructor,
        sinks: Vec<Box<dyn Sink + 'a>>,
        log: Option<LiveLog>,
        options: LiveOptions,
    ) -> Result<LiveEngine<'a>, LiveError> {
        options.validate()?;
        let arm = reconstructor.arm().clone();
        let m = arm.marker_count();
        let map = match &options.map {
            Some(map) => {
                map.check_for(&arm, "the marker map")
                    .map_err(|e| LiveError::Option(e.to_string()))?;
                map.clone()
            }
            None => MarkerMap::for_arm(&arm, &MarkerMap::default_names(m), Pose::IDENTITY),
        };
        let names = stream_names(&map);
        let streamed = names.len();
        let now = Instant::now();
        Ok(LiveEngine {
            assembler: Assembler::new(streamed, options.assembly),
            filters: vec![PoseFilter::new(options.filter.unwrap_or_default()); m],
            calibration: (options.calibrate_rest > 0).then(|| (Vec::new(), Vec::new())),
            map,
            names,
            message: Message::default(),
            ready: AssembledFrame {
                frame: None,
                time: None,
                stamp: None,
                received: now,
                poses: vec![None; streamed],
                after_restart: false,
            },
            world: MarkerFrame::empty(m),
            base: MarkerFrame::empty(m),
            raw: vec![None; m],
            filtered: vec![None; m],
            frame: MarkerFrame::empty(m),
            stats: LiveStats::default(),
            latencies: Vec::with_capacity(1 << 16),
            solve_latencies: Vec::with_capacity(1 << 16),
            stale_published: 0,
            started: now,
            last_message: None,
            closed: false,
            finished: false,
            reconstructor,
            sinks,
            log,
            options,
        })
    }

    /// The statistics so far.
    #[must_use]
    pub fn stats(&self) -> LiveStats {
        let mut s = self.stats.clone();
        let c = self.assembler.counts();
        s.assembled = c.assembled;
        s.dropped = c.stale;
        s.duplicates = c.duplicates;
        s.out_of_order = c.out_of_order;
        s.restarts = c.restarts;
        s.skipped = c.skipped;
        s.latency = Quantiles::of(&self.latencies);
        s.solve_latency = Quantiles::of(&self.solve_latencies);
        s.wall_s = self.started.elapsed().as_secs_f64();
        s
    }

    /// The marker map in use (calibrated once the rest frames are in).
    #[must_use]
    pub fn map(&self) -> &MarkerMap {
        &self.map
    }

    /// The names the stream must use ([`stream_names`] of the map).
    #[must_use]
    pub fn names(&self) -> &MarkerNames {
        &self.names
    }

    /// The receipt → published time of the last served frame \[s\].
    #[must_use]
    pub fn last_latency(&self) -> f64 {
        self.latencies.last().copied().unwrap_or(f64::NAN)
    }

    /// The last served frame's reconstruction.
    #[must_use]
    pub fn last_result(&self) -> &FrameResult {
        self.reconstructor.result()
    }

    /// Runs until `stop` is set, the input ends, an output closes or a limit is reached.
    ///
    /// # Errors
    /// [`LiveError`] when the input, an output or the log fails.
    pub fn run(
        &mut self,
        source: &mut dyn Source,
        stop: &AtomicBool,
        events: &mut dyn FnMut(LiveEvent<'_>),
    ) -> Result<(), LiveError> {
        while !stop.load(Ordering::Relaxed) {
            if self.step(source, self.options.poll, events)? == Step::Finished {
                break;
            }
        }
        Ok(())
    }

    /// Waits up to `wait` for input, reads what else is waiting, and serves the newest
    /// ready frame.
    ///
    /// # Errors
    /// [`LiveError`] when the input, an output or the log fails.
    pub fn step(
        &mut self,
        source: &mut dyn Source,
        wait: Duration,
        events: &mut dyn FnMut(LiveEvent<'_>),
    ) -> Result<Step, LiveError> {
        if self.finished {
            return Ok(Step::Finished);
        }
        let wait = if self.assembler.has_ready() {
            // frames are waiting: take only what has arrived, then serve
            Duration::ZERO
        } else {
            match self.assembler.deadline() {
                Some(d) => wait.min(d.saturating_duration_since(Instant::now())),
                None => wait,
            }
        };
        let mut outcome = Step::Idle;
        if !self.closed {
            match source.receive(wait, &mut self.message)? {
                Receipt::Timeout => {}
                Receipt::Closed => self.closed = true,
                r => {
                    self.take(r, events);
                    outcome = Step::Received;
                }
            }
        }
        // no backlog: read what is already waiting before serving, so that frames the loop
        // cannot catch up with are dropped
        if !self.closed && (self.assembler.has_ready() || outcome == Step::Received) {
            for _ in 0..4096 {
                match source.receive(Duration::ZERO, &mut self.message)? {
                    Receipt::Timeout => break,
                    Receipt::Closed => {
                        self.closed = true;
                        break;
                    }
                    r => self.take(r, events),
                }
            }
        }
        let now = Instant::now();
        if self.closed {
            // the input has ended: serve what is pending, then stop
            self.assembler.poll(now + Duration::from_secs(3600));
        } else {
            self.assembler.poll(now);
        }
        if self.assembler.has_ready() {
            let mut ready = std::mem::replace(
                &mut self.ready,
                AssembledFrame {
                    frame: None,
                    time: None,
                    stamp: None,
                    received: now,
                    poses: Vec::new(),
                    after_restart: false,
                },
            );
            self.assembler.take_ready(&mut ready, Instant::now());
            let go_on = self.serve(&ready, events)?;
            self.ready = ready;
            outcome = Step::Served;
            if !go_on {
                self.finished = true;
            }
        }
        if self.closed && !self.assembler.has_ready() {
            self.finished = true;
        }
        if let (Some(limit), Some(last)) = (self.options.idle_exit, self.last_message)
            && now.saturating_duration_since(last) >= limit
        {
            self.finished = true;
        }
        if self.finished {
            return Ok(Step::Finished);
        }
        Ok(outcome)
    }

    fn take(&mut self, receipt: Receipt, events: &mut dyn FnMut(LiveEvent<'_>)) {
        match receipt {
            Receipt::Message(at) => {
                self.stats.received += 1;
                self.last_message = Some(at);
                for name in &self.message.unknown {
                    match self.stats.unknown_names.iter_mut().find(|(n, _)| n == name) {
                        Some((_, k)) => *k += 1,
                        None => {
                            if self.stats.unknown_names.len() < 64 {
                                self.stats.unknown_names.push((name.clone(), 1));
                            }
                            events(LiveEvent::UnknownName(name));
                        }
                    }
                }
                self.assembler.push(&self.message, at);
            }
            Receipt::Malformed(at, error) => {
                self.stats.received += 1;
                self.stats.malformed += 1;
                self.last_message = Some(at);
                let k = self.stats.malformed;
                if k <= 10 || k.is_multiple_of(1000) {
                    events(LiveEvent::Malformed {
                        count: k,
                        error: &error,
                    });
                }
            }
            Receipt::Timeout | Receipt::Closed => {}
        }
    }

    /// Registers, filters, reconstructs, publishes and logs one frame; `false`: stop.
    fn serve(
        &mut self,
        ready: &AssembledFrame,
        events: &mut dyn FnMut(LiveEvent<'_>),
    ) -> Result<bool, LiveError> {
        if ready.after_restart {
            self.reconstructor.reset();
            for f in &mut self.filters {
                f.reset();
            }
            events(LiveEvent::Restart);
        }
        let m = self.raw.len();
        for i in 0..m {
            match &ready.poses[i] {
                Some(p) => {
                    self.world.position[i] = p.position;
                    self.world.lab_from_material[i] = p.lab_from_material;
                    self.world.valid[i] = true;
                }
                None => self.world.valid[i] = false,
            }
        }
        let base_body = ready.poses.get(m).copied().flatten();
        if let Some((frames, bodies)) = &mut self.calibration {
            let needs_body = matches!(self.map.registration, Registration::RigidBody { .. });
            if self.world.valid.iter().all(|v| *v) && (!needs_body || base_body.is_some()) {
                frames.push(self.world.clone());
                bodies.push(base_body);
                self.stats.calibration_frames += 1;
            }
            if frames.len() >= self.options.calibrate_rest {
                let mut map = self.map.clone();
                if self.options.map.is_none() {
                    // no map: fit the registration too
                    map.registration = Registration::Rest;
                }
                let source = format!("the first {} frames of the live stream", frames.len());
                let calibrated = map
                    .calibrate(
                        self.reconstructor.arm(),
                        frames,
                        needs_body.then_some(&bodies[..]),
                        &source,
                    )
                    .map_err(|e| LiveError::Option(format!("calibration from rest: {e}")))?;
                self.map = calibrated;
                self.calibration = None;
                events(LiveEvent::Calibrated(&self.map));
            }
            return Ok(true);
        }
        self.map
            .register_into(&self.world, base_body.as_ref(), &mut self.base);
        for i in 0..m {
            self.raw[i] = self.base.valid[i].then(|| Pose {
                lab_from_material: self.base.lab_from_material[i],
                position: self.base.position[i],
            });
            self.filtered[i] = match (&self.raw[i], &self.options.filter) {
                (Some(p), Some(_)) => Some(self.filters[i].update(p)),
                (p, _) => *p,
            };
            match &self.filtered[i] {
                Some(p) => {
                    self.frame.position[i] = p.position;
                    self.frame.lab_from_material[i] = p.lab_from_material;
                    self.frame.valid[i] = true;
                }
                None => {
                    self.frame.valid[i] = false;
                    self.stats.occluded_markers += 1;
                }
            }
        }
        // the frame's time: the stream's, else its receipt since the start; the temporal
        // filter predicts over the time since the previous frame
        let time = ready.time.unwrap_or_else(|| {
            ready
                .received
                .saturating_duration_since(self.started)
                .as_secs_f64()
        });
        let result = match self.reconstructor.reconstruct_at(&self.frame, time) {
            Ok(r) => r,
            Err(e) => {
                self.stats.failed += 1;
                events(LiveEvent::Refused(&e));
                return Ok(true);
            }
        };
        let stale = self.assembler.counts().stale;
        let dropped_before = stale - self.stale_published;
        self.stale_published = stale;
        let published = Published {
            frame: ready.frame,
            time,
            stamp: ready.stamp.unwrap_or_else(|| stamp_of(time)),
            received: ready.received,
            result,
            markers: &self.frame,
            dropped_before,
        };
        let mut go_on = true;
        for sink in &mut self.sinks {
            match sink.publish(&published) {
                Ok(()) => {}
                Err(TransportError::Closed(what)) => {
                    go_on = false;
                    let e = TransportError::Closed(what);
                    events(LiveEvent::PublishFailed {
                        sink: sink.describe(),
                        error: &e,
                    });
                }
                Err(e) => {
                    self.stats.publish_errors += 1;
                    let k = self.stats.publish_errors;
                    if k <= 5 || k.is_multiple_of(1000) {
                        events(LiveEvent::PublishFailed {
                            sink: sink.describe(),
                            error: &e,
                        });
                    }
                }
            }
        }
        let latency = ready.received.elapsed().as_secs_f64();
        self.stats.served += 1;
        if result.flagged() {
            self.stats.flagged += 1;
        }
        self.latencies.push(latency);
        self.solve_latencies.push(result.latency.as_secs_f64());
        if let Some(log) = &mut self.log {
            log.append(&LogRecord {
                frame: ready.frame.unwrap_or(-1),
                time,
                receipt_s: ready
                    .received
                    .saturating_duration_since(self.started)
                    .as_secs_f64(),
                latency_s: latency,
                dropped_before,
                raw: &self.raw,
                filtered: &self.filtered,
                result,
            })?;
        }
        if self
            .options
            .max_frames
            .is_some_and(|k| self.stats.served >= k)
        {
            go_on = false;
        }
        Ok(go_on)
    }

    /// Ends the run: writes the log (if any) with the statistics and the marker map in
    /// use, and returns them.
    ///
    /// # Errors
    /// [`LiveError::Log`]; the journal then stays for `recover`.
    pub fn finish(mut self) -> Result<(LiveStats, Option<crate::log::Recovered>), LiveError> {
        let stats = self.stats();
        let log = match self.log.take() {
            Some(log) => {
                let mut json = stats.to_json();
                json["marker_map"] = serde_json::Value::String(self.map.to_toml_string());
                Some(log.finish(&json)?)
            }
            None => None,
        };
        Ok((stats, log))
    }
}
