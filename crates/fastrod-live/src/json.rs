//! The JSON wire format of fastrod's plain (non-ROS) transports: one frame of marker
//! poses per UDP datagram or stdin line in, one reconstructed frame per line out
//! (schemas in docs/live.md).
//!
//! In:
//! ```text
//! {"frame": 12, "time": 0.12,
//!  "markers": [{"name": "marker1", "p": [x, y, z], "q": [qx, qy, qz, qw]},
//!              {"name": "marker2", "occluded": true}, ...]}
//! ```
//! positions in metres, quaternions `(x, y, z, w)` of unit norm; `frame` (the mocap
//! frame number) or `time` (seconds), or both; a marker left out or `"occluded": true`
//! is occluded. Unknown keys are ignored, so senders may add their own.

use std::borrow::Cow;

use fastrod_core::{Pose, Vec3};
use serde::{Deserialize, Serialize};

use crate::message::{DecodeError, MarkerNames, Message, Reading};
use crate::quaternion::{quaternion_from_rotation, rotation_from_quaternion};
use crate::transport::Published;

#[derive(Deserialize)]
struct WireFrame<'a> {
    #[serde(default)]
    frame: Option<i64>,
    #[serde(default)]
    time: Option<f64>,
    #[serde(borrow)]
    markers: Vec<WireMarker<'a>>,
}

#[derive(Deserialize)]
struct WireMarker<'a> {
    #[serde(borrow)]
    name: Cow<'a, str>,
    #[serde(default)]
    p: Option<[f64; 3]>,
    #[serde(default)]
    q: Option<[f64; 4]>,
    #[serde(default)]
    occluded: bool,
}

/// Decodes one JSON frame into `out` (cleared first), resolving marker names with
/// `names`.
///
/// # Errors
/// [`DecodeError`] naming the field: bad JSON, no `frame` nor `time`, a non-finite time,
/// a marker without `p` and `q`, a zero or non-unit quaternion, a name given twice.
pub fn decode_frame(
    bytes: &[u8],
    names: &MarkerNames,
    out: &mut Message,
) -> Result<(), DecodeError> {
    out.clear();
    let text = std::str::from_utf8(bytes).map_err(|e| DecodeError::Utf8(e.to_string()))?;
    let wire: WireFrame<'_> =
        serde_json::from_str(text.trim_end()).map_err(|e| DecodeError::Json(e.to_string()))?;
    if wire.frame.is_none() && wire.time.is_none() {
        return Err(DecodeError::field(
            "frame",
            "and `time` are both missing: give the mocap frame number, the time in seconds, or both",
        ));
    }
    if let Some(t) = wire.time
        && !t.is_finite()
    {
        return Err(DecodeError::field("time", format!("= {t} is not finite")));
    }
    out.frame = wire.frame;
    out.time = wire.time;
    out.whole_frame = true;
    for (i, m) in wire.markers.iter().enumerate() {
        let Some(index) = names.index(&m.name) else {
            if !out.unknown.iter().any(|u| *u == m.name) {
                out.unknown.push(m.name.to_string());
            }
            continue;
        };
        if out.readings.iter().any(|r| r.marker == index) {
            return Err(DecodeError::field(
                format!("markers[{i}].name"),
                format!(
                    "`{}` appears twice in one frame; send each marker once",
                    m.name
                ),
            ));
        }
        let pose = if m.occluded {
            None
        } else {
            let (Some(p), Some(q)) = (m.p, m.q) else {
                return Err(DecodeError::field(
                    format!("markers[{i}]"),
                    format!(
                        "(`{}`) needs both `p` [x, y, z] and `q` [qx, qy, qz, qw], or `\"occluded\": true`",
                        m.name
                    ),
                ));
            };
            Some(pose_of(p, q, &format!("markers[{i}]"))?)
        };
        out.readings.push(Reading {
            marker: index,
            pose,
        });
    }
    Ok(())
}

/// A pose from a position \[m\] and a quaternion `(x, y, z, w)`, checked.
///
/// # Errors
/// [`DecodeError::Field`] naming `<field>.p` or `<field>.q`.
pub fn pose_of(p: [f64; 3], q: [f64; 4], field: &str) -> Result<Pose, DecodeError> {
    if p.iter().any(|c| !c.is_finite()) {
        return Err(DecodeError::field(
            format!("{field}.p"),
            "holds NaN or infinity",
        ));
    }
    let r = rotation_from_quaternion(q)
        .map_err(|e| DecodeError::field(format!("{field}.q"), e.to_string()))?;
    Ok(Pose {
        lab_from_material: r,
        position: Vec3(p),
    })
}

#[derive(Serialize)]
struct OutMarker<'a> {
    name: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    p: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    q: Option<[f64; 4]>,
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    occluded: bool,
}

#[derive(Serialize)]
struct OutFrame<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    frame: Option<i64>,
    time: f64,
    markers: Vec<OutMarker<'a>>,
}

