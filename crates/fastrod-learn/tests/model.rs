//! The model file: round trip, refusals, corruption; the fused reconstruction.

use fastrod_core::{Arm, MarkerFrame, Strain};
use fastrod_learn::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};
use fastrod_learn::{BasisOptions, LearnError, Model, StrainBasis};

fn model(arm: &Arm) -> (Model, Vec<Strain>) {
    let ds = if arm.name() == "br2" {
        br2_like(arm, 10, 10, 2)
    } else {
        random_modes(arm, 40, 4, OCTOPUS_SCALE, 2)
    };
    let s: Vec<Strain> = ds.frames.iter().map(|f| f.strain.clone()).collect();
    let basis = StrainBasis::fit(arm, &s, &BasisOptions::for_arm(arm)).unwrap();
    (Model::new(basis, None, 4).unwrap(), s)
}

#[test]
fn model_file_round_trips_and_runs_the_same() {
    for name in ["br2", "octopus"] {
        let arm = Arm::preset(name).unwrap();
        let (m, s) = model(&arm);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.fastrod");
        m.save(&path).unwrap();
        let back = Model::load(&path).unwrap();
        assert_eq!(back, m);
        let frame = MarkerFrame::exact(&arm, &s[3]);
        let (mut s1, mut s2) = (m.scratch(), back.scratch());
        let mut a = vec![0.0; m.parameters()];
        let mut b = vec![0.0; m.parameters()];
        m.coefficients_into(&frame, &mut s1, &mut a);
        back.coefficients_into(&frame, &mut s2, &mut b);
        assert_eq!(a, b);
        back.reconstruct_into(&frame, &mut s2);
        assert_eq!(s2.coefficients, a);
        assert_eq!(s2.posture.position.len(), 101);
        // the fused strains-and-posture pass (output scaling folded into the basis) is
        // the basis map followed by integrate, to round-off
        let strain = m.basis().map().apply(&a);
        let posture = fastrod_core::integrate(&arm, &strain);
        let ds = s2.strain.max_abs_diff(&strain);
        let dx = s2.posture.max_position_diff(&posture);
        let dr = s2.posture.max_director_diff(&posture);
        assert!(
            ds < 1e-12 && dx < 1e-14 && dr < 1e-13,
            "{name}: {ds:e} {dx:e} {dr:e}"
        );
    }
}

#[test]
fn an_octopus_model_refuses_a_br2_recording_and_says_why() {
    let octopus = Arm::preset("octopus").unwrap();
    let br2 = Arm::preset("br2").unwrap();
    let (m, _) = model(&octopus);
    let err = m
        .check_recording(br2.marker_arc_lengths(), Some(&br2))
        .unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, LearnError::ArmMismatch { .. }));
    assert!(
        msg.contains("octopus") && msg.contains("3 markers") && msg.contains("8"),
        "{msg}"
    );
    // same count, another layout
    let moved: Vec<f64> = octopus
        .marker_arc_lengths()
        .iter()
        .map(|s| s * 0.99)
        .collect();
    let msg = m.check_recording(&moved, None).unwrap_err().to_string();
    assert!(msg.contains("marker 0 at s ="), "{msg}");
    // same layout, another rod
    let other = Arm::preset("octopus")
        .unwrap()
        .with_markers(octopus.marker_arc_lengths().to_vec())
        .unwrap();
    m.check_recording(octopus.marker_arc_lengths(), Some(&other))
        .unwrap();
    let mut spec = octopus.spec().clone();
    spec.material.youngs_modulus *= 2.0;
    let stiffer = Arm::from_spec(spec).unwrap();
    let msg = m
        .check_recording(octopus.marker_arc_lengths(), Some(&stiffer))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("stiffness"), "{msg}");
}

