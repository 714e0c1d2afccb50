//! The file schemas: round trips, files written by NumPy, PyElastica imports, and bad files.

use std::path::{Path, PathBuf};

use fastrod_core::{Arm, MarkerFrame, Strain, Vec3, integrate, so3};
use fastrod_io::{
    GroundTruth, IoError, MarkerRecording, ReconstructedFrame, Reconstruction, StrainDataset,
};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

fn bent(arm: &Arm, k: f64) -> Strain {
    let mut s = arm.rest_strain().clone();
    for (i, v) in s.kappa.iter_mut().enumerate() {
        *v = Vec3::new(k, -0.5 * k, 0.2 * k * (i as f64 / 10.0).sin());
    }
    s
}

#[test]
fn dataset_round_trips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let arm = Arm::preset("octopus").unwrap();
    let mut ds = StrainDataset::new(arm.clone());
    for t in 0..4 {
        ds.push_strain(t as f64 * 0.1, t / 2, bent(&arm, t as f64));
    }
    let path = dir.path().join("d.npz");
    ds.write_npz(&path).unwrap();
    let back = StrainDataset::read_npz(&path, None).unwrap();
    assert!(back == ds, "dataset changed on its way through the file");
    // compressed, and with the arm given separately
    ds.write_npz_with(&path, true).unwrap();
    let back = StrainDataset::read_npz(&path, Some(&arm)).unwrap();
    assert!(back == ds);
    assert_eq!(back.runs(), vec![0, 1]);
    // same bytes for the same dataset
    let a = dir.path().join("a.npz");
    let b = dir.path().join("b.npz");
    ds.write_npz(&a).unwrap();
    ds.write_npz(&b).unwrap();
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

#[test]
fn a_dataset_for_another_arm_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let arm = Arm::preset("br2").unwrap();
    let mut ds = StrainDataset::new(arm.clone());
    ds.push_strain(0.0, 0, arm.rest_strain().clone());
    let path = dir.path().join("d.npz");
    ds.write_npz(&path).unwrap();
    let octopus = Arm::preset("octopus").unwrap();
    let err = StrainDataset::read_npz(&path, Some(&octopus)).unwrap_err();
    assert!(matches!(err, IoError::ArmMismatch { .. }), "{err}");
    assert!(err.to_string().contains("br2"), "{err}");
}

#[test]
fn numpy_written_strain_only_dataset_is_read_with_an_arm() {
    let path = data("numpy_strains_only.npz");
    // without an arm the reader cannot know the rod
    let err = StrainDataset::read_npz(&path, None).unwrap_err();
    assert!(
        err.to_string().contains("`StrainDataset::read_npz(arm)`"),
        "{err}"
    );
    let arm = Arm::preset("br2").unwrap();
    let ds = StrainDataset::read_npz(&path, Some(&arm)).unwrap();
    assert_eq!(ds.len(), 5);
    assert_eq!(ds.runs(), vec![0, 1]);
    // postures are integrated from the (f32) strains
    let p = integrate(&arm, &ds.frames[3].strain);
    assert_eq!(p, ds.frames[3].posture);
    assert!((ds.frames[4].time - 1.5).abs() < 1e-3);
}

#[test]
fn pyelastica_callback_files_are_imported_with_exact_strains() {
    let arm = Arm::preset("br2").unwrap();
    let ds =
        StrainDataset::import_pyelastica(&data("pyelastica_callback_br2.npz"), &arm, 7).unwrap();
    assert_eq!(ds.len(), 5);
    assert!(ds.frames.iter().all(|f| f.run == 7));
    for f in &ds.frames {
        let p = integrate(&arm, &f.strain);
        assert!(p.max_position_diff(&f.posture) < 1e-12);
    }
    // bend and twist of the 30 psi / 25 psi state (docs/models.md §1.2: κ ≈ (−0.04, 16.9, −14.2) at 1.5 s)
    let last = &ds.frames[4].strain;
    let mean: f64 = last.kappa.iter().map(|k| k[1]).sum::<f64>() / last.kappa.len() as f64;
    assert!((mean - 16.9).abs() < 0.2, "mean κ2 {mean}");
}

fn recording(arm: &Arm, frames: usize) -> MarkerRecording {
    let mut rec = MarkerRecording {
        arm: Some(arm.clone()),
        time: Vec::new(),
        marker_s: arm.marker_arc_lengths().to_vec(),
        frames: Vec::new(),
        truth: Some(Vec::new()),
        input: Default::default(),
    };
    for t in 0..frames {
        let s = bent(arm, t as f64 * 2.0);
        let mut f = MarkerFrame::exact(arm, &s);
        f.lab_from_material[0] = f.lab_from_material[0] * so3::exp(Vec3::new(0.01, 0.0, 0.0));
        if t == 1 {
            f.valid[1] = false;
            f.position[1] = Vec3::new(f64::NAN, f64::NAN, f64::NAN);
        }
        rec.time.push(t as f64 / 30.0);
        rec.frames.push(f);
        rec.truth.as_mut().unwrap().push(GroundTruth {
            posture: integrate(arm, &s),
            strain: s,
        });
    }
    rec
}

