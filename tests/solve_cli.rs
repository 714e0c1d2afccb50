//! `fastrod reconstruct` and `fastrod bench reconstruct`, run for real: every solver on a
//! short BR2 recording with a small trained model, occlusion, the files written, and bad
//! input refused with exit code 2 and a message that names the fix.

mod common;
use common::*;

use std::path::Path;

use fastrod_core::{Arm, MarkerNoise};
use fastrod_io::npz::NpzIn;
use fastrod_io::{MarkerRecording, Reconstruction};
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{BasisOptions, SampleOptions, StrainBasis, TrainOptions, sample, train};

/// A basis, a small model and a held-out recording with ground truth (frame 2 with one
/// marker occluded, frame 4 with all).
fn setup(dir: &Path) {
    let arm = Arm::preset("br2").unwrap();
    let ds = br2_like(&arm, 12, 20, 1);
    let basis = StrainBasis::fit_dataset(&ds, &BasisOptions::for_arm(&arm)).unwrap();
    basis.write_npz(&dir.join("basis.npz")).unwrap();
    let set = sample(
        &basis,
        &SampleOptions {
            count: 2000,
            seed: 1,
            noise: MarkerNoise {
                position: 0.005,
                angle: 0.01,
            },
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let model = train(
        &set,
        &TrainOptions {
            epochs: 5,
            learning_rate: 3e-3,
            ..TrainOptions::default()
        },
    )
    .unwrap()
    .model;
    model.save(&dir.join("model.fastrod")).unwrap();
    let held = br2_like(&arm, 1, 8, 42);
    let mut rec = MarkerRecording::from_dataset(
        &held,
        &MarkerNoise {
            position: 0.005,
            angle: 0.01,
        },
        3,
    );
    rec.frames[2].valid[1] = false;
    rec.frames[4].valid = vec![false; 3];
    rec.write_npz(&dir.join("recording.npz")).unwrap();
}

#[test]
fn reconstruct_with_every_solver_and_bench_them() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    for (solver, source) in [
        ("nn", ["--model", "model.fastrod"]),
        ("nn+lm", ["--model", "model.fastrod"]),
        ("lm", ["--basis", "basis.npz"]),
        ("lm-full", ["--arm", "br2"]),
        ("fb", ["--arm", "br2"]),
    ] {
        let out = p(&format!("{solver}.npz"));
        let recording = p("recording.npz");
        let src = if source[0] == "--arm" {
            source[1].to_string()
        } else {
            p(source[1])
        };
        let o = fastrod(&[
            "reconstruct",
            &recording,
            "--solver",
            solver,
            source[0],
            &src,
            "--out",
            &out,
            "--fb-iterations",
            "500",
        ]);
        let err = text(&o.stderr);
        assert!(o.status.success(), "{solver}: {err}");
        assert!(
            err.contains("centreline error mean") && err.contains("% of L"),
            "{err}"
        );
        assert!(err.contains("normalised loss"), "{err}");
        let r = Reconstruction::read_npz(Path::new(&out)).unwrap();
        assert_eq!(r.frames.len(), 8);
        assert_eq!(r.solver, solver);
        assert!(r.frames[4].flagged, "{solver}: the frame without markers");
        assert_eq!(
            r.frames[2].flagged,
            solver == "nn",
            "{solver}: one marker occluded"
        );
        assert!(r.frames[0].objective.is_finite() && r.frames[0].latency_s > 0.0);
    }
    // the covariance file
    let o = fastrod(&[
        "reconstruct",
        &p("recording.npz"),
        "--model",
        &p("model.fastrod"),
        "--out",
        &p("c.npz"),
        "--covariance",
        &p("cov.npz"),
        "--huber",
        "0.05",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(dir.path().join("cov.npz").exists());
    // the strains' variances of lm-full: (T, N), NaN only for the frame without markers
    let o = fastrod(&[
        "reconstruct",
        &p("recording.npz"),
        "--arm",
        "br2",
        "--solver",
        "lm-full",
        "--out",
        &p("f.npz"),
        "--covariance",
        &p("var.npz"),
    ]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("strains' posterior variances"), "{err}");
    let npz = NpzIn::open(&dir.path().join("var.npz")).unwrap();
    let var = npz.f64("strain_variance", "").unwrap();
    let arm = Arm::preset("br2").unwrap();
    let big_n: usize = arm
        .free_strains()
        .components()
        .map(|c| c.grid_len(arm.elements()))
        .sum();
    assert_eq!(var.shape(), &[8, big_n]);
    assert_eq!(npz.f64("time", "").unwrap().shape(), &[8]);
    assert!(npz.f64("covariance", "").is_err());
    let component = npz.i64("strain_variance_component", "").unwrap();
    let point = npz.i64("strain_variance_point", "").unwrap();
    assert_eq!((component.len(), point.len()), (big_n, big_n));
    // grid point by grid point (the curvatures on the n − 1 Voronoi points)
    assert!((1..big_n).all(|j| point[j - 1] <= point[j]));
    let last = arm.elements() - if arm.free_strains().any_nu() { 1 } else { 2 };
    assert_eq!(point[big_n - 1], last as i64);
    assert!(component.iter().all(|c| (0..6).contains(c)));
    for (t, row) in var.outer_iter().enumerate() {
        if t == 4 {
            assert!(row.iter().all(|v| v.is_nan()), "the flagged frame");
        } else {
            assert!(
                row.iter().all(|v| v.is_finite() && *v > 0.0),
                "frame {t}: {row:?}"
            );
        }
    }

    // the benchmark
    let o = fastrod(&[
        "bench",
        "reconstruct",
        &p("recording.npz"),
        "--model",
        &p("model.fastrod"),
        "--out",
        &p("bench"),
        "--fb-cold-frames",
        "2",
        "--fb-warm-frames",
        "3",
        "--fb-iterations",
        "300",
        "--warmup",
        "1",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let table = text(&o.stdout);
    for label in [
        "nn+lm",
        "lm (warm)",
        "lm-full (warm)",
        "fb (cold)",
        "fb (warm)",
        "fb (cold) / nn:",
        // the model stores its prior: the MAP refinement runs, in turns with nn+lm
        "nn+map ",
        "nn+map − nn+lm:",
    ] {
        assert!(table.contains(label), "{label}: {table}");
    }
    for ext in ["csv", "png", "svg"] {
        assert!(dir.path().join(format!("bench.{ext}")).exists(), "{ext}");
    }
}

#[test]
fn bad_input_exits_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        // nn needs a model
        (
            vec!["--solver".into(), "nn".into(), "--arm".into(), "br2".into()],
            "--model",
        ),
        // settings out of range
        (
            vec![
                "--model".into(),
                p("model.fastrod"),
                "--refine-iterations".into(),
                "0".into(),
            ],
            "--refine-iterations",
        ),
        (
            vec![
                "--arm".into(),
                "br2".into(),
                "--solver".into(),
                "fb".into(),
                "--fb-step".into(),
                "0".into(),
            ],
            "--fb-step",
        ),
        // a recording of another arm
        (
            vec![
                "--arm".into(),
                "octopus".into(),
                "--solver".into(),
                "lm-full".into(),
            ],
            "markers",
        ),
        // an unknown solver
        (vec!["--solver".into(), "lbfgs".into()], "lm-full"),
        // --covariance without a Levenberg–Marquardt solver
        (
            vec![
                "--arm".into(),
                "br2".into(),
                "--solver".into(),
                "fb".into(),
                "--covariance".into(),
                p("no.npz"),
            ],
            "lm-full: the strains' variances",
        ),
        // a basis for another arm than --arm
        (
            vec![
                "--basis".into(),
                p("basis.npz"),
                "--arm".into(),
                "octopus".into(),
                "--solver".into(),
                "lm".into(),
            ],
            "not the arm of the basis",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec![
            "reconstruct".to_string(),
            p("recording.npz"),
            "--out".into(),
            p("x.npz"),
        ];
        args.extend(extra.clone());
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = fastrod(&refs);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
    // a NaN in a valid marker is refused when the file is read
    let mut rec = MarkerRecording::read_npz(&dir.path().join("recording.npz")).unwrap();
    rec.frames[1].valid[0] = true;
    rec.frames[1].position[0].0[1] = f64::NAN;
    // (write_npz does not check; the reader does)
    rec.write_npz(&dir.path().join("nan.npz")).unwrap();
    let o = fastrod(&[
        "reconstruct",
        &p("nan.npz"),
        "--arm",
        "br2",
        "--solver",
        "lm-full",
        "--out",
        &p("y.npz"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("NaN"), "{}", text(&o.stderr));
}
