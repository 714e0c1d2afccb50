//! A recording of the BR2 testbed as a motion-capture export gives it — float32 arrays,
//! directors rounded to 5 decimals, NaN for occluded markers and no `valid` array —
//! reconstructs to within 1e-6 m of the float64 recording with the same markers valid.

mod common;

use common::*;
use fastrod_core::Arm;
use fastrod_io::npz::NpzOut;
use fastrod_io::tolerance::Precision;
use fastrod_io::{MarkerRecording, Reconstruction};
use fastrod_solve::{Inputs, ReconstructOptions, SolverKind, reconstruct};
use ndarray::{ArrayD, IxDyn};

/// Writes `rec` as a float32 export: directors rounded to 5 decimals, NaN where a marker
/// is occluded, no `valid` array.
fn write_export(rec: &MarkerRecording, path: &std::path::Path) {
    let (t, m) = (rec.len(), rec.marker_s.len());
    let mut x = Vec::new();
    let mut d = Vec::new();
    for f in &rec.frames {
        for j in 0..m {
            let seen = f.valid[j];
            for a in 0..3 {
                x.push(if seen {
                    f.position[j][a] as f32
                } else {
                    f32::NAN
                });
            }
            for r in 0..3 {
                for c in 0..3 {
                    let v = (f.lab_from_material[j].0[c][r] * 1e5).round() / 1e5;
                    d.push(if seen { v as f32 } else { f32::NAN });
                }
            }
        }
    }
    let a = |shape: &[usize], v: Vec<f32>| ArrayD::from_shape_vec(IxDyn(shape), v).unwrap();
    let mut out = NpzOut::create(path, false).unwrap();
    out.array(
        "time",
        &a(&[t], rec.time.iter().map(|v| *v as f32).collect()),
    )
    .unwrap();
    out.array(
        "marker_s",
        &a(&[m], rec.marker_s.iter().map(|v| *v as f32).collect()),
    )
    .unwrap();
    out.array("marker_position", &a(&[t, m, 3], x)).unwrap();
    out.array("marker_director", &a(&[t, m, 3, 3], d)).unwrap();
    out.finish().unwrap();
}

fn max_node_distance(a: &Reconstruction, b: &Reconstruction) -> f64 {
    a.frames
        .iter()
        .zip(&b.frames)
        .flat_map(|(f, g)| {
            f.posture
                .position
                .iter()
                .zip(&g.posture.position)
                .map(|(x, y)| (*x - *y).norm())
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_float32_export_reconstructs_like_the_float64_recording() {
    let model = br2_model();
    let mut rec = br2_held_out(2, 15, 21);
    // occlusions: one marker in a few frames
    for (t, j) in [(3, 2), (4, 2), (11, 0), (20, 1)] {
        rec.frames[t].valid[j] = false;
    }
    let dir = tempfile::tempdir().unwrap();
    let (p64, p32) = (dir.path().join("f64.npz"), dir.path().join("f32.npz"));
    rec.write_npz(&p64).unwrap();
    write_export(&rec, &p32);
    let r64 = MarkerRecording::read_npz(&p64).unwrap();
    let r32 = MarkerRecording::read_npz(&p32).unwrap();
    assert_eq!(r32.input.precision, Precision::F32);
    assert_eq!(r32.input.nan_occluded, 4);
    assert!(r32.input.projected_directors > 0);
    for (a, b) in r64.frames.iter().zip(&r32.frames) {
        assert_eq!(a.valid, b.valid);
    }
    let inputs = Inputs::with_guess(std::sync::Arc::new(model));
    for solver in [SolverKind::NnLm, SolverKind::Lm] {
        let options = ReconstructOptions::new(solver);
        let a = reconstruct(&inputs, &r64, &options).unwrap().reconstruction;
        let b = reconstruct(&inputs, &r32, &options).unwrap().reconstruction;
        assert!(a.frames.iter().all(|f| !f.flagged));
        let d = max_node_distance(&a, &b);
        eprintln!("{solver}: largest node distance float32 export vs float64: {d:.2e} m");
        assert!(d < 1e-6, "{solver}: {d:e} m");
    }
}

#[test]
fn summaries_leave_out_flagged_frames_and_say_so() {
    let model = br2_model();
    let inputs = Inputs::with_guess(std::sync::Arc::new(model));
    let mut rec = br2_held_out(1, 6, 3);
    for f in &mut rec.frames {
        f.valid.iter_mut().for_each(|v| *v = false);
    }
    let out = reconstruct(&inputs, &rec, &ReconstructOptions::default()).unwrap();
    assert_eq!(out.summary.flagged, 6);
    let text = out.summary.report();
    assert!(text.contains("none of the 6 frames"), "{text}");
    assert!(!text.contains("NaN"), "{text}");

    rec.frames[2].valid = vec![true; 3];
    let text = reconstruct(&inputs, &rec, &ReconstructOptions::default())
        .unwrap()
        .summary
        .report();
    assert!(
        text.contains("1 reconstructed, 5 flagged and left out"),
        "{text}"
    );
    assert!(!text.contains("NaN"), "{text}");
}

#[test]
fn a_solver_stopped_by_its_cap_says_so() {
    let arm = Arm::preset("br2").unwrap();
    let rec = br2_held_out(1, 5, 4);
    let inputs = Inputs::with_arm(arm);
    let mut options = ReconstructOptions::new(SolverKind::LmFull);
    options.frame.lm.max_iterations = 1;
    let out = reconstruct(&inputs, &rec, &options).unwrap();
    assert_eq!(out.summary.unconverged, 5);
    assert!(out.reconstruction.frames.iter().all(|f| !f.converged));
    let text = out.summary.report();
    assert!(text.contains("not converged: 5 of 5 frames"), "{text}");
    options.frame.lm.max_iterations = 200;
    let out = reconstruct(&inputs, &rec, &options).unwrap();
    assert_eq!(out.summary.unconverged, 0, "{}", out.summary.report());
}