#[test]
fn recording_round_trips_with_masks_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let arm = Arm::preset("br2").unwrap();
    let rec = recording(&arm, 3);
    let path = dir.path().join("r.npz");
    rec.write_npz(&path).unwrap();
    let back = MarkerRecording::read_npz(&path).unwrap();
    assert_eq!(back.time, rec.time);
    assert_eq!(back.truth, rec.truth);
    assert_eq!(back.frames[1].valid, vec![true, false, true]);
    assert!(back.frames[1].position[1][0].is_nan());
    assert_eq!(back.frames[2], rec.frames[2]);
    back.check_for(&arm, "r.npz").unwrap();
    let octopus = Arm::preset("octopus").unwrap();
    let err = back.check_for(&octopus, "r.npz").unwrap_err().to_string();
    assert!(err.contains("3 markers") && err.contains("8"), "{err}");
    let moved = arm.with_markers(vec![0.1, 0.2, 0.288]).unwrap();
    let err = back.check_for(&moved, "r.npz").unwrap_err().to_string();
    assert!(err.contains("marker 0"), "{err}");
}

#[test]
fn reconstruction_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let arm = Arm::preset("br2").unwrap();
    let s = bent(&arm, 3.0);
    let frame = ReconstructedFrame {
        beyond_prior: false,
        smoothed: false,
        posture: integrate(&arm, &s),
        strain: s,
        coefficients: vec![0.1, -0.2, 0.3],
        objective: 2.5,
        error: 1e-5,
        normalized_loss: 2.5 / (1e4 * 3.0),
        latency_s: 2e-6,
        iterations: 2,
        converged: true,
        rejected: vec![false, true, false],
        flagged: false,
    };
    let served = ReconstructedFrame {
        beyond_prior: true,
        smoothed: true,
        ..frame.clone()
    };
    let rec = Reconstruction {
        arm: arm.clone(),
        time: vec![0.0, 0.1],
        frames: vec![frame.clone(), served],
        solver: "nn+lm".into(),
    };
    let path = dir.path().join("x.npz");
    rec.write_npz(&path).unwrap();
    let back = Reconstruction::read_npz(&path).unwrap();
    assert!(back == rec);

    // a per-frame flag array of another length (a corrupt or hand-made file) is refused,
    // naming the array, instead of a panic
    let short = dir.path().join("short.npz");
    Reconstruction {
        time: vec![0.0],
        frames: vec![frame],
        ..rec.clone()
    }
    .write_npz(&short)
    .unwrap();
    for name in [
        "smoothed",
        "beyond_prior",
        "flagged",
        "converged",
        "iterations",
    ] {
        let bad = dir.path().join(format!("bad_{name}.npz"));
        splice_member(&path, &short, &format!("{name}.npy"), &bad);
        let err = Reconstruction::read_npz(&bad).unwrap_err().to_string();
        assert!(err.contains(name) && err.contains("(T)"), "{name}: {err}");
    }
}

/// `to`: the members of `from`, with `member` taken from `donor` instead.
fn splice_member(from: &Path, donor: &Path, member: &str, to: &Path) {
    use std::io::{Read, Write};
    let read = |p: &Path, name: &str| {
        let mut z = zip::ZipArchive::new(std::fs::File::open(p).unwrap()).unwrap();
        let mut bytes = Vec::new();
        z.by_name(name).unwrap().read_to_end(&mut bytes).unwrap();
        bytes
    };
    let names: Vec<String> = zip::ZipArchive::new(std::fs::File::open(from).unwrap())
        .unwrap()
        .file_names()
        .map(str::to_string)
        .collect();
    let mut w = zip::ZipWriter::new(std::fs::File::create(to).unwrap());
    for name in names {
        let bytes = read(if name == member { donor } else { from }, &name);
        w.start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        w.write_all(&bytes).unwrap();
    }
    w.finish().unwrap();
}

/// Whether `python3` can import NumPy, for the optional cross-checks. Without it they are
/// skipped with a message (no Python traceback), unless `FASTROD_REQUIRE_NUMPY` is set
/// (as `.ci/run` does), which makes a missing NumPy a failure.
fn numpy_available(test: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import numpy"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("FASTROD_REQUIRE_NUMPY").is_none(),
            "{test}: FASTROD_REQUIRE_NUMPY is set but `python3 -c 'import numpy'` fails"
        );
        // straight to stderr, past the test harness's capture, so the skip is seen
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED {test}: python3 with NumPy is not available (`python3 -m pip install numpy` runs it)"
        );
    }
    ok
}