/// Encodes a frame of marker poses as one JSON line (without the newline) into `out`
/// (cleared first): the sender's side of [`decode_frame`]. `poses[m] = None` is sent as
/// `"occluded": true`; markers in `omit` are left out.
pub fn encode_frame(
    frame: Option<i64>,
    time: f64,
    names: &MarkerNames,
    poses: &[Option<Pose>],
    omit: &[bool],
    out: &mut Vec<u8>,
) {
    out.clear();
    let markers = names
        .names()
        .iter()
        .zip(poses)
        .enumerate()
        .filter(|(m, _)| !omit.get(*m).copied().unwrap_or(false))
        .map(|(_, (name, pose))| match pose {
            Some(pose) => OutMarker {
                name,
                p: Some(pose.position.0),
                q: Some(quaternion_from_rotation(&pose.lab_from_material)),
                occluded: false,
            },
            None => OutMarker {
                name,
                p: None,
                q: None,
                occluded: true,
            },
        })
        .collect();
    let f = OutFrame {
        frame,
        time,
        markers,
    };
    serde_json::to_writer(&mut *out, &f).expect("a frame serialises");
}

/// Encodes reconstructed frames as JSON (schema in docs/live.md), reusing one buffer:
/// ```text
/// {"frame": 12, "time": 0.12, "latency_s": 2.1e-5, "solve_latency_s": 1.6e-5,
///  "flagged": false, "beyond_prior": false, "J": …, "error": …, "iterations": 2,
///  "dropped_before": 0,
///  "valid": [true, …], "position": [[x, y, z], …], "kappa": [[κ1, κ2, κ3], …],
///  "nu": [[ν1, ν2, ν3], …], "coefficients": […]}
/// ```
/// `latency_s` is the time from the receipt of the frame to this encoding; NaN (a
/// flagged frame's `J`) is written as `null`.
///
/// Written by hand rather than through serde: a BR2 frame carries about 920 numbers, and
/// serde_json's writer (a call per token into the buffer) took more time per frame than
/// the reconstruction (perf on the live bench: 35 % of the loop in the encoder, 30 % in
/// the solve). The numbers are the shortest round-trip decimals of `zmij`, serde_json's
/// own float writer, so the bytes are serde_json's (tests/json_output.rs compares them).
#[derive(Default)]
pub struct OutputEncoder {
    buffer: Vec<u8>,
}

impl OutputEncoder {
    /// The frame as one JSON document.
    pub fn encode(&mut self, p: &Published<'_>) -> &[u8] {
        let latency = p.received.elapsed().as_secs_f64();
        self.write(p, latency);
        &self.buffer
    }

    /// The frame as one JSON line (with its newline).
    pub fn encode_line(&mut self, p: &Published<'_>) -> &[u8] {
        self.encode(p);
        self.buffer.push(b'\n');
        &self.buffer
    }

    fn write(&mut self, p: &Published<'_>, latency: f64) {
        let r = p.result;
        let mut w = Writer {
            out: &mut self.buffer,
            float: zmij::Buffer::new(),
            int: itoa::Buffer::new(),
        };
        w.out.clear();
        w.raw(b"{\"frame\":");
        match p.frame {
            Some(k) => w.int(k),
            None => w.raw(b"null"),
        }
        w.raw(b",\"time\":");
        w.float(p.time);
        w.raw(b",\"latency_s\":");
        w.float(latency);
        w.raw(b",\"solve_latency_s\":");
        w.float(r.latency.as_secs_f64());
        w.raw(if r.flagged() {
            b",\"flagged\":true"
        } else {
            b",\"flagged\":false"
        });
        w.raw(if r.beyond_prior {
            b",\"beyond_prior\":true"
        } else {
            b",\"beyond_prior\":false"
        });
        w.raw(b",\"J\":");
        w.float(r.objective());
        w.raw(b",\"error\":");
        w.float(r.error());
        w.raw(b",\"iterations\":");
        w.int(i64::from(r.iterations));
        w.raw(b",\"dropped_before\":");
        w.uint(p.dropped_before);
        w.raw(b",\"valid\":[");
        for (i, v) in p.markers.valid.iter().enumerate() {
            if i > 0 {
                w.raw(b",");
            }
            w.raw(if *v { b"true" } else { b"false" });
        }
        w.raw(b"],\"position\":");
        w.vectors(&r.posture.position);
        w.raw(b",\"kappa\":");
        w.vectors(&r.strain.kappa);
        w.raw(b",\"nu\":");
        w.vectors(&r.strain.nu);
        w.raw(b",\"coefficients\":[");
        for (i, c) in r.coefficients.iter().enumerate() {
            if i > 0 {
                w.raw(b",");
            }
            w.float(*c);
        }
        w.raw(b"]}");
    }
}

/// JSON tokens into a byte buffer.
struct Writer<'a> {
    out: &'a mut Vec<u8>,
    float: zmij::Buffer,
    int: itoa::Buffer,
}

