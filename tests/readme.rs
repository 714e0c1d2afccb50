//! The README's Rust example against the command line: the one-frame `Reconstructor`
//! looped over the README's recording gives what `fastrod reconstruct` writes for it, to
//! 1e-12, with every solver; and the small model and recording the README uses
//! (`tests/data/br2_small.fastrod`, `tests/data/br2_small_recording.npz`), which the
//! ignored test `regenerate_readme_data` writes.

mod common;
use common::*;

use std::path::Path;

use fastrod::prelude::*;
use fastrod::{Reconstruction, StrainBasis};
use fastrod_core::MarkerNoise;
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{BasisOptions, SampleOptions, TrainOptions, sample, train};

const MODEL: &str = "tests/data/br2_small.fastrod";
const RECORDING: &str = "tests/data/br2_small_recording.npz";

/// `|a − b| ≤ tol·max(1, |a|, |b|)`, NaN equal to NaN.
fn close(a: f64, b: f64, tol: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn the_reconstructor_gives_what_fastrod_reconstruct_writes_with_every_solver() {
    let dir = tempfile::tempdir().unwrap();
    let recording = MarkerRecording::read_npz(Path::new(RECORDING)).unwrap();
    let model = Model::load(Path::new(MODEL)).unwrap();
    for solver in SolverKind::ALL {
        let out = dir.path().join(format!("{solver}.npz"));
        let o = fastrod(&[
            "reconstruct",
            RECORDING,
            "--model",
            MODEL,
            "--solver",
            solver.name(),
            "--fb-iterations",
            "300",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{solver}: {}", stderr(&o));
        let cli = Reconstruction::read_npz(&out).unwrap();
        // the README's loop, in the library
        let mut options = ReconstructorOptions::new(solver);
        options.fb.max_iterations = 300;
        let mut reconstructor = Reconstructor::from_model(model.clone(), options).unwrap();
        assert_eq!(cli.frames.len(), recording.len());
        let mut flagged = 0;
        for (t, (frame, written)) in recording.frames.iter().zip(&cli.frames).enumerate() {
            let r = reconstructor.reconstruct(frame).unwrap();
            let what = format!("{solver} frame {t}");
            assert_eq!(r.flagged(), written.flagged, "{what}");
            flagged += usize::from(r.flagged());
            assert_eq!(r.iterations, written.iterations, "{what}");
            assert!(close(r.objective(), written.objective, 1e-12), "{what}");
            assert!(close(r.error(), written.error, 1e-12), "{what}");
            assert!(
                r.posture.max_position_diff(&written.posture) <= 1e-12,
                "{what}"
            );
            assert!(r.strain.max_abs_diff(&written.strain) <= 1e-12, "{what}");
            assert_eq!(r.coefficients.len(), written.coefficients.len(), "{what}");
            for (a, b) in r.coefficients.iter().zip(&written.coefficients) {
                assert!(close(*a, *b, 1e-12), "{what}: {a} vs {b}");
            }
        }
        // the recording has one frame without markers, and one with an occluded marker
        // that only the network alone cannot serve
        assert_eq!(flagged, if solver == SolverKind::Nn { 2 } else { 1 });
    }
}

/// Writes the README's model and recording (run with `cargo test --release --test readme
/// -- --ignored` after a change of the model or recording format): a BR2 network trained
/// for a few epochs on `fastrod-learn`'s synthetic BR2-like family, and 20 held-out noisy
/// frames of the same family with marker 1 occluded in frame 4 and every marker in
/// frame 9.
#[test]
#[ignore = "rewrites tests/data/br2_small.*; run after a change of the file formats"]
fn regenerate_readme_data() {
    let arm = Arm::preset("br2").unwrap();
    let noise = MarkerNoise {
        position: 0.005,
        angle: 0.01,
    };
    let basis =
        StrainBasis::fit_dataset(&br2_like(&arm, 12, 20, 1), &BasisOptions::for_arm(&arm)).unwrap();
    let set = sample(
        &basis,
        &SampleOptions {
            count: 4000,
            seed: 1,
            noise,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let model = train(
        &set,
        &TrainOptions {
            epochs: 20,
            learning_rate: 3e-3,
            ..TrainOptions::default()
        },
    )
    .unwrap()
    .model;
    model.save(Path::new(MODEL)).unwrap();
    let mut recording = MarkerRecording::from_dataset(&br2_like(&arm, 1, 20, 42), &noise, 3);
    recording.truth = None;
    recording.frames[4].valid[1] = false;
    recording.frames[9].valid = vec![false; arm.marker_count()];
    recording.write_npz(Path::new(RECORDING)).unwrap();
}
