//! Criterion benchmark `solve`: time per frame of `nn`, `nn+lm` (the one-frame
//! `Reconstructor`, what a user calls), `nn+map` and `nn+map` with the temporal filter, `lm` (warm; the solver alone and through the
//! reconstructor), `lm-full` (warm), FB (cold and warm) and the time of 100 FB iterations,
//! for both presets, with small models trained here on `fastrod-learn`'s synthetic families
//! (BR2: 3 markers, p = 9, and the default model's p = 13; octopus: 8 markers, p = 24) and held-out noisy frames. One
//! thread.

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use common::{HELD_OUT_NOISE, small_model};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use fastrod_core::Arm;
use fastrod_io::{MarkerRecording, StrainDataset};
use fastrod_learn::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};
use fastrod_learn::{BasisOptions, ComponentCount, Model, StrainBasis};
use fastrod_solve::{
    Basis, BasisLm, CoefficientPrior, FbOptions, FilterOptions, ForwardBackward, FullLm, Inputs,
    LmOptions, ProcessNoise, Reconstructor, ReconstructorOptions, SolverKind, Temporal,
};

// the fixtures of the integration tests (the model trained as theirs are)
#[path = "../tests/common/mod.rs"]
mod common;

struct Case {
    name: String,
    model: Model,
    basis: Basis,
    recording: MarkerRecording,
}

fn case(
    name: &str,
    data: StrainDataset,
    held: StrainDataset,
    count: usize,
    epochs: usize,
    options: fn(&Arm) -> BasisOptions,
) -> Case {
    let arm = data.arm.clone();
    let basis = StrainBasis::fit_dataset(&data, &options(&arm)).unwrap();
    let model = small_model(&basis, count, epochs);
    let recording = MarkerRecording::from_dataset(&held, &HELD_OUT_NOISE, 7);
    Case {
        name: format!("{name}_p{}", basis.parameters()),
        basis: Basis::new(&arm, basis.map()).unwrap(),
        model,
        recording,
    }
}

fn cases() -> Vec<Case> {
    let br2 = Arm::preset("br2").unwrap();
    let octopus = Arm::preset("octopus").unwrap();
    vec![
        case(
            "br2",
            br2_like(&br2, 24, 46, 1),
            br2_like(&br2, 2, 30, 99),
            4000,
            10,
            BasisOptions::for_arm,
        ),
        // the default model's layout (`fastrod reduce`'s recommended basis, the stretch ν3
        // too, with the sizes the BR2 protocol's dataset asks for: κ 5/4/3, ν3 1; the demo's
        // model has p = 13, the name gives the p this synthetic family yields)
        case(
            "br2_default",
            br2_like(&br2, 24, 46, 1),
            br2_like(&br2, 2, 30, 99),
            4000,
            10,
            |arm| BasisOptions {
                components: ComponentCount::PerComponent(vec![5, 4, 3, 1]),
                ..BasisOptions::recommended(arm)
            },
        ),
        case(
            "octopus",
            random_modes(&octopus, 400, 4, OCTOPUS_SCALE, 1),
            // a slow sequence for the warm solvers: consecutive frames of one smooth motion
            slow_modes(&octopus, 60, 98),
            8000,
            15,
            BasisOptions::for_arm,
        ),
    ]
}

/// A slow motion through two random shapes of the octopus family.
fn slow_modes(arm: &Arm, frames: usize, seed: u64) -> StrainDataset {
    let keys = random_modes(arm, 2, 4, OCTOPUS_SCALE, seed);
    let mut ds = StrainDataset::new(arm.clone());
    for t in 0..frames {
        let a = t as f64 / (frames - 1) as f64;
        let mut s = keys.frames[0].strain.clone();
        for (v, w) in s.kappa.iter_mut().zip(&keys.frames[1].strain.kappa) {
            *v = *v * (1.0 - a) + *w * a;
        }
        for (v, w) in s.nu.iter_mut().zip(&keys.frames[1].strain.nu) {
            *v = *v * (1.0 - a) + *w * a;
        }
        ds.push_strain(t as f64 / 100.0, 0, s);
    }
    ds
}

