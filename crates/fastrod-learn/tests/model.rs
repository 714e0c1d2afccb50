//! The model file: round trip, refusals, corruption.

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
