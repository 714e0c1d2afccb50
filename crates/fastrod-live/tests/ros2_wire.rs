//! Wire compatibility: fastrod's CDR bytes of every ROS 2 message it reads or writes equal
//! those of an independent encoder (the `rosbags` package, run in Python: an optional
//! cross-check that says SKIPPED when Python or rosbags is missing), and decoding
//! round-trips. Needs the `ros2` feature.
#![cfg(feature = "ros2")]

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::Instant;

mod common;

use common::cosine_curvature_basis;
use fastrod_core::{Arm, MarkerFrame, Vec3};
use fastrod_live::ros2::{cdr, frame_messages, msgs};
use fastrod_live::transport::Published;
use fastrod_solve::{Basis, Reconstructor, ReconstructorOptions, SolverKind};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// A reconstructed BR2 frame with bend and twist, as the live loop publishes it (LM in a
/// small smooth basis, 9 coefficients, on the exact markers of a bent, twisted arm).
fn published_messages() -> fastrod_live::ros2::FrameMessages {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_curvature_basis(&arm, 3);
    let basis = Basis::new(&arm, &map).unwrap();
    let mut strain = arm.rest_strain().clone();
    for (i, k) in strain.kappa.iter_mut().enumerate() {
        *k = Vec3::new(0.3, 12.0 - 0.05 * i as f64, -7.5);
    }
    let mut markers = MarkerFrame::exact(&arm, &strain);
    markers.valid[1] = false;
    let mut r =
        Reconstructor::with_basis(basis, ReconstructorOptions::new(SolverKind::Lm)).unwrap();
    let result = r.reconstruct(&markers).unwrap();
    assert!(!result.flagged());
    let p = Published {
        frame: Some(42),
        time: 1_700_000_000.123_456_7,
        stamp: (1_700_000_000, 123_456_789),
        received: Instant::now(),
        result,
        markers: &markers,
        dropped_before: 0,
    };
    frame_messages(&p, "fastrod_base", 0.0097)
}

fn header(sec: i32, nanosec: u32, frame_id: &str) -> msgs::Header {
    msgs::Header {
        stamp: msgs::Time { sec, nanosec },
        frame_id: frame_id.into(),
    }
}

fn pose(x: f64) -> msgs::Pose {
    msgs::Pose {
        position: msgs::Point {
            x,
            y: -2.5 * x,
            z: 1e-9,
        },
        orientation: msgs::Quaternion {
            x: 0.5,
            y: -0.5,
            z: 0.5,
            w: 0.5,
        },
    }
}

fn vicon() -> msgs::ViconPosition {
    msgs::ViconPosition {
        x_trans: 12.5,
        y_trans: -96.0,
        z_trans: -288.125,
        x_rot: 0.0,
        y_rot: 0.70710677,
        z_rot: 0.0,
        w: 0.70710677,
        segment_name: "seg1".into(),
        subject_name: "br2".into(),
        frame_number: 123_456,
        translation_type: "Global".into(),
    }
}

/// Every message type, with its ROS type name, encoded by fastrod, and a round-trip check.
struct Case {
    type_name: &'static str,
    json: String,
    bytes: Vec<u8>,
}

fn case<M: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug>(
    type_name: &'static str,
    m: &M,
) -> Case {
    let bytes = cdr::encode(m);
    let back: M = cdr::decode(&bytes, type_name).unwrap();
    assert_eq!(&back, m, "{type_name} round-trips");
    Case {
        type_name,
        json: serde_json::json!({ "type": type_name, "message": m }).to_string(),
        bytes,
    }
}

