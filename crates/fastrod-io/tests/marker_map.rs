//! The marker map: its TOML form, registration of motion-capture poses onto the arm, and
//! calibration from a synthetic rest recording recovering known offsets.

use fastrod_core::{Arm, MarkerFrame, Mat3, Pose, Strain, Vec3, so3};
use fastrod_io::{MarkerMap, Registration};

const EXAMPLE: &str = r#"
arm = "br2"

[world]
source = "given"
quaternion = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]
translation = [0.1, -0.2, 1.5]

[[marker]]
name = "ring1"
s = 0.096

[[marker]]
name = "ring2"
s = 0.192
rotation = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
translation = [0.0, 0.0, -0.012]

[[marker]]
name = "tip"
s = 0.288
points = ["tip_a", "tip_b", "tip_c"]
"#;

fn pose(phi: [f64; 3], x: [f64; 3]) -> Pose {
    Pose {
        lab_from_material: so3::exp(Vec3(phi)),
        position: Vec3(x),
    }
}

fn close_pose(a: &Pose, b: &Pose, tol: f64) -> bool {
    (a.lab_from_material - b.lab_from_material).max_abs() < tol
        && (a.position - b.position).max_abs() < tol
}

/// Known offsets (`body_from_material`) of the three BR2 rings.
fn known_offsets() -> Vec<Pose> {
    vec![
        pose([0.3, -0.2, 1.4], [0.012, -0.004, 0.002]),
        pose([-1.1, 0.4, 0.2], [-0.009, 0.011, -0.003]),
        pose([0.05, 2.5, -0.7], [0.0, 0.015, 0.006]),
    ]
}

/// Frames of body poses in the world for a posture with marker poses `arm_frame` (base
/// frame), seen through `base_from_world` and the ring offsets.
fn world_frame(arm_frame: &MarkerFrame, base_from_world: &Pose, offsets: &[Pose]) -> MarkerFrame {
    let world_from_base = base_from_world.inverse();
    let poses: Vec<Pose> = (0..arm_frame.len())
        .map(|i| {
            let material = Pose {
                lab_from_material: arm_frame.lab_from_material[i],
                position: arm_frame.position[i],
            };
            world_from_base
                .compose(&material)
                .compose(&offsets[i].inverse())
        })
        .collect();
    MarkerFrame::from_poses(&poses)
}

fn bent(arm: &Arm) -> Strain {
    let mut s = arm.rest_strain().clone();
    for (i, k) in s.kappa.iter_mut().enumerate() {
        *k = Vec3::new(3.0, -1.5 + 0.01 * i as f64, 0.8);
    }
    s
}

#[test]
fn the_toml_form_reads_and_round_trips_exactly() {
    let map = MarkerMap::from_toml_str(EXAMPLE, "markers.toml").unwrap();
    assert_eq!(map.names(), ["ring1", "ring2", "tip"]);
    assert_eq!(map.arc_lengths(), [0.096, 0.192, 0.288]);
    assert_eq!(map.markers[2].points, ["tip_a", "tip_b", "tip_c"]);
    let Registration::Given { base_from_world } = &map.registration else {
        panic!("given")
    };
    // a quarter turn about z
    assert!((base_from_world.lab_from_material * Vec3::X - Vec3::Y).max_abs() < 1e-15);
    let r = map.markers[1].body_from_material.lab_from_material;
    assert_eq!(r.0[0], [0.0, -1.0, 0.0]);
    let text = map.to_toml_string();
    let back = MarkerMap::from_toml_str(&text, "again.toml").unwrap();
    assert_eq!(back, map, "{text}");
    // a calibrated map (arbitrary floats) round-trips bit for bit too
    let arm = Arm::preset("br2").unwrap();
    let mut cal = MarkerMap::for_arm(
        &arm,
        &MarkerMap::default_names(3),
        pose([0.1, 0.2, 0.3], [1.0 / 3.0, 2e-17, -7.5]),
    );
    for (m, o) in cal.markers.iter_mut().zip(known_offsets()) {
        m.body_from_material = o;
    }
    let back = MarkerMap::from_toml_str(&cal.to_toml_string(), "cal.toml").unwrap();
    assert_eq!(back, cal);
    back.check_for(&arm, "cal.toml").unwrap();
}

