//! Live reconstruction: marker poses in from a motion-capture stream, the smooth posture
//! and strains out, in real time, with nothing lost.
//!
//! # Brief overview
//!
//! A [`Source`](transport::Source) (UDP datagrams or stdin lines of JSON frames; ROS 2
//! topics with the `ros2` feature) decodes each message into a [`Message`] of marker
//! [`Reading`]s. The [`Assembler`] makes frames of them (by mocap frame number or time
//! window; duplicates, out-of-order frames and sender restarts handled; missing markers
//! occluded). The [`LiveEngine`] runs the real-time loop: frames that fell behind are
//! dropped and counted (no backlog), the poses go from the mocap world to the arm's base
//! frame through a `fastrod_io::MarkerMap` (given, from a tracked base body, or calibrated
//! from the first frames at rest), each marker is filtered by the SE(3) complementary
//! [`PoseFilter`], `fastrod_solve`'s warm-started one-frame `Reconstructor` reconstructs
//! the frame, and the loop publishes to its
//! [`Sink`](transport::Sink)s (JSON lines over UDP or stdout, binary frames over UDP for
//! control loops, [`binary`]; ROS 2 `PoseArray`, `Path`,
//! `MarkerArray`, `Float64MultiArray`), and appends the frame to a crash-safe
//! [`LiveLog`] that becomes, once closed, a reconstruction file. [`replay`](replay::replay)
//! sends a recording as a mocap system would, with faults on request.
//! [`LiveStats`] are what a run did. Schemas: docs/live.md.
//!
//! ```
//! use std::time::Duration;
//! use fastrod_core::{Arm, Pose};
//! use fastrod_live::{Assembler, AssemblyOptions, MarkerNames, Message, json};
//!
//! let names = MarkerNames::default_for(3);
//! let mut message = Message::default();
//! json::decode_frame(
//!     br#"{"frame": 7, "time": 0.07, "markers": [
//!           {"name": "marker1", "p": [0, 0, -0.096], "q": [0, 0, 0, 1]},
//!           {"name": "marker3", "p": [0, 0, -0.288], "q": [0, 0, 0, 1]}]}"#,
//!     &names,
//!     &mut message,
//! )?;
//! let mut assembler = Assembler::new(3, AssemblyOptions::default());
//! assembler.push(&message, std::time::Instant::now());
//! let mut frame = fastrod_live::AssembledFrame {
//!     frame: None, time: None, stamp: None, received: std::time::Instant::now(),
//!     poses: vec![None; 3], after_restart: false,
//! };
//! assert!(assembler.take_ready(&mut frame, std::time::Instant::now()));
//! assert_eq!(frame.frame, Some(7));
//! assert!(frame.poses[1].is_none()); // marker2 was not in the frame: occluded
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod assembly;
pub mod binary;
pub mod engine;
pub mod filter;
pub mod json;
pub mod log;
pub mod message;
pub mod quaternion;
pub mod replay;
#[cfg(feature = "ros2")]
pub mod ros2;
pub mod stats;
pub mod transport;

pub use assembly::{AssembledFrame, Assembler, AssemblyCounts, AssemblyOptions};
pub use engine::{LiveEngine, LiveError, LiveEvent, LiveOptions, Step, stream_names};
pub use filter::{FilterGains, PoseFilter};
pub use log::{
    LiveLog, LogError, LogHeader, LogRecord, Recovered, finalize, journal_path, recover,
};
pub use message::{DecodeError, MarkerNames, Message, Reading};
pub use stats::{LiveStats, Quantiles};
