//! Bad measurements and maps are refused with a message that names what is wrong.

use fastrod_core::{
    Arm, FrameError, LinearMapError, LinearStrainMap, MarkerFrame, Mat3, Strain, StrainComponent,
    Vec3, so3,
};

fn br2_frame() -> (Arm, MarkerFrame) {
    let arm = Arm::preset("br2").unwrap();
    let f = MarkerFrame::exact(&arm, arm.rest_strain());
    (arm, f)
}

#[test]
fn nan_and_infinite_markers_are_refused() {
    let (arm, mut f) = br2_frame();
    f.position[1] = Vec3::new(0.0, f64::NAN, 0.0);
    let err = f.check_for(&arm).unwrap_err();
    assert_eq!(
        err,
        FrameError::NonFinite {
            marker: 1,
            field: "position"
        }
    );
    assert!(
        err.to_string().contains("marker 1") && err.to_string().contains("invalid"),
        "{err}"
    );
    let (arm, mut f) = br2_frame();
    f.lab_from_material[2].0[0][0] = f64::INFINITY;
    assert_eq!(
        f.check_for(&arm).unwrap_err(),
        FrameError::NonFinite {
            marker: 2,
            field: "director"
        }
    );
}

#[test]
fn non_orthonormal_directors_are_refused() {
    let (arm, mut f) = br2_frame();
    f.lab_from_material[0].0[1][1] *= 1.0 + 1e-5;
    match f.check_for(&arm).unwrap_err() {
        FrameError::NotOrthonormal { marker: 0, error } => assert!(error > 1e-6),
        other => panic!("{other:?}"),
    }
    // a reflection is orthogonal but not a rotation
    let (arm, mut f) = br2_frame();
    let r = f.lab_from_material[1];
    f.lab_from_material[1] = Mat3::from_columns(r.column(0), -r.column(1), r.column(2));
    assert!(matches!(
        f.check_for(&arm),
        Err(FrameError::NotOrthonormal { marker: 1, .. })
    ));
    // within tolerance is fine
    let (arm, mut f) = br2_frame();
    f.lab_from_material[0] = f.lab_from_material[0] * so3::exp(Vec3::new(1e-3, 0.0, 0.0));
    f.lab_from_material[0].0[0][2] += 1e-8;
    f.check_for(&arm).unwrap();
}

#[test]
fn wrong_marker_counts_are_refused() {
    let (_, f) = br2_frame();
    let octopus = Arm::preset("octopus").unwrap();
    let err = f.check_for(&octopus).unwrap_err();
    assert!(matches!(
        err,
        FrameError::MarkerCount {
            expected: 8,
            got: 3,
            ..
        }
    ));
    assert!(err.to_string().contains("octopus"), "{err}");
    let err =
        MarkerFrame::new(vec![Vec3::ZERO; 3], vec![Mat3::IDENTITY; 2], vec![true; 3]).unwrap_err();
    assert!(matches!(
        err,
        FrameError::Length {
            field: "director",
            expected: 3,
            got: 2
        }
    ));
}

#[test]
fn bad_linear_maps_are_refused() {
    let err = LinearStrainMap::from_component_profiles(
        Strain::straight(10),
        &[(StrainComponent::Kappa1, vec![0.0; 10])],
    )
    .unwrap_err();
    assert!(matches!(
        err,
        LinearMapError::ProfileLength {
            column: 0,
            expected: 9,
            got: 10,
            ..
        }
    ));
    let err = LinearStrainMap::from_component_profiles(
        Strain::straight(10),
        &[(StrainComponent::Nu2, vec![f64::NAN; 10])],
    )
    .unwrap_err();
    assert!(err.to_string().contains("NaN"), "{err}");
    let err = LinearStrainMap::new(Strain::straight(10), &[Strain::straight(11)]).unwrap_err();
    assert!(matches!(
        err,
        LinearMapError::Grid {
            expected: 10,
            got: 11,
            ..
        }
    ));
}