#[test]
fn bad_maps_name_the_key_and_the_fix() {
    let cases = [
        (
            EXAMPLE.replace("\"given\"", "\"magic\""),
            "unknown source `magic`",
        ),
        (EXAMPLE.replace("s = 0.192", "s = 0.05"), "increasing s"),
        (
            EXAMPLE.replace("\"ring2\"", "\"ring1\""),
            "both named `ring1`",
        ),
        (
            EXAMPLE.replace("translation = [0.1", "transl = [0.1"),
            "transl",
        ),
        (
            EXAMPLE.replace("[0.0, 0.0, 1.0]]", "[0.0, 0.0, 1.1]]"),
            "not a rotation",
        ),
        (
            EXAMPLE.replace("source = \"given\"", "source = \"rigid-body\""),
            "needs `body`",
        ),
        (
            EXAMPLE.replace(
                "points = [\"tip_a\", \"tip_b\", \"tip_c\"]",
                "points = [\"a\"]",
            ),
            "3 or more",
        ),
        (
            EXAMPLE.replace("0.7071067811865476]", "0.5]"),
            "unit length",
        ),
    ];
    for (text, needle) in cases {
        let e = MarkerMap::from_toml_str(&text, "m.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "{needle}: {e}");
        assert!(e.contains("m.toml"), "{e}");
    }
    let arm = Arm::preset("octopus").unwrap();
    let map = MarkerMap::from_toml_str(EXAMPLE, "m.toml").unwrap();
    let e = map.check_for(&arm, "m.toml").unwrap_err().to_string();
    assert!(e.contains("3 markers, the arm 8"), "{e}");
}

#[test]
fn calibration_recovers_known_offsets_with_a_given_world() {
    let arm = Arm::preset("br2").unwrap();
    let base_from_world = pose([0.4, -2.0, 0.9], [0.3, 1.2, -0.8]);
    let offsets = known_offsets();
    let rest = MarkerFrame::exact(&arm, arm.rest_strain());
    let frames: Vec<MarkerFrame> = (0..5)
        .map(|_| world_frame(&rest, &base_from_world, &offsets))
        .collect();
    let map = MarkerMap::for_arm(&arm, &MarkerMap::default_names(3), base_from_world);
    let cal = map.calibrate(&arm, &frames, None, "rest.npz").unwrap();
    for (m, o) in cal.markers.iter().zip(&offsets) {
        assert!(
            close_pose(&m.body_from_material, o, 1e-12),
            "{m:?} vs {o:?}"
        );
    }
    let info = cal.calibration.as_ref().unwrap();
    assert_eq!(info.frames, 5);
    assert!(!info.fitted_world);
    assert!(info.position_rms_m < 1e-12 && info.angle_rms_rad < 1e-9);
    // a bent frame, seen by the rig, registers onto the bent arm's marker poses
    let bent_arm = MarkerFrame::exact(&arm, &bent(&arm));
    let seen = world_frame(&bent_arm, &base_from_world, &offsets);
    let mut out = MarkerFrame::empty(3);
    cal.register_into(&seen, None, &mut out);
    for i in 0..3 {
        assert!((out.position[i] - bent_arm.position[i]).max_abs() < 1e-12);
        assert!((out.lab_from_material[i] - bent_arm.lab_from_material[i]).max_abs() < 1e-12);
    }
    // and survives its own file
    let back = MarkerMap::from_toml_str(&cal.to_toml_string(), "cal.toml").unwrap();
    assert_eq!(back, cal);
}

#[test]
fn calibration_from_a_moving_base_body() {
    let arm = Arm::preset("br2").unwrap();
    let body_from_base = pose([0.0, 0.0, 0.3], [0.0, 0.0, -0.02]);
    let offsets = known_offsets();
    let rest = MarkerFrame::exact(&arm, arm.rest_strain());
    let mut frames = Vec::new();
    let mut bases = Vec::new();
    for t in 0..4 {
        let world_from_body = pose([0.1 * t as f64, 0.2, -0.3], [0.5, 0.01 * t as f64, 2.0]);
        let base_from_world = world_from_body.compose(&body_from_base).inverse();
        frames.push(world_frame(&rest, &base_from_world, &offsets));
        bases.push(Some(world_from_body));
    }
    // one frame without the base body is skipped
    frames.push(frames[0].clone());
    bases.push(None);
    let mut map = MarkerMap::for_arm(&arm, &MarkerMap::default_names(3), Pose::IDENTITY);
    map.registration = Registration::RigidBody {
        name: "base".into(),
        body_from_base,
    };
    let cal = map
        .calibrate(&arm, &frames, Some(&bases), "rest.npz")
        .unwrap();
    assert_eq!(cal.calibration.as_ref().unwrap().frames, 4);
    for (m, o) in cal.markers.iter().zip(&offsets) {
        assert!(close_pose(&m.body_from_material, o, 1e-9), "{m:?} vs {o:?}");
    }
    let mut out = MarkerFrame::empty(3);
    cal.register_into(&frames[4], None, &mut out);
    assert_eq!(out.valid_count(), 0, "no base body, no registration");
}

#[test]
fn the_world_is_fitted_from_rest_when_the_rings_are_aligned() {
    let arm = Arm::preset("br2").unwrap();
    let base_from_world = pose([2.0, 0.3, -0.4], [0.2, -0.1, 1.3]);
    let identity = vec![Pose::IDENTITY; 3];
    let rest = MarkerFrame::exact(&arm, arm.rest_strain());
    let frames = vec![world_frame(&rest, &base_from_world, &identity); 3];
    let mut map = MarkerMap::for_arm(&arm, &MarkerMap::default_names(3), Pose::IDENTITY);
    map.registration = Registration::Rest;
    assert!(!map.is_registered());
    let cal = map.calibrate(&arm, &frames, None, "rest.npz").unwrap();
    let Registration::Given {
        base_from_world: fitted,
    } = &cal.registration
    else {
        panic!("fitted")
    };
    assert!(close_pose(fitted, &base_from_world, 1e-9), "{fitted:?}");
    for m in &cal.markers {
        assert!(close_pose(&m.body_from_material, &Pose::IDENTITY, 1e-9));
    }
    assert!(cal.calibration.as_ref().unwrap().fitted_world);

    // rings turned about the arm's axis and off-centre: the registration still puts the
    // rest frames exactly on the rest arm
    let offsets: Vec<Pose> = known_offsets();
    let frames = vec![world_frame(&rest, &base_from_world, &offsets); 2];
    let cal = map.calibrate(&arm, &frames, None, "rest.npz").unwrap();
    let mut out = MarkerFrame::empty(3);
    cal.register_into(&frames[0], None, &mut out);
    for i in 0..3 {
        assert!((out.position[i] - rest.position[i]).max_abs() < 1e-12);
        assert!((out.lab_from_material[i] - rest.lab_from_material[i]).max_abs() < 1e-12);
    }
}

#[test]
fn calibration_needs_frames_that_see_every_marker() {
    let arm = Arm::preset("br2").unwrap();
    let mut f = MarkerFrame::empty(3);
    f.valid[1] = false;
    let map = MarkerMap::for_arm(&arm, &MarkerMap::default_names(3), Pose::IDENTITY);
    let e = map
        .calibrate(&arm, &[f], None, "rest.npz")
        .unwrap_err()
        .to_string();
    assert!(e.contains("all markers visible"), "{e}");
    let _ = Mat3::IDENTITY;
}
