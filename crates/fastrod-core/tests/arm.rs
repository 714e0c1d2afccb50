//! The arm description: presets against PyElastica's derived constants, serialisation, and
//! validation messages.

mod common;

use common::Case;
use fastrod_core::{Arm, ArmError, Vec3};

fn assert_rel(what: &str, ours: &[f64], theirs: &[f64], tol: f64) {
    assert_eq!(ours.len(), theirs.len(), "{what}: lengths");
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        let rel = (a - b).abs() / b.abs().max(1e-300);
        assert!(
            rel <= tol,
            "{what}[{i}]: ours {a:e} vs PyElastica {b:e} (rel {rel:e})"
        );
    }
}

fn diag_of(case: &mut Case, key: &str) -> Vec<Vec<f64>> {
    let a = case.array(key);
    let n = a.shape()[2];
    (0..3)
        .map(|i| (0..n).map(|k| a[[i, i, k]]).collect())
        .collect()
}

fn check_against(arm: &Arm, file: &str) {
    let mut case = Case::open(file);
    let shear = diag_of(&mut case, "param_shear_matrix");
    let bend = diag_of(&mut case, "param_bend_matrix");
    let inertia = diag_of(&mut case, "param_mass_second_moment_of_inertia");
    for a in 0..3 {
        let s: Vec<f64> = arm.shear_stiffness().iter().map(|v| v[a]).collect();
        assert_rel(&format!("{file} shear_matrix[{a}]"), &s, &shear[a], 1e-12);
        let b: Vec<f64> = arm.bend_stiffness().iter().map(|v| v[a]).collect();
        assert_rel(&format!("{file} bend_matrix[{a}]"), &b, &bend[a], 1e-12);
        let j: Vec<f64> = arm.mass_second_moment().iter().map(|v| v[a]).collect();
        assert_rel(
            &format!("{file} mass_second_moment[{a}]"),
            &j,
            &inertia[a],
            1e-12,
        );
    }
    for (what, ours) in [
        ("mass", arm.mass()),
        ("volume", arm.volume()),
        ("rest_lengths", arm.rest_lengths()),
        ("rest_voronoi_lengths", arm.rest_voronoi_lengths()),
    ] {
        let theirs = case.array(&format!("param_{what}"));
        assert_rel(
            &format!("{file} {what}"),
            ours,
            theirs.as_slice().unwrap(),
            1e-12,
        );
    }
}

#[test]
fn br2_preset_matches_pyelastica_constants() {
    let arm = Arm::preset("br2").unwrap();
    check_against(&arm, "e1_br2_bend_twist.npz");
    let mut case = Case::open("e1_br2_bend_twist.npz");
    let r = case.scalar("radius_equivalent");
    assert!((arm.element_radius()[0] - r).abs() <= 1e-15 * r);
    // hangs along −z with d1 = +x, d2 = −y
    let r0 = arm.base().lab_from_material;
    assert_eq!(r0.column(0), Vec3::X);
    assert_eq!(r0.column(1), -Vec3::Y);
    assert_eq!(r0.column(2), -Vec3::Z);
    assert!(
        (arm.total_mass() - 0.0151).abs() < 1e-4,
        "BR2 mass {}",
        arm.total_mass()
    );
}

#[test]
fn octopus_preset_matches_pyelastica_constants() {
    let arm = Arm::preset("octopus").unwrap();
    check_against(&arm, "f1_octopus_muscles.npz");
    let mut case = Case::open("f1_octopus_muscles.npz");
    let r = case.array("element_radius");
    assert_rel(
        "element_radius",
        arm.element_radius(),
        r.as_slice().unwrap(),
        1e-15,
    );
    assert!(
        (arm.total_mass() - 0.0352).abs() < 1e-4,
        "octopus mass {}",
        arm.total_mass()
    );
    assert_eq!(arm.marker_count(), 8);
    assert!((arm.marker_arc_lengths()[7] - 0.2).abs() < 1e-15);
}

#[test]
fn presets_round_trip_through_toml_and_json() {
    for name in fastrod_core::arm::PRESETS {
        let arm = Arm::preset(name).unwrap();
        let toml = arm.to_toml_string();
        let back = Arm::from_toml_str(&toml).unwrap_or_else(|e| panic!("{name}: {e}\n{toml}"));
        assert!(back == arm, "{name} changed on its way through TOML");
        let json = arm.to_json_string();
        assert!(
            Arm::from_json_str(&json).unwrap() == arm,
            "{name} changed on its way through JSON"
        );
        assert!(arm.difference(&back).is_none());
    }
}

fn br2_toml() -> String {
    Arm::preset("br2").unwrap().to_toml_string()
}

fn expect_invalid(toml: &str, field: &str) {
    match Arm::from_toml_str(toml) {
        Err(ArmError::Invalid { field: f, problem }) => {
            assert_eq!(f, field, "wrong field named ({problem})");
        }
        other => panic!("expected an error naming `{field}`, got {other:?}"),
    }
}

#[test]
fn bad_descriptions_name_the_field() {
    let base = br2_toml();
    expect_invalid(&base.replace("length = 0.288", "length = -0.288"), "length");
    expect_invalid(
        &base.replace("youngs_modulus = 3000000.0", "youngs_modulus = 0.0"),
        "material.youngs_modulus",
    );
    expect_invalid(&base.replace("elements = 100", "elements = 1"), "elements");
    expect_invalid(
        &base.replace("radius = 0.0048832465541139", "radius = -1.0"),
        "cross_section.radius",
    );
    // markers outside (0, L] or unsorted
    let arm = Arm::preset("br2").unwrap();
    for (bad, idx) in [
        (vec![0.1, 0.05, 0.288], 1),
        (vec![0.1, 0.2, 0.3], 2),
        (vec![0.0, 0.1, 0.2], 0),
    ] {
        match arm.with_markers(bad.clone()) {
            Err(ArmError::Invalid { field, .. }) => {
                assert_eq!(field, format!("markers.arc_lengths[{idx}]"), "{bad:?}")
            }
            other => panic!("{bad:?}: {other:?}"),
        }
    }
    // base directors not orthonormal
    let mut spec = arm.spec().clone();
    spec.base.d1 = Vec3::new(1.0, 0.0, 0.1);
    let err = Arm::from_spec(spec).unwrap_err().to_string();
    assert!(err.contains("base.d1") && err.contains("unit"), "{err}");
    let mut spec = arm.spec().clone();
    spec.base.d1 = Vec3::new(0.0, 0.0, 1.0);
    let err = Arm::from_spec(spec).unwrap_err().to_string();
    assert!(err.contains("orthogonal"), "{err}");
    // unknown fields and unknown components are refused by the parser
    let err = Arm::from_toml_str(&format!("{base}\ncolour = 3\n"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("colour"), "{err}");
    let err = Arm::from_toml_str(&base.replace("\"kappa3\"", "\"kappa4\""))
        .unwrap_err()
        .to_string();
    assert!(err.contains("kappa4"), "{err}");
    // two radii at once
    let mut spec = arm.spec().clone();
    spec.cross_section.element_radius = Some(vec![0.004; 100]);
    let err = Arm::from_spec(spec).unwrap_err().to_string();
    assert!(
        err.contains("cross_section") && err.contains("exactly one"),
        "{err}"
    );
    // a name that is neither a preset nor a file
    let err = Arm::resolve("no-such-arm").unwrap_err().to_string();
    assert!(err.contains("br2") && err.contains("octopus"), "{err}");
}