fn cases() -> Vec<Case> {
    let out = published_messages();
    // a Marker with every field set, beyond what fastrod fills
    let mut full = out.markers.markers[0].clone();
    full.colors = vec![
        msgs::ColorRGBA {
            r: 0.1,
            g: 0.2,
            b: 0.3,
            a: 0.4
        };
        3
    ];
    full.texture_resource = "package://x/t.png".into();
    full.texture = msgs::CompressedImage {
        header: header(1, 2, "cam"),
        format: "png".into(),
        data: vec![1, 2, 3, 255, 0],
    };
    full.uv_coordinates = vec![msgs::UVCoordinate { u: 0.25, v: 0.75 }];
    full.text = "fastrod".into();
    full.mesh_resource = "m".into();
    full.mesh_file = msgs::MeshFile {
        filename: "arm.stl".into(),
        data: vec![9; 7],
    };
    full.mesh_use_embedded_materials = true;
    full.frame_locked = true;
    full.lifetime = msgs::Duration { sec: 3, nanosec: 7 };
    vec![
        case(
            "geometry_msgs/msg/PoseStamped",
            &msgs::PoseStamped {
                header: header(12, 345_678_901, "world"),
                pose: pose(0.1),
            },
        ),
        case(
            "geometry_msgs/msg/PoseArray",
            &msgs::PoseArray {
                header: header(-1, 5, "odd"),
                poses: vec![pose(0.2), pose(-0.3)],
            },
        ),
        case("geometry_msgs/msg/PoseArray", &out.poses),
        case("nav_msgs/msg/Path", &out.path),
        case("visualization_msgs/msg/MarkerArray", &out.markers),
        case(
            "visualization_msgs/msg/MarkerArray",
            &msgs::MarkerArray {
                markers: vec![full.clone(), msgs::Marker::default()],
            },
        ),
        case("visualization_msgs/msg/Marker", &full),
        case("std_msgs/msg/Float64MultiArray", &out.kappa),
        case("std_msgs/msg/Float64MultiArray", &out.nu),
        case("std_msgs/msg/Float64MultiArray", &out.coefficients),
        case("vicon_receiver/msg/Position", &vicon()),
        case(
            "vicon_receiver/msg/PositionStamped",
            &msgs::ViconPositionStamped::with_header(header(7, 8, "vicon"), vicon()),
        ),
    ]
}

/// A cross-check that cannot run says so; with `FASTROD_REQUIRE_ROSBAGS` set (as `.ci/run`
/// sets it) it fails instead.
fn skip(why: &str) {
    assert!(
        std::env::var_os("FASTROD_REQUIRE_ROSBAGS").is_none(),
        "FASTROD_REQUIRE_ROSBAGS is set but {why} cannot run (pip install rosbags)"
    );
    eprintln!("SKIPPED: {why}");
}

#[test]
fn cdr_bytes_equal_rosbags() {
    let cases = cases();
    assert!(cases.len() >= 12);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/rosbags_cdr.py");
    for store in ["humble", "jazzy"] {
        let child = Command::new("python3")
            .args([script, store])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn();
        let Ok(mut child) = child else {
            skip("no python3 to run the rosbags cross-check");
            return;
        };
        {
            let mut stdin = child.stdin.take().unwrap();
            for c in &cases {
                writeln!(stdin, "{}", c.json).unwrap();
            }
        }
        let out = child.wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        if text.starts_with("SKIP") {
            skip(&format!("the rosbags cross-check: {}", text.trim()));
            return;
        }
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), cases.len(), "{text}");
        for (c, hex) in cases.iter().zip(lines) {
            let ours: String = c.bytes.iter().map(|b| format!("{b:02x}")).collect();
            assert_eq!(
                ours, hex,
                "{store} {}: fastrod's CDR differs from rosbags'",
                c.type_name
            );
            // and rosbags' bytes decode to the same message
            let theirs: Vec<u8> = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                .collect();
            assert_eq!(theirs, c.bytes);
        }
        eprintln!(
            "{} message types: fastrod's CDR equals rosbags' ({store})",
            cases.len()
        );
    }
}

#[test]
fn published_messages_carry_the_reconstruction() {
    let out = published_messages();
    assert_eq!(
        out.poses.header.stamp,
        msgs::Time {
            sec: 1_700_000_000,
            nanosec: 123_456_789
        }
    );
    assert_eq!(out.poses.poses.len(), 101);
    assert_eq!(out.path.poses.len(), 101);
    assert!(out.path.poses.iter().all(|p| p.header == out.path.header));
    let m = &out.markers.markers;
    assert_eq!(
        (m[0].type_, m[1].type_),
        (msgs::Marker::LINE_STRIP, msgs::Marker::SPHERE_LIST)
    );
    assert_eq!(m[1].points.len(), 2, "the occluded marker is not drawn");
    assert_eq!(out.kappa.layout.dim[0].size, 3);
    assert_eq!(out.kappa.layout.dim[0].stride, 3 * 99);
    assert_eq!(out.kappa.layout.dim[1].stride, 99);
    assert!(
        out.kappa.data[99 + 5] > 5.0,
        "κ2 (row 1 of the component-major 3 × 99 array)"
    );
    assert!(out.kappa.data[2 * 99 + 5] < -3.0, "κ3 (row 2)");
    assert_eq!(out.nu.data.len(), 300);
    // ν = e3: rows ν1, ν2 zero, ν3 one (component-major)
    assert!(
        out.nu.data[..200].iter().all(|v| *v == 0.0)
            && out.nu.data[200..].iter().all(|v| *v == 1.0)
    );
    assert_eq!(out.coefficients.data.len(), 9);
}
