//! The `fastrod` binary, run for real.

mod common;
use common::*;

use std::path::Path;

use fastrod_core::{Arm, Vec3};
use fastrod_io::{MarkerRecording, StrainDataset};

#[test]
fn arm_list_and_show() {
    let o = fastrod(&["arm", "list"]);
    assert!(o.status.success());
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(out.contains("br2") && out.contains("octopus"), "{out}");

    let dir = tempfile::tempdir().unwrap();
    for (format, file) in [("toml", "arm.toml"), ("json", "arm.json")] {
        let o = fastrod(&["arm", "show", "octopus", "--format", format]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains("mass"), "derived quantities on stderr");
        // what `show` prints is an arm file fastrod reads back
        let path = dir.path().join(file);
        std::fs::write(&path, &o.stdout).unwrap();
        let back = Arm::load(&path).unwrap();
        assert!(back == Arm::preset("octopus").unwrap());
        let o = fastrod(&["arm", "show", path.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = fastrod(&["arm", "show", "no-such-arm"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("neither a built-in arm"),
        "{}",
        stderr(&o)
    );
}

fn write_dataset(path: &Path) -> Arm {
    let arm = Arm::preset("br2").unwrap();
    let mut ds = StrainDataset::new(arm.clone());
    for t in 0..5 {
        let mut s = arm.rest_strain().clone();
        for k in s.kappa.iter_mut() {
            *k = Vec3::new(0.0, 3.0 * t as f64, -(t as f64));
        }
        ds.push_strain(t as f64 / 30.0, 0, s);
    }
    ds.write_npz(path).unwrap();
    arm
}

#[test]
fn markers_from_a_dataset_exact_and_noisy() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("strains.npz");
    let arm = write_dataset(&ds);
    let exact = dir.path().join("exact.npz");
    let o = fastrod(&[
        "markers",
        "--arm",
        "br2",
        "--dataset",
        ds.to_str().unwrap(),
        "--out",
        exact.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = MarkerRecording::read_npz(&exact).unwrap();
    assert_eq!(rec.len(), 5);
    let truth = rec.truth.as_ref().unwrap();
    let tip = truth[4].posture.tip();
    assert!(
        (rec.frames[4].position[2] - tip).norm() < 1e-15,
        "exact markers without noise"
    );
    rec.check_for(&arm, "exact").unwrap();

    let noisy = dir.path().join("noisy.npz");
    let o = fastrod(&[
        "markers",
        "--dataset",
        ds.to_str().unwrap(),
        "--out",
        noisy.to_str().unwrap(),
        "--noise-position",
        "0.02",
        "--noise-angle",
        "0.02",
        "--seed",
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec2 = MarkerRecording::read_npz(&noisy).unwrap();
    let d = (rec2.frames[4].position[2] - tip).norm();
    assert!(
        d > 1e-5 && d < 0.05,
        "noise of 0.02 L per coordinate, got {d}"
    );

    let o = fastrod(&[
        "markers",
        "--dataset",
        ds.to_str().unwrap(),
        "--out",
        noisy.to_str().unwrap(),
        "--noise-angle",
        "-1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = fastrod(&[
        "markers",
        "--arm",
        "octopus",
        "--dataset",
        ds.to_str().unwrap(),
        "--out",
        noisy.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("another arm"), "{}", stderr(&o));
}

#[test]
fn simulate_writes_a_dataset_and_refuses_bad_settings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds.npz");
    let schedule = dir.path().join("s.csv");
    std::fs::write(
        &schedule,
        "time,bend,twist_cw,twist_ccw\n0,0,0,0\n0.05,20,0,10\n",
    )
    .unwrap();
    let o = fastrod(&[
        "simulate",
        "br2",
        "--schedule",
        schedule.to_str().unwrap(),
        "--duration",
        "0.1",
        "--fps",
        "100",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ds = StrainDataset::read_npz(&out, None).unwrap();
    assert_eq!(ds.len(), 11, "t = 0 and every 10 ms up to 0.1 s");
    assert_eq!(ds.arm.name(), "br2");
    // the bending chamber bends the arm about d2 (κ2 > 0), the CCW chamber twists it (κ3 > 0)
    let k = &ds.frames[10].strain.kappa;
    let mean = |a: usize| k.iter().map(|v| v[a]).sum::<f64>() / k.len() as f64;
    assert!(
        mean(1) > 3.0 && mean(2) > 1.0,
        "mean κ = ({}, {}, {})",
        mean(0),
        mean(1),
        mean(2)
    );

    let o = fastrod(&[
        "simulate",
        "br2",
        "--protocol",
        "br2",
        "--dt=-1",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("dt"), "{}", stderr(&o));
    let unwritable = dir.path().join("no-such-dir").join("ds.npz");
    let o = fastrod(&[
        "simulate",
        "br2",
        "--duration",
        "0.01",
        "--out",
        unwritable.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot write"), "{}", stderr(&o));
}

/// The whole pipeline on a 10-element BR2 arm (the README's main job, scaled down).
#[test]
fn demo_runs_end_to_end_on_a_small_arm() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = fastrod(&[
        "demo",
        "--elements",
        "10",
        "--runs",
        "2",
        "--samples",
        "2000",
        "--epochs",
        "3",
        "--seeds",
        "1",
        "--heldout-duration",
        "0.5",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("centreline error") && stdout.contains("µs per frame"),
        "{stdout}"
    );
    for f in [
        "dataset.npz",
        "basis.npz",
        "training.npz",
        "model.fastrod",
        "heldout_recording.npz",
        "reconstruction.npz",
        "report.txt",
        "loss.png",
        "loss.svg",
        "strains.png",
        "strains.svg",
        "tip.png",
        "tip.svg",
        "error.png",
        "error.svg",
        "view.html",
    ] {
        assert!(out.join(f).exists(), "the demo did not write {f}");
    }
    let rec = fastrod_io::Reconstruction::read_npz(&out.join("reconstruction.npz")).unwrap();
    assert_eq!(rec.arm.elements(), 10);
    assert_eq!(rec.frames.len(), 16, "0.5 s at 30 Hz, t = 0 included");
    assert!(rec.frames.iter().all(|f| f.objective.is_finite()));
    let o = fastrod(&[
        "demo",
        "--samples",
        "10",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("samples"), "{}", stderr(&o));
}
