//! What a transport hands the live loop: one decoded message, a whole frame (a JSON
//! datagram or line) or one marker's pose (a ROS 2 message per segment), in metres in the
//! motion-capture world frame.

use fastrod_core::Pose;

/// Why a received message was refused (counted as malformed; the loop goes on).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// Not valid JSON, or JSON of another shape than the frame schema.
    #[error("not a frame of the JSON schema (docs/live.md): {0}")]
    Json(String),
    /// The bytes are not valid UTF-8.
    #[error("not UTF-8 text: {0}")]
    Utf8(String),
    /// A CDR message that does not decode as its ROS 2 type.
    #[error("not a `{type_name}` message: {reason}")]
    Cdr {
        /// The ROS 2 type expected.
        type_name: String,
        /// What the decoder said.
        reason: String,
    },
    /// A field holds a value out of its range.
    #[error("`{field}` {problem}")]
    Field {
        /// The field, e.g. `markers[1].q`.
        field: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// A message too large for the receive buffer.
    #[error(
        "a {got}-byte message is larger than the {limit}-byte limit; send one frame per datagram"
    )]
    TooLarge {
        /// Bytes received (at least).
        got: usize,
        /// The limit.
        limit: usize,
    },
}

impl DecodeError {
    pub(crate) fn field(field: impl Into<String>, problem: impl Into<String>) -> DecodeError {
        DecodeError::Field {
            field: field.into(),
            problem: problem.into(),
        }
    }
}

/// One marker of a message: which marker (by its index in the stream layout) and its
/// pose (`None`: the sender reported it occluded).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// The marker's index in the model's order.
    pub marker: usize,
    /// The measured pose in the mocap world frame \[m\], or `None` when occluded.
    pub pose: Option<Pose>,
}

/// A decoded message. Buffers are reused from message to message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Message {
    /// The mocap frame number, when the stream has one (JSON `frame`, Vicon
    /// `frame_number`).
    pub frame: Option<i64>,
    /// The sender's time stamp \[s\] (JSON `time`, a ROS header's stamp), when it has one.
    pub time: Option<f64>,
    /// The stamp exactly as a ROS message carried it `(sec, nanosec)`, for republishing
    /// it unchanged (`time` is its value in seconds).
    pub stamp: Option<(i32, u32)>,
    /// Whether the message is a whole frame (a JSON frame: markers it leaves out are
    /// occluded) rather than one marker's part of a frame (a ROS message per segment).
    pub whole_frame: bool,
    /// The markers it carries that the layout knows.
    pub readings: Vec<Reading>,
    /// Names it carries that the layout does not know (ignored, counted and reported).
    pub unknown: Vec<String>,
}

impl Message {
    /// Empties the message for the next decode (keeps the buffers).
    pub fn clear(&mut self) {
        self.frame = None;
        self.time = None;
        self.stamp = None;
        self.whole_frame = false;
        self.readings.clear();
        self.unknown.clear();
    }
}

/// The marker names of a stream, in the model's marker order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MarkerNames {
    names: Vec<String>,
}

impl MarkerNames {
    /// The names `replay` gives a recording's markers when nothing else names them:
    /// `marker1`, `marker2`, … in the model's order (base to tip).
    #[must_use]
    pub fn default_for(markers: usize) -> MarkerNames {
        MarkerNames {
            names: (1..=markers).map(|i| format!("marker{i}")).collect(),
        }
    }

    /// Names given by the user (a marker map, `--names`).
    ///
    /// # Errors
    /// A message when a name is empty or appears twice.
    pub fn new(names: Vec<String>) -> Result<MarkerNames, String> {
        for (i, n) in names.iter().enumerate() {
            if n.trim().is_empty() {
                return Err(format!("marker {i} has an empty name"));
            }
            if names[..i].contains(n) {
                return Err(format!("the marker name `{n}` appears twice"));
            }
        }
        Ok(MarkerNames { names })
    }

    /// The marker of `name`, if the layout has it.
    #[inline]
    #[must_use]
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The names, in the model's order.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of markers.
    #[must_use]
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether there are none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
}
