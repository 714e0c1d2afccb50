//! Transports: where frames come from ([`Source`]) and where results go ([`Sink`]).
//!
//! Without ROS: UDP datagrams and stdin lines of JSON frames in ([`UdpSource`],
//! [`LineSource`]), JSON lines out over UDP or stdout ([`UdpJsonSink`],
//! [`JsonLineSink`]) or binary frames over UDP ([`UdpBinarySink`]). With the `ros2` feature: ROS 2 topics over DDS
//! (`crate::ros2`).

mod stdio;
mod udp;

use std::time::{Duration, Instant};

use fastrod_core::MarkerFrame;
use fastrod_solve::FrameResult;

use crate::message::{DecodeError, Message};

pub use stdio::{JsonLineSender, JsonLineSink, LineSource};
pub use udp::{
    OutputFormat, UdpBinarySink, UdpJsonSender, UdpJsonSink, UdpSource, parse_udp_address,
    parse_udp_output,
};

/// A transport failed (not a bad message: those are counted and skipped).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TransportError {
    /// The operating system refused.
    #[error("{what}: {source}")]
    Io {
        /// What was being done (`binding udp://…`, `sending to …`).
        what: String,
        /// The error.
        source: std::io::Error,
    },
    /// The other end is gone (a closed pipe).
    #[error("{0} was closed")]
    Closed(String),
    /// An address or setting that does not parse.
    #[error("{0}")]
    Invalid(String),
    /// The ROS 2 middleware failed.
    #[error("ROS 2: {0}")]
    Ros(String),
}

/// What [`Source::receive`] got.
#[derive(Debug)]
pub enum Receipt {
    /// A message, decoded into the caller's [`Message`], received at this instant.
    Message(Instant),
    /// A message that did not decode (counted as malformed).
    Malformed(Instant, DecodeError),
    /// Nothing within the wait.
    Timeout,
    /// The source has ended (stdin closed).
    Closed,
}

/// Where frames come from.
pub trait Source {
    /// Waits up to `timeout` (`Duration::ZERO`: only what is already there) for the next
    /// message and decodes it into `into`.
    ///
    /// # Errors
    /// [`TransportError`] when the transport itself fails.
    fn receive(&mut self, timeout: Duration, into: &mut Message)
    -> Result<Receipt, TransportError>;

    /// What it listens to, for messages (`udp://0.0.0.0:9870`).
    fn describe(&self) -> String;
}

/// One reconstructed frame, as handed to the sinks.
#[derive(Clone, Copy)]
pub struct Published<'a> {
    /// The input's frame number, when it has one.
    pub frame: Option<i64>,
    /// The input's time stamp \[s\] (the receipt time since start when it had none).
    pub time: f64,
    /// The input's time stamp as a ROS `(sec, nanosec)`, exactly as received when the
    /// input was a ROS message.
    pub stamp: (i32, u32),
    /// When the frame's newest message was received.
    pub received: Instant,
    /// The reconstruction.
    pub result: &'a FrameResult,
    /// The marker poses it was fitted to (base frame, after the filter).
    pub markers: &'a MarkerFrame,
    /// Stale frames dropped since the previous published frame.
    pub dropped_before: u64,
}

/// Where results go.
pub trait Sink {
    /// Publishes one frame.
    ///
    /// # Errors
    /// [`TransportError`]; [`TransportError::Closed`] stops the loop.
    fn publish(&mut self, frame: &Published<'_>) -> Result<(), TransportError>;

    /// Where it publishes, for messages.
    fn describe(&self) -> String;
}

/// A ROS time `(sec, nanosec)` of a time in seconds, rounded to the nanosecond.
#[must_use]
pub fn stamp_of(time: f64) -> (i32, u32) {
    let sec = time.floor();
    let mut ns = ((time - sec) * 1e9).round();
    let mut sec = sec as i64;
    if ns >= 1e9 {
        sec += 1;
        ns -= 1e9;
    }
    (
        sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
        ns as u32,
    )
}

/// Seconds of a ROS time.
#[must_use]
pub fn seconds_of(stamp: (i32, u32)) -> f64 {
    f64::from(stamp.0) + f64::from(stamp.1) * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_round_trip_to_the_nanosecond() {
        for t in [0.0, 0.01, 0.123_456_789, 12.999_999_999_7, -0.5] {
            let s = stamp_of(t);
            assert!(s.1 < 1_000_000_000);
            assert!((seconds_of(s) - t).abs() <= 0.5e-9 + 1e-15, "{t}: {s:?}");
        }
        // epoch stamps: f64 resolves them to about 0.2 µs
        let t = 1.7e9 + 0.25;
        assert!((seconds_of(stamp_of(t)) - t).abs() < 1e-6);
        assert_eq!(stamp_of(1.5), (1, 500_000_000));
        assert_eq!(stamp_of(-0.5), (-1, 500_000_000));
    }
}