fn bench(c: &mut Criterion) {
    for case in cases() {
        let arm = case.basis.arm().clone();
        let frames = &case.recording.frames;
        let p = case.basis.parameters();
        let tag = &case.name;

        let inputs = Inputs {
            arm: arm.clone(),
            basis: Some(case.basis.clone()),
            guess: Some(Arc::new(case.model.clone())),
        };
        let reconstructor =
            |solver| Reconstructor::new(inputs.clone(), ReconstructorOptions::new(solver)).unwrap();
        let mut k = 0;
        for solver in [SolverKind::Nn, SolverKind::NnLm] {
            let mut r = reconstructor(solver);
            c.bench_function(&format!("{solver}/{tag}"), |b| {
                b.iter(|| {
                    k = (k + 1) % frames.len();
                    r.reconstruct(black_box(&frames[k])).unwrap().terms.value
                })
            });
        }
        // the MAP refinement (nn+map) and the temporal filter on it, with the model's
        // statistics (its training noise and coefficient prior, the basis' process noise):
        // the filter's cost per frame over nn+lm is filter − nn+lm; criterion times each
        // alone, seconds apart, so on a machine whose speed drifts the paired measurement of
        // `fastrod bench reconstruct` (the solvers in turns frame by frame) is the sharper one
        let mut map_options = ReconstructorOptions::new(SolverKind::NnMap)
            .with_noise(Some(case.model.noise()))
            .with_prior(case.model.prior().map(|prior| {
                Arc::new(
                    CoefficientPrior::new(prior.mean.clone(), prior.covariance.clone()).unwrap(),
                )
            }));
        if let Some(t) = case.model.basis().temporal() {
            map_options = map_options.with_filter(FilterOptions {
                process: Some(Arc::new(
                    ProcessNoise::new(
                        t.random_walk.clone(),
                        t.acceleration.clone(),
                        t.frame_interval,
                    )
                    .unwrap(),
                )),
                ..FilterOptions::default()
            });
        }
        let mut map = Reconstructor::new(inputs.clone(), map_options.clone()).unwrap();
        c.bench_function(&format!("nn+map/{tag}"), |b| {
            b.iter(|| {
                k = (k + 1) % frames.len();
                map.reconstruct(black_box(&frames[k])).unwrap().terms.value
            })
        });
        if map_options.filter.process.is_some() {
            let mut filter =
                Reconstructor::new(inputs.clone(), map_options.with_temporal(Temporal::Filter))
                    .unwrap();
            let times = &case.recording.time;
            // frames in order, the clock running on over the wrap-around
            let span = times[times.len() - 1] - times[0] + (times[1] - times[0]);
            let mut laps = 0.0;
            c.bench_function(&format!("nn+map_filter/{tag}"), |b| {
                b.iter(|| {
                    k = (k + 1) % frames.len();
                    if k == 0 {
                        laps += span;
                    }
                    filter
                        .reconstruct_at(black_box(&frames[k]), times[k] + laps)
                        .unwrap()
                        .terms
                        .value
                })
            });
        } else {
            eprintln!("{tag}: the basis has no temporal statistics (one run); no filter bench");
        }
        let mut through = reconstructor(SolverKind::Lm);
        c.bench_function(&format!("reconstructor_lm_warm/{tag}"), |b| {
            b.iter(|| {
                k = (k + 1) % frames.len();
                through
                    .reconstruct(black_box(&frames[k]))
                    .unwrap()
                    .terms
                    .value
            })
        });

        // warm solvers walk the recording in order (a jump back at its end)
        let mut lm = BasisLm::new(&case.basis, LmOptions::default()).unwrap();
        let mut warm = vec![0.0; p];
        c.bench_function(&format!("lm_warm/{tag}"), |b| {
            b.iter(|| {
                k = (k + 1) % frames.len();
                lm.solve(black_box(&frames[k]), &mut warm)
                    .unwrap()
                    .terms
                    .value
            })
        });

        let mut full = FullLm::new(&arm, LmOptions::default()).unwrap();
        let mut strain = arm.rest_strain().clone();
        full.solve(&frames[0], &mut strain).unwrap();
        c.bench_function(&format!("lm_full_warm/{tag}"), |b| {
            b.iter(|| {
                k = (k + 1) % frames.len();
                full.solve(black_box(&frames[k]), &mut strain)
                    .unwrap()
                    .terms
                    .value
            })
        });

        let mut fb100 = ForwardBackward::new(
            &arm,
            FbOptions {
                max_iterations: 100,
                tolerance: 0.0,
                ..FbOptions::default()
            },
        )
        .unwrap();
        c.bench_function(&format!("fb_100_iterations/{tag}"), |b| {
            b.iter_batched_ref(
                || arm.rest_strain().clone(),
                |s| fb100.solve(black_box(&frames[3]), s).unwrap().terms.value,
                BatchSize::SmallInput,
            )
        });

        let mut group = c.benchmark_group("fb");
        group
            .sample_size(10)
            .measurement_time(Duration::from_secs(8));
        let mut fb = ForwardBackward::new(&arm, FbOptions::default()).unwrap();
        group.bench_function(format!("cold/{tag}"), |b| {
            b.iter_batched_ref(
                || arm.rest_strain().clone(),
                |s| fb.solve(black_box(&frames[5]), s).unwrap().iterations,
                BatchSize::SmallInput,
            )
        });
        let mut previous = arm.rest_strain().clone();
        fb.solve(&frames[5], &mut previous).unwrap();
        group.bench_function(format!("warm/{tag}"), |b| {
            b.iter_batched_ref(
                || previous.clone(),
                |s| fb.solve(black_box(&frames[6]), s).unwrap().iterations,
                BatchSize::SmallInput,
            )
        });
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
