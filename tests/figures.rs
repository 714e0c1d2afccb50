//! The files of the command line's reports, drawn by the `fastrod` crate from what the
//! algorithm crates return: the solver comparison as CSV and as a figure, and a training
//! run's loss curves.

use std::path::Path;

use fastrod::figures::{training_losses, write_bench_figure};
use fastrod::tables::{bench_csv, write_bench_csv};
use fastrod::{MarkerRecording, Model, model_inputs};
use fastrod_core::Arm;
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{BasisOptions, SampleOptions, StrainBasis, TrainOptions, sample, train};
use fastrod_solve::{BenchOptions, FbOptions, bench_reconstruct};

#[test]
fn bench_csv_and_figure() {
    let model = Model::load(Path::new("tests/data/br2_small.fastrod")).unwrap();
    let recording =
        MarkerRecording::read_npz(Path::new("tests/data/br2_small_recording.npz")).unwrap();
    let options = BenchOptions {
        max_frames: Some(6),
        fb_cold_frames: 2,
        fb_warm_frames: 2,
        fb: FbOptions {
            max_iterations: 200,
            ..FbOptions::default()
        },
        warmup: 1,
        ..BenchOptions::default()
    };
    let report = bench_reconstruct(&model_inputs(model), &recording, &options).unwrap();
    assert_eq!(report.rows.len(), 6);
    let text = bench_csv(&report);
    assert_eq!(text.lines().count(), 7);
    assert!(text.starts_with("solver,frames,flagged,time_median_s"));
    // frame 4 has an occluded marker: the network alone flags it, nn+lm serves it
    assert!(
        text.lines().nth(1).unwrap().starts_with("nn,6,1,"),
        "{text}"
    );
    assert!(
        text.lines().nth(2).unwrap().starts_with("nn+lm,6,0,"),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bench.csv");
    write_bench_csv(&report, &csv).unwrap();
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), text);
    let [png, svg] = write_bench_figure(&report, &dir.path().join("bench")).unwrap();
    assert!(std::fs::metadata(png).unwrap().len() > 1000);
    assert!(std::fs::read_to_string(svg).unwrap().contains("fb (cold)"));
}

#[test]
fn training_loss_curves() {
    let arm = Arm::preset("br2").unwrap();
    let basis =
        StrainBasis::fit_dataset(&br2_like(&arm, 6, 10, 1), &BasisOptions::for_arm(&arm)).unwrap();
    let set = sample(
        &basis,
        &SampleOptions {
            count: 400,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let out = train(
        &set,
        &TrainOptions {
            epochs: 2,
            seeds: 2,
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let [png, svg] = training_losses(&out, &dir.path().join("losses")).unwrap();
    assert!(std::fs::metadata(png).unwrap().len() > 1000);
    let svg = std::fs::read_to_string(svg).unwrap();
    assert!(
        svg.contains("noise floor") && svg.contains("seed 1"),
        "{svg:.200}"
    );
}
