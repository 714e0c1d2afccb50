//! The training-set sampler: determinism, distributions, noise, the file round trip.

use fastrod_core::{Arm, MarkerFrame, MarkerNoise};
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{
    BasisOptions, Covariance, LearnError, SampleOptions, StrainBasis, TrainingSet, sample,
};

fn basis() -> StrainBasis {
    let arm = Arm::preset("br2").unwrap();
    StrainBasis::fit_dataset(&br2_like(&arm, 12, 20, 4), &BasisOptions::for_arm(&arm)).unwrap()
}

#[test]
fn the_set_does_not_depend_on_the_number_of_threads() {
    let b = basis();
    let opts = SampleOptions {
        count: 1500,
        seed: 3,
        ..SampleOptions::default()
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| sample(&b, &opts).unwrap());
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| sample(&b, &opts).unwrap());
    assert_eq!(one, two);
    let other = sample(&b, &SampleOptions { seed: 4, ..opts }).unwrap();
    assert_ne!(one.coefficients, other.coefficients);
}

fn moments(set: &TrainingSet) -> (Vec<f64>, Vec<f64>) {
    let p = set.basis.parameters();
    let n = set.len() as f64;
    let mut mean = vec![0.0; p];
    for i in 0..set.len() {
        for (m, a) in mean.iter_mut().zip(set.coefficients_of(i)) {
            *m += a / n;
        }
    }
    let mut cov = vec![0.0; p * p];
    for i in 0..set.len() {
        let a = set.coefficients_of(i);
        for j in 0..p {
            for k in 0..p {
                cov[j * p + k] += (a[j] - mean[j]) * (a[k] - mean[k]) / n;
            }
        }
    }
    (mean, cov)
}

#[test]
fn coefficients_follow_the_fitted_gaussian_and_markers_carry_the_noise() {
    let b = basis();
    let p = b.parameters();
    let sd = b.coefficient_std();
    for cov_kind in [Covariance::Diagonal, Covariance::Full] {
        let set = sample(
            &b,
            &SampleOptions {
                count: 20_000,
                covariance: cov_kind,
                ..SampleOptions::default()
            },
        )
        .unwrap();
        let (mean, cov) = moments(&set);
        for j in 0..p {
            assert!(mean[j].abs() < 0.05 * sd[j] + 1e-6, "mean {j}: {}", mean[j]);
            if sd[j] > 1e-9 {
                assert!(
                    (cov[j * p + j].sqrt() / sd[j] - 1.0).abs() < 0.05,
                    "std {j}"
                );
            } else {
                assert!(
                    cov[j * p + j].sqrt() < 1e-6,
                    "a degenerate coefficient stays put"
                );
            }
        }
        // the off-diagonal: zero for Diagonal, the dataset's for Full
        let target = b.coefficient_covariance();
        // the most correlated pair of the dataset's coefficients
        let (mut j, mut k, mut best) = (0, 1, 0.0);
        for a in 0..p {
            for c in 0..p {
                if a != c && sd[a] > 1e-6 && sd[c] > 1e-6 {
                    let r = (target[a * p + c] / (sd[a] * sd[c])).abs();
                    if r > best {
                        (j, k, best) = (a, c, r);
                    }
                }
            }
        }
        let want = if cov_kind == Covariance::Full {
            target[j * p + k]
        } else {
            0.0
        };
        assert!(
            best > 0.3,
            "the dataset has correlated coefficients ({best})"
        );
        assert!(
            (cov[j * p + k] - want).abs() < 0.05 * sd[j] * sd[k],
            "{cov_kind:?}: {} vs {want}",
            cov[j * p + k]
        );
    }
    // the noise: marker positions scatter by σ_p·L around the exact poses
    let set = sample(
        &b,
        &SampleOptions {
            count: 4000,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let arm = b.arm();
    let mut sx = 0.0;
    for i in 0..set.len() {
        let exact = MarkerFrame::exact(arm, &b.strain(set.coefficients_of(i)));
        for m in 0..3 {
            sx += (set.frames[i].position[m] - exact.position[m]).norm_squared();
        }
    }
    let std = (sx / (3.0 * 3.0 * set.len() as f64)).sqrt();
    assert!((std / (0.02 * arm.length()) - 1.0).abs() < 0.03, "{std}");
    let exact = sample(
        &b,
        &SampleOptions {
            count: 10,
            noise: MarkerNoise::NONE,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let f = MarkerFrame::exact(arm, &b.strain(exact.coefficients_of(3)));
    assert!((exact.frames[3].position[2] - f.position[2]).norm() < 1e-12);
}

#[test]
fn training_set_file_round_trips_and_bad_options_are_refused() {
    let b = basis();
    let set = sample(
        &b,
        &SampleOptions {
            count: 300,
            covariance: Covariance::Full,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("training.npz");
    set.write_npz(&path).unwrap();
    let back = TrainingSet::read_npz(&path).unwrap();
    assert_eq!(back.basis, set.basis);
    assert_eq!(back.coefficients, set.coefficients);
    assert_eq!(back.features, set.features);
    assert_eq!(back.covariance, Covariance::Full);
    for (a, c) in back.frames.iter().zip(&set.frames) {
        for m in 0..3 {
            assert!((a.position[m] - c.position[m]).max_abs() < 1e-15);
            assert!((a.lab_from_material[m] - c.lab_from_material[m]).max_abs() < 1e-15);
        }
    }
    // a basis file is not a training set
    let bpath = dir.path().join("basis.npz");
    b.write_npz(&bpath).unwrap();
    let err = TrainingSet::read_npz(&bpath).unwrap_err();
    assert!(err.to_string().contains("not a training set"), "{err}");
    let err = sample(
        &b,
        &SampleOptions {
            count: 0,
            ..SampleOptions::default()
        },
    )
    .unwrap_err();
    assert!(matches!(
        err,
        LearnError::Option {
            option: "SampleOptions::count",
            ..
        }
    ));
    let err = sample(
        &b,
        &SampleOptions {
            noise: MarkerNoise {
                position: f64::NAN,
                angle: 0.0,
            },
            ..SampleOptions::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("finite"), "{err}");
}
