//! Real motion-capture numbers are read, honestly: float32 arrays, directors rounded to 5
//! decimals, NaN for occluded markers; what is beyond repair is refused by frame and
//! marker.

use std::path::Path;

use fastrod_core::{Arm, MarkerFrame, Strain, Vec3};
use fastrod_io::MarkerRecording;
use fastrod_io::npz::NpzOut;
use fastrod_io::tolerance::Precision;
use ndarray::{ArrayD, IxDyn};

fn bent(arm: &Arm, a: f64) -> Strain {
    let mut s = arm.rest_strain().clone();
    for k in &mut s.kappa {
        *k = Vec3::new(a, -0.5 * a, 0.3);
    }
    s
}

/// Writes a BR2 recording the way a mocap export would: `f32`, directors rounded to
/// `decimals`, NaN for (frame 1, marker 2), no `valid` array.
fn write_export(path: &Path, decimals: i32, shear: f64) -> Vec<MarkerFrame> {
    let arm = Arm::preset("br2").unwrap();
    let frames: Vec<MarkerFrame> = (0..4)
        .map(|t| MarkerFrame::exact(&arm, &bent(&arm, 1.0 + t as f64)))
        .collect();
    let (t, m) = (frames.len(), 3);
    let scale = 10f64.powi(decimals);
    let mut x = Vec::new();
    let mut d = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        for j in 0..m {
            let nan = i == 1 && j == 2;
            for a in 0..3 {
                x.push(if nan {
                    f32::NAN
                } else {
                    f.position[j][a] as f32
                });
            }
            for r in 0..3 {
                for c in 0..3 {
                    // row form: [r, c] = component c of d_(r+1) = R[c][r]
                    let mut v = (f.lab_from_material[j].0[c][r] * scale).round() / scale;
                    if i == 3 && j == 0 && r == 0 && c == 1 {
                        v += shear;
                    }
                    d.push(if nan { f32::NAN } else { v as f32 });
                }
            }
        }
    }
    let mut out = NpzOut::create(path, true).unwrap();
    let a = |shape: &[usize], v: Vec<f32>| ArrayD::from_shape_vec(IxDyn(shape), v).unwrap();
    out.array("time", &a(&[t], (0..t).map(|i| i as f32 * 0.01).collect()))
        .unwrap();
    out.array(
        "marker_s",
        &a(
            &[m],
            arm.marker_arc_lengths().iter().map(|s| *s as f32).collect(),
        ),
    )
    .unwrap();
    out.array("marker_position", &a(&[t, m, 3], x)).unwrap();
    out.array("marker_director", &a(&[t, m, 3, 3], d)).unwrap();
    out.finish().unwrap();
    frames
}

#[test]
fn a_float32_export_with_rounded_directors_and_nan_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("export.npz");
    let exact = write_export(&path, 5, 0.0);
    let rec = MarkerRecording::read_npz(&path).unwrap();
    assert_eq!(rec.input.precision, Precision::F32);
    assert_eq!(rec.input.nan_occluded, 1);
    assert!(!rec.frames[1].valid[2]);
    assert_eq!(
        rec.frames
            .iter()
            .map(MarkerFrame::valid_count)
            .sum::<usize>(),
        11
    );
    assert!(rec.input.projected_directors >= 10, "{:?}", rec.input);
    assert!(rec.input.largest_projection > 1e-6 && rec.input.largest_projection < 1e-4);
    let text = rec.input.describe();
    assert!(
        text.contains("projected") && text.contains("occluded"),
        "{text}"
    );
    for (f, e) in rec.frames.iter().zip(&exact) {
        for j in 0..3 {
            if f.valid[j] {
                assert!(f.lab_from_material[j].orthonormality_error() < 1e-14);
                assert!((f.lab_from_material[j] - e.lab_from_material[j]).max_abs() < 2e-5);
                assert!((f.position[j] - e.position[j]).max_abs() < 1e-7);
            }
        }
    }
    // the float32 arc lengths fit the arm
    let arm = Arm::preset("br2").unwrap();
    rec.check_for(&arm, "export.npz").unwrap();
}

#[test]
fn directors_beyond_the_tolerance_are_refused_by_frame_and_marker() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("export.npz");
    write_export(&path, 5, 0.02);
    let e = MarkerRecording::read_npz(&path).unwrap_err().to_string();
    assert!(e.contains("frame 3, marker 0"), "{e}");
    assert!(e.contains("not a rotation"), "{e}");
}

#[test]
fn nan_in_a_marker_said_to_be_valid_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.npz");
    let arm = Arm::preset("br2").unwrap();
    let mut f = MarkerFrame::exact(&arm, &bent(&arm, 1.0));
    f.position[1] = Vec3::new(f64::NAN, 0.0, 0.0);
    let rec = MarkerRecording {
        arm: None,
        time: vec![0.0],
        marker_s: arm.marker_arc_lengths().to_vec(),
        frames: vec![f],
        truth: None,
        input: Default::default(),
    };
    rec.write_npz(&path).unwrap();
    let e = MarkerRecording::read_npz(&path).unwrap_err().to_string();
    assert!(e.contains("frame 0") && e.contains("marker 1"), "{e}");
    assert!(e.contains("invalid"), "{e}");
}