impl Writer<'_> {
    fn raw(&mut self, bytes: &[u8]) {
        self.out.extend_from_slice(bytes);
    }

    /// A number as serde_json writes an `f64`: the shortest decimal that reads back to
    /// it, `null` when it is not finite.
    fn float(&mut self, x: f64) {
        if x.is_finite() {
            self.out
                .extend_from_slice(self.float.format_finite(x).as_bytes());
        } else {
            self.out.extend_from_slice(b"null");
        }
    }

    fn int(&mut self, k: i64) {
        self.out.extend_from_slice(self.int.format(k).as_bytes());
    }

    fn uint(&mut self, k: u64) {
        self.out.extend_from_slice(self.int.format(k).as_bytes());
    }

    /// `[[x, y, z], …]`.
    fn vectors(&mut self, v: &[Vec3]) {
        // a number takes at most 24 bytes, its separator one
        self.out.reserve(v.len() * 3 * 25 + 2);
        self.out.push(b'[');
        for (i, x) in v.iter().enumerate() {
            self.out.extend_from_slice(if i > 0 { b",[" } else { b"[" });
            self.float(x[0]);
            self.out.push(b',');
            self.float(x[1]);
            self.out.push(b',');
            self.float(x[2]);
            self.out.push(b']');
        }
        self.out.push(b']');
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::so3;

    fn names() -> MarkerNames {
        MarkerNames::default_for(3)
    }

    #[test]
    fn encode_then_decode_is_exact() {
        let poses: Vec<_> = (0..3)
            .map(|i| {
                Some(Pose {
                    lab_from_material: so3::exp(Vec3::new(0.1 * i as f64, -0.7, 0.3)),
                    position: Vec3::new(0.1 / 3.0, -1e-17, 0.123_456_789_012_345_6 * i as f64),
                })
            })
            .collect();
        let mut bytes = Vec::new();
        encode_frame(
            Some(7),
            0.07,
            &names(),
            &poses,
            &[false, false, false],
            &mut bytes,
        );
        let mut m = Message::default();
        decode_frame(&bytes, &names(), &mut m).unwrap();
        assert_eq!(
            (m.frame, m.time, m.whole_frame),
            (Some(7), Some(0.07), true)
        );
        for (r, p) in m.readings.iter().zip(&poses) {
            let (want, got) = (p.unwrap(), r.pose.unwrap());
            assert_eq!(got.position, want.position, "positions round-trip exactly");
            assert!((got.lab_from_material - want.lab_from_material).max_abs() < 5e-16);
        }
        // an occluded and an omitted marker
        let mut poses = poses;
        poses[1] = None;
        encode_frame(
            None,
            1.5,
            &names(),
            &poses,
            &[false, false, true],
            &mut bytes,
        );
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(
            text.contains("\"occluded\":true") && !text.contains("marker3"),
            "{text}"
        );
        decode_frame(&bytes, &names(), &mut m).unwrap();
        assert_eq!(m.frame, None);
        assert_eq!(m.readings.len(), 2);
        assert!(m.readings[1].pose.is_none());
    }

    #[test]
    fn malformed_frames_name_the_field() {
        let mut m = Message::default();
        let mut err = |s: &str| {
            decode_frame(s.as_bytes(), &names(), &mut m)
                .unwrap_err()
                .to_string()
        };
        assert!(err("{").contains("JSON"));
        assert!(err("{\"frame\": 1}").contains("markers"));
        assert!(err("{\"markers\": []}").contains("time"));
        assert!(err("{\"time\": 1, \"markers\": [{\"name\": \"marker1\", \"p\": [0, 0], \"q\": [0, 0, 0, 1]}]}").contains("length 3"));
        assert!(err("{\"time\": 1, \"markers\": [{\"name\": \"marker1\", \"p\": [0, 0, 0], \"q\": [0, 0, 0, 0]}]}").contains("markers[0].q"));
        assert!(err("{\"time\": 1, \"markers\": [{\"name\": \"marker1\", \"p\": [0, 0, 0], \"q\": [0, 0, 0, 3]}]}").contains("norm 3"));
        assert!(
            err("{\"time\": 1, \"markers\": [{\"name\": \"marker1\", \"p\": [0, 0, 0]}]}")
                .contains("`q`")
        );
        assert!(err("{\"time\": NaN, \"markers\": []}").contains("JSON"));
        assert!(err("{\"time\": 1e999, \"markers\": []}").contains("JSON"));
        assert!(err("{\"time\": 1, \"markers\": [{\"name\": \"marker1\", \"occluded\": true}, {\"name\": \"marker1\", \"occluded\": true}]}").contains("twice"));
        assert!(
            decode_frame(&[0xff, 0xfe], &names(), &mut m)
                .unwrap_err()
                .to_string()
                .contains("UTF-8")
        );
    }

    #[test]
    fn unknown_names_are_reported_not_fatal() {
        let mut m = Message::default();
        decode_frame(
            b"{\"frame\": 3, \"markers\": [{\"name\": \"wand\", \"p\": [0, 0, 0], \"q\": [0, 0, 0, 1]}, {\"name\": \"marker2\", \"p\": [1, 2, 3], \"q\": [0, 0, 0, 1]}], \"extra\": 1}\n",
            &names(),
            &mut m,
        )
        .unwrap();
        assert_eq!(m.unknown, vec!["wand".to_string()]);
        assert_eq!(m.readings.len(), 1);
        assert_eq!(m.readings[0].marker, 1);
    }
}
