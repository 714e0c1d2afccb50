//! The estimators on the command line: `fastrod reconstruct --solver nn+map` and
//! `--temporal filter|smoother` on a short BR2 recording with a small trained model,
//! `fastrod bench accuracy` (table, CSV, figure), and bad settings refused with a message
//! that names the fix.

mod common;
use common::*;

use std::path::Path;

use fastrod_core::{Arm, MarkerNoise};
use fastrod_io::{MarkerRecording, Reconstruction};
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{BasisOptions, SampleOptions, StrainBasis, TrainOptions, sample, train};

const NOISE: MarkerNoise = MarkerNoise {
    position: 0.005,
    angle: 0.01,
};

/// A small model of `arm` (with its prior and process noise): the `br2_like` family's basis,
/// `samples` noisy training samples, `epochs` epochs.
fn trained(arm: &Arm, samples: usize, epochs: usize, learning_rate: f64) -> fastrod_learn::Model {
    let basis =
        StrainBasis::fit_dataset(&br2_like(arm, 12, 20, 1), &BasisOptions::for_arm(arm)).unwrap();
    let set = sample(
        &basis,
        &SampleOptions {
            count: samples,
            seed: 1,
            noise: NOISE,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    train(
        &set,
        &TrainOptions {
            epochs,
            learning_rate,
            ..TrainOptions::default()
        },
    )
    .unwrap()
    .model
}

/// A small model (with its prior and process noise) and a held-out recording with ground
/// truth (frame 3 with one marker occluded, frame 5 with all), and its truth as a dataset.
fn setup(dir: &Path) {
    let arm = Arm::preset("br2").unwrap();
    let model = trained(&arm, 2000, 5, 3e-3);
    assert!(model.prior().is_some(), "a trained model stores its prior");
    model.save(&dir.join("model.fastrod")).unwrap();
    let held = br2_like(&arm, 2, 10, 42);
    held.write_npz(&dir.join("truth.npz")).unwrap();
    let mut rec = MarkerRecording::from_dataset(&held, &NOISE, 3);
    rec.frames[3].valid[1] = false;
    rec.frames[5].valid = vec![false; 3];
    rec.write_npz(&dir.join("recording.npz")).unwrap();
}

#[test]
fn map_filter_and_smoother_reconstruct_and_the_accuracy_bench_runs() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    for (temporal, solver) in [
        ("none", "nn+map"),
        ("filter", "nn+map+filter"),
        ("smoother", "nn+map+smoother"),
    ] {
        let out = p(&format!("{temporal}.npz"));
        let o = fastrod(&[
            "reconstruct",
            &p("recording.npz"),
            "--model",
            &p("model.fastrod"),
            "--temporal",
            temporal,
            "--out",
            &out,
        ]);
        assert!(o.status.success(), "{temporal}: {}", stderr(&o));
        let r = Reconstruction::read_npz(Path::new(&out)).unwrap();
        assert_eq!(r.frames.len(), 20);
        assert_eq!(r.solver, solver, "{temporal}: the model's default");
        // the frame without markers: flagged without a temporal model, predicted with one
        assert_eq!(r.frames[5].flagged, temporal == "none", "{temporal}");
        assert!(!r.frames[3].flagged, "{temporal}: one marker occluded");
        for f in &r.frames {
            assert!(
                f.posture
                    .position
                    .iter()
                    .all(|x| x.0.iter().all(|v| v.is_finite()))
            );
        }
    }
    // the accuracy bench on the truth: a table, a CSV, a figure
    let stem = p("acc");
    let o = fastrod(&[
        "bench",
        "accuracy",
        "--model",
        &p("model.fastrod"),
        &p("truth.npz"),
        "--noise",
        "0.5,2",
        "--seeds",
        "1",
        "--out",
        &stem,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = text(&o.stdout);
    for e in ["nn", "nn+lm", "map", "filter", "smoother"] {
        assert!(table.contains(e), "{e} missing from\n{table}");
    }
    let csv = std::fs::read_to_string(format!("{stem}.csv")).unwrap();
    // a header and 2 levels × 5 estimators
    assert_eq!(csv.lines().count(), 11, "{csv}");
    for ext in ["png", "svg"] {
        assert!(Path::new(&format!("{stem}.{ext}")).exists(), "{ext}");
    }
}

#[test]
fn bad_estimation_settings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let run = |extra: &[&str]| {
        let (rec, model, out) = (p("recording.npz"), p("model.fastrod"), p("x.npz"));
        let mut args = vec!["reconstruct", &rec, "--model", &model, "--out", &out];
        args.extend_from_slice(extra);
        fastrod(&args)
    };
    for (extra, says) in [
        (&["--noise-position", "0"][..], "MapOptions::noise.position"),
        (
            &["--noise-position", "NaN"][..],
            "MapOptions::noise.position",
        ),
        (&["--noise-angle=-0.1"][..], "MapOptions::noise.angle"),
        (
            &["--temporal", "smoother", "--solver", "nn+lm"][..],
            "nn+map",
        ),
        (&["--temporal", "sometimes"][..], "none, filter or smoother"),
        (&["--process-scale", "0"][..], "process_scale"),
    ] {
        let o = run(extra);
        assert!(!o.status.success(), "{extra:?} accepted");
        assert!(stderr(&o).contains(says), "{extra:?}: {}", stderr(&o));
    }
    let o = fastrod(&[
        "bench",
        "accuracy",
        "--model",
        &p("model.fastrod"),
        &p("truth.npz"),
        "--noise=-1",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("noise levels"), "{}", stderr(&o));
}

/// `reconstruct` without `--solver`: nn+map for a model of an arm whose
/// `reconstruction.map_refinement` is set (br2 and octopus, measured: docs/estimation.md),
/// nn+lm for one whose is not, nn+map again with `--temporal`.
#[test]
fn the_default_solver_follows_the_arms_map_refinement() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    assert!(
        Arm::preset("br2")
            .unwrap()
            .spec()
            .reconstruction
            .map_refinement
    );
    assert!(
        Arm::preset("octopus")
            .unwrap()
            .spec()
            .reconstruction
            .map_refinement
    );
    // the same BR2 rod with the setting off
    let mut spec = Arm::preset("br2").unwrap().spec().clone();
    spec.reconstruction.map_refinement = false;
    let arm = Arm::from_spec(spec).unwrap();
    let model = trained(&arm, 500, 1, TrainOptions::default().learning_rate);
    assert!(model.prior().is_some());
    model.save(&dir.path().join("plain.fastrod")).unwrap();
    for (model, temporal, solver) in [
        ("model.fastrod", "none", "nn+map"),
        ("plain.fastrod", "none", "nn+lm"),
        ("plain.fastrod", "filter", "nn+map+filter"),
    ] {
        let out = p("default.npz");
        let o = fastrod(&[
            "reconstruct",
            &p("recording.npz"),
            "--model",
            &p(model),
            "--temporal",
            temporal,
            "--out",
            &out,
        ]);
        assert!(o.status.success(), "{model} {temporal}: {}", stderr(&o));
        let r = Reconstruction::read_npz(Path::new(&out)).unwrap();
        assert_eq!(r.solver, solver, "{model}, --temporal {temporal}");
    }
}
