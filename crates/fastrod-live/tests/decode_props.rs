//! Property tests of the decoders: random and truncated bytes never panic and are refused
//! with a message; random valid frames round-trip exactly.

use fastrod_core::{Pose, Vec3, so3};
use fastrod_live::json::{decode_frame, encode_frame};
use fastrod_live::{MarkerNames, Message};
use proptest::prelude::*;

fn names() -> MarkerNames {
    MarkerNames::default_for(4)
}

fn any_pose() -> impl Strategy<Value = Option<Pose>> {
    (
        prop::array::uniform3(-10.0f64..10.0),
        prop::array::uniform3(-3.0f64..3.0),
        prop::bool::weighted(0.9),
    )
        .prop_map(|(p, phi, seen)| {
            seen.then(|| Pose {
                lab_from_material: so3::exp(Vec3(phi)),
                position: Vec3(p),
            })
        })
}

fn valid_frame() -> impl Strategy<Value = (Option<i64>, f64, Vec<Option<Pose>>, Vec<bool>)> {
    (
        prop::option::of(any::<i64>()),
        -1e9f64..1e9,
        prop::collection::vec(any_pose(), 4),
        prop::collection::vec(prop::bool::weighted(0.1), 4),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn json_random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let mut m = Message::default();
        if decode_frame(&bytes, &names(), &mut m).is_err() {
            prop_assert!(m.readings.len() <= 4);
        }
    }

    #[test]
    fn binary_output_random_bytes_never_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..400),
        header in any::<bool>(),
    ) {
        // with the magic and version in front, the decoder gets past them to the counts
        let mut b = bytes;
        if header {
            let mut h = b"FRLB\x01\x00\x00\x00".to_vec();
            h.extend_from_slice(&b);
            b = h;
        }
        let _ = fastrod_live::binary::decode_output(&b);
    }

    #[test]
    fn json_random_text_never_panics(text in "[{}\\[\\]\":,a-z0-9. eE+-]{0,200}") {
        let mut m = Message::default();
        let _ = decode_frame(text.as_bytes(), &names(), &mut m);
    }

    #[test]
    fn json_valid_frames_round_trip_and_truncations_are_refused(
        (frame, time, poses, omit) in valid_frame(),
        cut in 0.0f64..1.0,
    ) {
        let mut bytes = Vec::new();
        encode_frame(frame, time, &names(), &poses, &omit, &mut bytes);
        let mut m = Message::default();
        decode_frame(&bytes, &names(), &mut m).unwrap();
        prop_assert_eq!(m.frame, frame);
        prop_assert_eq!(m.time, Some(time));
        for r in &m.readings {
            prop_assert!(!omit[r.marker]);
            match (r.pose, poses[r.marker]) {
                (Some(got), Some(want)) => {
                    prop_assert_eq!(got.position, want.position);
                    prop_assert!((got.lab_from_material - want.lab_from_material).max_abs() < 1e-14);
                }
                (None, None) => {}
                _ => prop_assert!(false, "occlusion flipped"),
            }
        }
        prop_assert_eq!(m.readings.len(), omit.iter().filter(|o| !**o).count());
        // every proper prefix is refused, with a message
        let k = ((bytes.len() as f64) * cut) as usize;
        let err = decode_frame(&bytes[..k], &names(), &mut m).unwrap_err();
        prop_assert!(!err.to_string().is_empty());
    }
}

#[cfg(feature = "ros2")]
mod cdr {
    use super::*;
    use fastrod_live::ros2::{cdr, msgs};

    fn pose_stamped() -> impl Strategy<Value = msgs::PoseStamped> {
        (
            any::<i32>(),
            any::<u32>(),
            "[a-z_/]{0,12}",
            prop::array::uniform3(any::<f64>()),
            prop::array::uniform4(any::<f64>()),
        )
            .prop_map(|(sec, nanosec, frame_id, p, q)| msgs::PoseStamped {
                header: msgs::Header {
                    stamp: msgs::Time { sec, nanosec },
                    frame_id,
                },
                pose: msgs::Pose {
                    position: msgs::Point {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    },
                    orientation: msgs::Quaternion {
                        x: q[0],
                        y: q[1],
                        z: q[2],
                        w: q[3],
                    },
                },
            })
    }

    fn vicon() -> impl Strategy<Value = msgs::ViconPosition> {
        (
            prop::array::uniform7(any::<f32>()),
            "[a-z0-9]{0,8}",
            "[a-z0-9]{0,8}",
            any::<i32>(),
            "[A-Za-z]{0,8}",
        )
            .prop_map(
                |(v, segment_name, subject_name, frame_number, translation_type)| {
                    msgs::ViconPosition {
                        x_trans: v[0],
                        y_trans: v[1],
                        z_trans: v[2],
                        x_rot: v[3],
                        y_rot: v[4],
                        z_rot: v[5],
                        w: v[6],
                        segment_name,
                        subject_name,
                        frame_number,
                        translation_type,
                    }
                },
            )
    }

    fn same_bits<T: serde::Serialize>(a: &T, b: &T) -> bool {
        cdr::encode(a) == cdr::encode(b)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn cdr_random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
            let _ = cdr::decode::<msgs::PoseStamped>(&bytes, "geometry_msgs/msg/PoseStamped");
            let _ = cdr::decode::<msgs::ViconPosition>(&bytes, "vicon_receiver/msg/Position");
            let _ = cdr::decode::<msgs::ViconPositionStamped>(&bytes, "vicon_receiver/msg/Position");
            let _ = cdr::decode::<msgs::MarkerArray>(&bytes, "visualization_msgs/msg/MarkerArray");
            let _ = cdr::decode::<msgs::Float64MultiArray>(&bytes, "std_msgs/msg/Float64MultiArray");
        }

        #[test]
        fn cdr_pose_stamped_round_trips_and_truncations_are_refused(m in pose_stamped(), cut in 0.0f64..1.0) {
            let bytes = cdr::encode(&m);
            let back: msgs::PoseStamped = cdr::decode(&bytes, "PoseStamped").unwrap();
            prop_assert!(same_bits(&back, &m)); // NaN payloads included
            let k = ((bytes.len() as f64) * cut) as usize;
            prop_assert!(cdr::decode::<msgs::PoseStamped>(&bytes[..k], "PoseStamped").is_err());
        }

        #[test]
        fn cdr_vicon_round_trips_and_truncations_are_refused(m in vicon(), cut in 0.0f64..1.0) {
            let bytes = cdr::encode(&m);
            let back: msgs::ViconPosition = cdr::decode(&bytes, "Position").unwrap();
            prop_assert!(same_bits(&back, &m));
            // the strings' padding makes up to 3 trailing bytes optional
            let k = ((bytes.len() as f64) * cut) as usize;
            if k + 3 < bytes.len() {
                prop_assert!(cdr::decode::<msgs::ViconPosition>(&bytes[..k], "Position").is_err());
            }
        }
    }
}
