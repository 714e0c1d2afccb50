//! `fastrod view` on files: the page, the snapshots, and clear errors for bad input.

mod common;

use std::path::Path;
use std::process::Command;

use common::{fastrod, stderr};
use fastrod_core::{Arm, MarkerNoise, Objective, Vec3, Workspace, integrate};
use fastrod_io::npz::NpzOut;
use fastrod_io::{MarkerRecording, ReconstructedFrame, Reconstruction, StrainDataset};

/// A small BR2 trajectory (20 elements, `frames` at 30 Hz): dataset, recording, and an
/// estimate off by 0.4 1/m in κ2, written into `dir` as `ds.npz`, `rec.npz`, `est.npz`.
fn write_files(dir: &Path, frames: usize, prefix: &str) {
    let mut spec = Arm::preset("br2").unwrap().spec().clone();
    spec.elements = 20;
    let arm = Arm::from_spec(spec).unwrap();
    let mut ds = StrainDataset::new(arm.clone());
    for f in 0..frames {
        let t = f as f64 / 30.0;
        let mut s = arm.rest_strain().clone();
        for k in &mut s.kappa {
            *k = Vec3::new(4.0 * t.sin(), 6.0 * t, 2.0);
        }
        ds.push_strain(t, 0, s);
    }
    let rec = MarkerRecording::from_dataset(&ds, &MarkerNoise::REFERENCE, 1);
    let objective = Objective::new(&arm);
    let mut ws = Workspace::new(&arm);
    let est = Reconstruction {
        arm: arm.clone(),
        time: rec.time.clone(),
        frames: ds
            .frames
            .iter()
            .zip(&rec.frames)
            .map(|(f, m)| {
                let mut s = f.strain.clone();
                for k in &mut s.kappa {
                    k[1] += 0.4;
                }
                let posture = integrate(&arm, &s);
                let terms = objective.value_at_posture(&arm, &s, &posture, m, &mut ws);
                ReconstructedFrame {
                    beyond_prior: false,
                    smoothed: false,
                    posture,
                    strain: s,
                    coefficients: vec![0.0],
                    objective: terms.value,
                    error: terms.error(),
                    normalized_loss: terms.normalized_loss(),
                    latency_s: 1e-5,
                    iterations: 1,
                    flagged: false,
                    converged: true,
                    rejected: Vec::new(),
                }
            })
            .collect(),
        solver: "test".into(),
    };
    ds.write_npz(&dir.join(format!("{prefix}ds.npz"))).unwrap();
    rec.write_npz(&dir.join(format!("{prefix}rec.npz")))
        .unwrap();
    est.write_npz(&dir.join(format!("{prefix}est.npz")))
        .unwrap();
}

fn p(dir: &Path, name: &str) -> String {
    dir.join(name).display().to_string()
}

#[test]
fn view_writes_a_page_and_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_files(d, 12, "");
    // the page, by default view.html in the working folder
    let o = Command::new(env!("CARGO_BIN_EXE_fastrod"))
        .args(["view", "rec.npz", "est.npz", "ds.npz"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("4 layers × 12 frames"),
        "{}",
        stderr(&o)
    );
    let page = std::fs::read_to_string(d.join("view.html")).unwrap();
    assert!(page.contains("<canvas id=\"gl\"") && page.contains("rec.npz + est.npz + ds.npz"));
    // snapshots only: no page
    let o = fastrod(&[
        "view",
        &p(d, "rec.npz"),
        &p(d, "est.npz"),
        "--png",
        &p(d, "s.png"),
        "--svg",
        &p(d, "s.svg"),
        "--frames",
        "0,5,11",
        "--camera",
        "-60,30",
        "--size",
        "800x600",
        "--title",
        "three instants",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::metadata(d.join("s.png")).unwrap().len() > 20_000);
    let svg = std::fs::read_to_string(d.join("s.svg")).unwrap();
    assert!(svg.contains("three instants") && svg.contains("azimuth -60°"));
    // page and snapshot together
    let o = fastrod(&[
        "view",
        &p(d, "est.npz"),
        "--out",
        &p(d, "only.html"),
        "--png",
        &p(d, "t.png"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("only.html").exists() && d.join("t.png").exists());
}

#[test]
fn view_refuses_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_files(d, 12, "");
    write_files(d, 9, "short_");
    let fails = |args: &[&str], expect: &str| {
        let o = fastrod(args);
        assert_eq!(o.status.code(), Some(2), "{args:?} should fail");
        let e = stderr(&o);
        assert!(e.contains(expect), "{args:?}: `{expect}` not in:\n{e}");
        assert!(!e.contains("panicked"), "{e}");
    };
    // a file of another kind
    let mut out = NpzOut::create(&d.join("basis.npz"), false).unwrap();
    out.f64("mean", &[2], vec![0.0; 2]).unwrap();
    out.finish().unwrap();
    fails(
        &["view", &p(d, "basis.npz")],
        "is none of the files fastrod view shows (it holds `mean`)",
    );
    // not an archive, a truncated one
    std::fs::write(d.join("model.fastrod"), b"not a zip").unwrap();
    fails(&["view", &p(d, "model.fastrod")], "is not a .npz archive");
    let bytes = std::fs::read(d.join("est.npz")).unwrap();
    std::fs::write(d.join("cut.npz"), &bytes[..bytes.len() / 2]).unwrap();
    fails(&["view", &p(d, "cut.npz")], "cut.npz");
    // arrays of inconsistent shapes within a file
    let arm = Arm::preset("br2").unwrap();
    let mut out = NpzOut::create(&d.join("bad.npz"), false).unwrap();
    out.f64("time", &[4], vec![0.0, 0.1, 0.2, 0.3]).unwrap();
    out.f64("position", &[4, 3, 50], vec![0.0; 600]).unwrap();
    out.f64("coefficients", &[4, 1], vec![0.0; 4]).unwrap();
    out.string("arm", &arm.to_json_string()).unwrap();
    out.finish().unwrap();
    fails(
        &["view", &p(d, "bad.npz")],
        "array `position` has shape [4, 3, 50], expected (T, 3, n+1)",
    );
    // files of different trajectories
    fails(
        &["view", &p(d, "rec.npz"), &p(d, "short_est.npz")],
        "has 9 frames but",
    );
    // frames out of range, --frames without a snapshot
    fails(
        &[
            "view",
            &p(d, "est.npz"),
            "--png",
            &p(d, "x.png"),
            "--frames",
            "3,12",
        ],
        "frame 12 is out of range: the view has 12 frames (0 to 11)",
    );
    fails(
        &["view", &p(d, "est.npz"), "--frames", "3"],
        "--frames picks the frames",
    );
    fails(
        &[
            "view",
            &p(d, "est.npz"),
            "--png",
            &p(d, "x.png"),
            "--size",
            "big",
        ],
        "--size big",
    );
    fails(
        &["view", &p(d, "est.npz"), "--png", &p(d, "x.gif")],
        ".png or .svg",
    );
    fails(&["view", &p(d, "nothing.npz")], "nothing.npz");
    // an output that would replace an input
    fails(
        &["view", &p(d, "est.npz"), "--out", &p(d, "est.npz")],
        "est.npz",
    );
    assert!(fastrod_io::Reconstruction::read_npz(&d.join("est.npz")).is_ok());
    assert!(!d.join("x.png").exists());
}