fn write_npz_with_python(path: &std::path::Path, code: &str) -> bool {
    let status = std::process::Command::new("python3")
        .arg("-c")
        .arg(format!("import numpy as np\n{code}"))
        .env("OUT", path)
        .status();
    matches!(status, Ok(s) if s.success())
}

/// The message of reading `rec` back after writing it to `path` (which must fail).
fn read_error(rec: &MarkerRecording, path: &std::path::Path) -> String {
    rec.write_npz(path).unwrap();
    MarkerRecording::read_npz(path).unwrap_err().to_string()
}

#[test]
fn bad_recordings_name_the_array_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    let arm = Arm::preset("br2").unwrap();
    let rec = recording(&arm, 3);
    let path = dir.path().join("r.npz");

    // NaN in a valid marker
    let mut bad = rec.clone();
    bad.frames[2].position[0] = Vec3::new(0.0, f64::NAN, 0.0);
    let err = read_error(&bad, &path);
    assert!(
        err.contains("frame 2") && err.contains("marker 0") && err.contains("NaN"),
        "{err}"
    );

    // directors that are not a rotation
    let mut bad = rec.clone();
    bad.frames[0].lab_from_material[2].0[0][0] += 1e-3;
    let err = read_error(&bad, &path);
    assert!(
        err.contains("frame 0") && err.contains("marker 2") && err.contains("orthonormal"),
        "{err}"
    );

    // unsorted marker arc lengths
    let mut bad = rec.clone();
    bad.marker_s = vec![0.2, 0.1, 0.288];
    let err = read_error(&bad, &path);
    assert!(err.contains("marker_s[1]"), "{err}");

    // a truncated file
    rec.write_npz(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = MarkerRecording::read_npz(&path).unwrap_err();
    assert!(matches!(err, IoError::NotNpz { .. }), "{err}");

    // not a file at all
    let err = MarkerRecording::read_npz(&dir.path().join("missing.npz")).unwrap_err();
    assert!(matches!(err, IoError::Io { .. }), "{err}");
}

#[test]
fn wrong_shapes_and_missing_arrays_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.npz");
    let arm = Arm::preset("br2").unwrap();
    // written by hand with the crate's own writer: kappa with the wrong grid
    let mut out = fastrod_io::npz::NpzOut::create(&path, false).unwrap();
    out.f64("time", &[2], vec![0.0, 1.0]).unwrap();
    out.f64("kappa", &[2, 3, 100], vec![0.0; 600]).unwrap();
    out.f64("nu", &[2, 3, 100], vec![0.0; 600]).unwrap();
    out.finish().unwrap();
    let err = StrainDataset::read_npz(&path, Some(&arm))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`kappa`") && err.contains("(T, 3, n−1)") && err.contains("99"),
        "{err}"
    );

    let mut out = fastrod_io::npz::NpzOut::create(&path, false).unwrap();
    out.f64("time", &[2], vec![0.0, 1.0]).unwrap();
    out.f64("kappa", &[2, 3, 99], vec![0.0; 594]).unwrap();
    out.finish().unwrap();
    let err = StrainDataset::read_npz(&path, Some(&arm)).unwrap_err();
    assert!(
        matches!(&err, IoError::MissingArray { array, .. } if array == "nu"),
        "{err}"
    );

    let mut out = fastrod_io::npz::NpzOut::create(&path, false).unwrap();
    out.f64("time", &[1], vec![0.0]).unwrap();
    out.f64("kappa", &[1, 3, 99], vec![f64::NAN; 297]).unwrap();
    out.f64("nu", &[1, 3, 100], vec![0.0; 300]).unwrap();
    out.finish().unwrap();
    let err = StrainDataset::read_npz(&path, Some(&arm))
        .unwrap_err()
        .to_string();
    assert!(err.contains("NaN") && err.contains("kappa"), "{err}");
}

/// Optional cross-check with NumPy: the files fastrod writes open in Python with the
/// documented names, shapes and the embedded arm.
#[test]
fn numpy_reads_what_fastrod_writes() {
    let dir = tempfile::tempdir().unwrap();
    let arm = Arm::preset("br2").unwrap();
    let mut ds = StrainDataset::new(arm.clone());
    ds.push_strain(0.0, 3, bent(&arm, 4.0));
    let path = dir.path().join("d.npz");
    ds.write_npz(&path).unwrap();
    let check = "import os, json\nd = np.load(os.environ['OUT'])\nassert d['position'].shape == (1, 3, 101)\nassert d['director'].shape == (1, 3, 3, 100)\nassert d['run'][0] == 3\nassert json.loads(str(d['arm']))['name'] == 'br2'\nassert abs(d['position'][0, 2, -1]) > 0.1\n";
    if !numpy_available("numpy_reads_what_fastrod_writes") {
        return;
    }
    assert!(
        write_npz_with_python(&path, check),
        "NumPy could not read the dataset as documented"
    );
}