#[test]
fn truncated_corrupted_and_foreign_files_are_refused() {
    let arm = Arm::preset("br2").unwrap();
    let (m, _) = model(&arm);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.fastrod");
    m.save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();

    let cut = dir.path().join("cut.fastrod");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let msg = Model::load(&cut).unwrap_err().to_string();
    assert!(msg.contains("not a complete safetensors file"), "{msg}");

    // flip one byte of the last tensor's data
    let mut bad = bytes.clone();
    let k = bad.len() - 5;
    bad[k] ^= 0x40;
    let corrupt = dir.path().join("corrupt.fastrod");
    std::fs::write(&corrupt, &bad).unwrap();
    let msg = Model::load(&corrupt).unwrap_err().to_string();
    assert!(
        msg.contains("corrupted") && msg.contains("checksum"),
        "{msg}"
    );

    let junk = dir.path().join("junk.fastrod");
    std::fs::write(&junk, b"hello").unwrap();
    assert!(Model::load(&junk).is_err());
    let msg = Model::load(&dir.path().join("missing.fastrod"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("cannot read"), "{msg}");
}

#[test]
fn frames_with_nan_or_another_marker_count_are_refused_before_the_network() {
    let arm = Arm::preset("br2").unwrap();
    let (m, s) = model(&arm);
    let mut frame = MarkerFrame::exact(&arm, &s[2]);
    m.check_frame(&frame).unwrap();
    frame.position[1].0[0] = f64::NAN;
    let msg = m.check_frame(&frame).unwrap_err().to_string();
    assert!(msg.contains("marker 1") && msg.contains("NaN"), "{msg}");
    let octopus = Arm::preset("octopus").unwrap();
    let eight = MarkerFrame::exact(&octopus, octopus.rest_strain());
    let msg = m.check_frame(&eight).unwrap_err().to_string();
    assert!(msg.contains("8 markers") && msg.contains("has 3"), "{msg}");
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

/// An independent reader and forward pass: NumPy parses the safetensors layout by hand
/// (8-byte header length, JSON header, raw little-endian tensors), checks the metadata,
/// and runs `Sequential(Linear, SiLU, Linear, SiLU, Linear)` on the scaled features.
#[test]
fn numpy_reads_the_model_file_and_reproduces_the_forward_pass() {
    if !numpy_available("numpy_reads_the_model_file_and_reproduces_the_forward_pass") {
        return;
    }
    let arm = Arm::preset("octopus").unwrap();
    let (m, s) = model(&arm);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.fastrod");
    m.save(&path).unwrap();
    let frame = MarkerFrame::exact(&arm, &s[5]);
    let mut f = vec![0.0; 72];
    fastrod_learn::features::frame_features_into(arm.base().position, &frame, &mut f);
    let mut alpha = vec![0.0; m.parameters()];
    m.coefficients_into(&frame, &mut m.scratch(), &mut alpha);
    let code = r#"
import json, os, struct, sys
import numpy as np
raw = open(os.environ["MODEL"], "rb").read()
n = struct.unpack("<Q", raw[:8])[0]
header = json.loads(raw[8:8 + n])
meta = header.pop("__metadata__")
assert meta["format"] == "fastrod-model" and meta["format_version"] == "1"
info = json.loads(meta["fastrod"])
assert info["features"]["order"] == "marker-major: x−x_base, d1, d3"
assert info["arm"]["name"] == "octopus"
data = raw[8 + n:]
def t(name):
    h = header[name]
    a, b = h["data_offsets"]
    dt = {"F32": "<f4", "F64": "<f8"}[h["dtype"]]
    return np.frombuffer(data[a:b], dtype=dt).reshape(h["shape"])
f = np.array(json.loads(os.environ["FEATURES"]))
u = ((f - t("input_mean")) / t("input_std")).astype(np.float32)
for l in (0, 2, 4):
    u = t(f"network.{l}.weight") @ u + t(f"network.{l}.bias")
    if l != 4:
        u = u / (1 + np.exp(-u))
alpha = t("output_mean") + t("output_std") * u.astype(np.float64)
want = np.array(json.loads(os.environ["ALPHA"]))
err = np.max(np.abs(alpha - want) / (1 + np.abs(want) + t("output_std")))
assert err < 1e-5, err
cols = t("basis.columns_kappa")
assert cols.shape == (24, 3, 99), cols.shape
"#;
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(code)
        .env("MODEL", &path)
        .env("FEATURES", serde_json::to_string(&f).unwrap())
        .env("ALPHA", serde_json::to_string(&alpha).unwrap())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "NumPy disagrees: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}
