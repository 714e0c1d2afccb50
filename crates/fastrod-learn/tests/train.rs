//! Training on the objective: the noise floor criterion on BR2 and octopus, seeds, the
//! summary in the model file, progress events, bad options.

use fastrod_core::Arm;
use fastrod_learn::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};
use fastrod_learn::{
    BasisOptions, LearnError, Model, ProgressEvent, SampleOptions, Stage, StrainBasis,
    TrainOptions, sample, train, train_with_progress,
};

fn br2_set(count: usize) -> fastrod_learn::TrainingSet {
    let arm = Arm::preset("br2").unwrap();
    let ds = br2_like(&arm, 24, 46, 1);
    let basis = StrainBasis::fit_dataset(
        &ds,
        &BasisOptions {
            frame_stride: 2,
            ..BasisOptions::for_arm(&arm)
        },
    )
    .unwrap();
    sample(
        &basis,
        &SampleOptions {
            count,
            seed: 1,
            ..SampleOptions::default()
        },
    )
    .unwrap()
}

/// The criterion: validation J within 10 % of J at the true coefficients of the
/// noisy samples. A reduced budget (20 000 samples, 40 epochs, lr 3e-3) to fit CI.
#[test]
fn br2_training_reaches_the_noise_floor() {
    let set = br2_set(20_000);
    let out = train(
        &set,
        &TrainOptions {
            epochs: 40,
            learning_rate: 3e-3,
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let h = out.history();
    let ratio = h.best_validation_loss() / out.noise_floor;
    eprintln!(
        "br2: validation {:.4e}, floor {:.4e}, ratio {ratio:.4} at epoch {}",
        h.best_validation_loss(),
        out.noise_floor,
        h.best_epoch
    );
    assert!(h.validation_loss[0] > 10.0 * h.best_validation_loss());
    assert!(ratio < 1.10, "validation J is {ratio:.3}× the noise floor");
    assert_eq!(h.train_loss.len(), 40 * 16_000usize.div_ceil(128));
    assert_eq!(h.validation_loss.len(), 41);
    let t = out.model.training();
    assert_eq!(
        (t.best_epoch, t.train_samples, t.validation_samples),
        (h.best_epoch, 16_000, 4_000)
    );
    assert!((t.noise_floor - out.noise_floor).abs() < 1e-15);
}

#[test]
fn octopus_training_reaches_the_noise_floor() {
    let arm = Arm::preset("octopus").unwrap();
    let ds = random_modes(&arm, 400, 4, OCTOPUS_SCALE, 1);
    let basis = StrainBasis::fit_dataset(&ds, &BasisOptions::for_arm(&arm)).unwrap();
    let set = sample(
        &basis,
        &SampleOptions {
            count: 20_000,
            seed: 2,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let out = train(
        &set,
        &TrainOptions {
            epochs: 30,
            learning_rate: 3e-3,
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let h = out.history();
    let ratio = h.best_validation_loss() / out.noise_floor;
    eprintln!("octopus: ratio {ratio:.4} at epoch {}", h.best_epoch);
    assert!(ratio < 1.10, "validation J is {ratio:.3}× the noise floor");
}

#[test]
fn several_seeds_keep_the_best_and_the_model_records_it() {
    let set = br2_set(1_500);
    // progress as events: the steps of all networks, each network's epochs
    let events = std::sync::Mutex::new(Vec::new());
    let record = |e: ProgressEvent| events.lock().unwrap().push(e);
    let out = train_with_progress(
        &set,
        &TrainOptions {
            epochs: 3,
            seeds: 3,
            seed: 10,
            ..TrainOptions::default()
        },
        Some(&record),
    )
    .unwrap();
    let events = events.into_inner().unwrap();
    let steps_per_epoch = out.history().steps_per_epoch as u64;
    assert_eq!(
        events[0],
        ProgressEvent::Start {
            stage: Stage::Training,
            total: 3 * 3 * steps_per_epoch
        }
    );
    let advanced: u64 = events
        .iter()
        .map(|e| match e {
            ProgressEvent::Advance(n) => *n,
            _ => 0,
        })
        .sum();
    assert_eq!(advanced, 3 * 3 * steps_per_epoch);
    let epochs = events
        .iter()
        .filter(|e| matches!(e, ProgressEvent::Epoch { .. }))
        .count();
    assert_eq!(epochs, 9);
    assert_eq!(events.last(), Some(&ProgressEvent::Finish));
    assert_eq!(out.runs.len(), 3);
    let best = out
        .runs
        .iter()
        .map(|h| h.best_validation_loss())
        .fold(f64::INFINITY, f64::min);
    assert_eq!(out.history().best_validation_loss(), best);
    assert_eq!(out.model.training().seed, out.history().seed);
    assert!(out.runs.iter().map(|h| h.seed).eq(10..13));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.fastrod");
    out.model.save(&path).unwrap();
    let back = Model::load(&path).unwrap();
    assert_eq!(back.training(), out.model.training());
    // the same seed trains the same network
    let again = train(
        &set,
        &TrainOptions {
            epochs: 3,
            seeds: 1,
            seed: out.history().seed,
            ..TrainOptions::default()
        },
    )
    .unwrap();
    assert_eq!(
        again.history().validation_loss[0],
        out.history().validation_loss[0]
    );
}

#[test]
fn bad_training_options_are_refused() {
    let set = br2_set(50);
    for (opts, option) in [
        (
            TrainOptions {
                epochs: 0,
                ..TrainOptions::default()
            },
            "TrainOptions::epochs",
        ),
        (
            TrainOptions {
                batch_size: 0,
                ..TrainOptions::default()
            },
            "TrainOptions::batch_size",
        ),
        (
            TrainOptions {
                learning_rate: -1.0,
                ..TrainOptions::default()
            },
            "TrainOptions::learning_rate",
        ),
        (
            TrainOptions {
                validation_fraction: 1.0,
                ..TrainOptions::default()
            },
            "TrainOptions::validation_fraction",
        ),
        (
            TrainOptions {
                seeds: 0,
                ..TrainOptions::default()
            },
            "TrainOptions::seeds",
        ),
        (
            TrainOptions {
                hidden: Some(vec![8, 0]),
                ..TrainOptions::default()
            },
            "TrainOptions::hidden",
        ),
    ] {
        let err = train(&set, &opts).unwrap_err();
        assert!(matches!(err, LearnError::Option { .. }), "{err}");
        assert!(err.to_string().contains(option), "{err}");
    }
    let err = train(
        &set,
        &TrainOptions {
            learning_rate: 1e6,
            epochs: 2,
            ..TrainOptions::default()
        },
    );
    if let Err(e) = err {
        assert!(e.to_string().contains("diverged"), "{e}");
    }
}
