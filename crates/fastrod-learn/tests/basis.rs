//! The PCA basis: exactness on known profiles, explained variance, constant components,
//! bad input, the file round trip.

use fastrod_core::{Arm, Strain, StrainComponent};
use fastrod_learn::synthetic::{br2_like, random_modes};
use fastrod_learn::{BasisOptions, ComponentCount, LearnError, StrainBasis};

fn strains(ds: &fastrod_io::StrainDataset) -> Vec<Strain> {
    ds.frames.iter().map(|f| f.strain.clone()).collect()
}

#[test]
fn reconstructs_a_dataset_of_known_basis_functions_exactly() {
    let arm = Arm::preset("octopus").unwrap();
    let ds = random_modes(&arm, 60, 4, fastrod_learn::synthetic::OCTOPUS_SCALE, 7);
    let s = strains(&ds);
    let basis = StrainBasis::fit(&arm, &s, &BasisOptions::for_arm(&arm)).unwrap();
    assert_eq!(basis.parameters(), 24);
    for frame in &s {
        let alpha = basis.project(frame);
        let back = basis.strain(&alpha);
        let err = back.max_abs_diff(frame);
        assert!(err < 1e-9, "reconstruction error {err}");
    }
    for cb in basis.components() {
        let total: f64 = cb.spectrum.iter().sum();
        assert!((total - 1.0).abs() < 1e-12, "{}: {total}", cb.component);
        let kept: f64 = cb.explained().iter().sum();
        assert!(
            kept > 1.0 - 1e-9,
            "{}: 4 modes explain {kept}",
            cb.component
        );
        assert!(cb.explained().windows(2).all(|w| w[0] >= w[1]));
    }
    // fewer functions than modes: not exact, and the variance table says so
    let small = StrainBasis::fit(
        &arm,
        &s,
        &BasisOptions {
            components: ComponentCount::Each(2),
            frame_stride: 1,
            free_strains: None,
        },
    )
    .unwrap();
    let kept: f64 = small.explained_variance()[0].1.iter().sum();
    assert!(kept < 0.999, "{kept}");
    assert!(small.variance_table().contains("kappa1"));
}

#[test]
fn coefficients_are_centred_with_the_eigenvalues_as_variances() {
    let arm = Arm::preset("br2").unwrap();
    let ds = br2_like(&arm, 12, 15, 1);
    let basis = StrainBasis::fit(&arm, &strains(&ds), &BasisOptions::for_arm(&arm)).unwrap();
    let p = basis.parameters();
    assert_eq!(p, 9);
    let cov = basis.coefficient_covariance();
    let mut j = 0;
    for cb in basis.components() {
        // the spectrum is normalised by the grid size: trace of the correlation matrix = G
        let g = cb.std.iter().filter(|s| **s > 0.0).count() as f64;
        for (k, ev) in cb.explained().iter().enumerate() {
            let var = cov[(j + k) * p + j + k];
            assert!((var - ev * g).abs() < 1e-8 * g, "{var} vs {}", ev * g);
        }
        j += cb.functions.len();
    }
    assert!(basis.coefficient_mean().iter().all(|m| m.abs() < 1e-9));
    // uncorrelated within a component (across components they need not be)
    for c in 0..3 {
        for a in 3 * c..3 * c + 3 {
            for b in 3 * c..3 * c + 3 {
                if a != b {
                    assert!(cov[a * p + b].abs() < 1e-8 * (1.0 + cov[a * p + a]));
                }
            }
        }
    }
}

#[test]
fn explained_variance_target_picks_the_count() {
    let arm = Arm::preset("br2").unwrap();
    let ds = random_modes(&arm, 50, 5, [10.0, 10.0, 10.0, 0.0, 0.0, 0.0], 3);
    let basis = StrainBasis::fit(
        &arm,
        &strains(&ds),
        &BasisOptions {
            components: ComponentCount::ExplainedVariance(0.999_999),
            frame_stride: 1,
            free_strains: None,
        },
    )
    .unwrap();
    for cb in basis.components() {
        assert_eq!(cb.functions.len(), 5, "{}", cb.component);
    }
    let bad = StrainBasis::fit(
        &arm,
        &strains(&ds),
        &BasisOptions {
            components: ComponentCount::ExplainedVariance(1.5),
            frame_stride: 1,
            free_strains: None,
        },
    );
    assert!(matches!(bad, Err(LearnError::Option { .. })));
}

#[test]
fn constant_components_are_kept_as_their_mean() {
    // octopus with a fixed stretch ν3 = 1.02 everywhere and nothing else in ν
    let arm = Arm::preset("octopus").unwrap();
    let mut ds = random_modes(&arm, 30, 3, [5.0, 5.0, 2.0, 0.0, 0.0, 0.0], 5);
    for f in &mut ds.frames {
        for nu in &mut f.strain.nu {
            nu.0[2] = 1.02;
        }
    }
    let s = strains(&ds);
    let basis = StrainBasis::fit(&arm, &s, &BasisOptions::for_arm(&arm)).unwrap();
    let nu3 = basis
        .components()
        .iter()
        .find(|c| c.component == StrainComponent::Nu3)
        .unwrap();
    assert!(nu3.is_constant() && nu3.functions.is_empty());
    assert!(nu3.std.iter().all(|v| *v == 0.0));
    assert_eq!(basis.parameters(), 3 * 4, "4 per bend/twist, none for ν");
    let back = basis.strain(&basis.project(&s[4]));
    assert!(back.max_abs_diff(&s[4]) < 1e-9);
    assert!(basis.variance_table().contains("constant"));
}

#[test]
fn too_few_frames_wrong_counts_and_nan_are_refused() {
    let arm = Arm::preset("br2").unwrap();
    let ds = br2_like(&arm, 1, 3, 0);
    let err = StrainBasis::fit(&arm, &strains(&ds), &BasisOptions::for_arm(&arm)).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            LearnError::TooFewFrames {
                frames: 3,
                requested: 3,
                available: 2,
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("3 frames") && msg.contains("fewer components"),
        "{msg}"
    );

    let ds = br2_like(&arm, 3, 5, 0);
    let err = StrainBasis::fit(
        &arm,
        &strains(&ds),
        &BasisOptions {
            components: ComponentCount::PerComponent(vec![2, 2]),
            frame_stride: 1,
            free_strains: None,
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("kappa1, kappa2, kappa3"), "{err}");

    let mut s = strains(&ds);
    s[2].kappa[10].0[1] = f64::NAN;
    let err = StrainBasis::fit(&arm, &s, &BasisOptions::for_arm(&arm)).unwrap_err();
    assert!(
        err.to_string().contains("frame 2") && err.to_string().contains("NaN"),
        "{err}"
    );
}

#[test]
fn basis_file_round_trips() {
    let arm = Arm::preset("octopus").unwrap();
    let ds = random_modes(&arm, 40, 4, fastrod_learn::synthetic::OCTOPUS_SCALE, 9);
    let basis = StrainBasis::fit(&arm, &strains(&ds), &BasisOptions::for_arm(&arm)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("basis.npz");
    basis.write_npz(&path).unwrap();
    let back = StrainBasis::read_npz(&path).unwrap();
    assert_eq!(back, basis);
    // not a basis
    std::fs::write(&path, b"not a zip").unwrap();
    let err = StrainBasis::read_npz(&path).unwrap_err();
    assert!(err.to_string().contains("not a readable .npz"), "{err}");
}
