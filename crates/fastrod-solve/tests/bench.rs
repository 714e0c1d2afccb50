//! The benchmark command's library: every solver on a short recording and its table (the
//! CSV file and the figure are the `fastrod` crate's: `tests/figures.rs`).

mod common;

use common::*;
use fastrod_core::Arm;
use fastrod_solve::{
    Basis, BenchOptions, BenchSolver, FbOptions, Inputs, SolveError, bench_reconstruct,
};

#[test]
fn bench_compares_every_solver_and_writes_its_files() {
    let arm = Arm::preset("br2").unwrap();
    let strains = trajectory(&arm, 40, 2);
    let rec = recording(&arm, &strains[..8], (0.002, 0.01), 3);
    let map = cosine_basis(&arm, 3);
    let basis = Basis::new(&arm, &map).unwrap();
    let guess = LinearGuess::fit(&arm, &map, 300, 1);
    let inputs = Inputs {
        arm: arm.clone(),
        basis: Some(basis),
        guess: Some(std::sync::Arc::new(guess)),
    };
    let options = BenchOptions {
        fb_cold_frames: 2,
        fb: FbOptions {
            max_iterations: 400,
            ..FbOptions::default()
        },
        warmup: 1,
        ..BenchOptions::default()
    };
    let report = bench_reconstruct(&inputs, &rec, &options).unwrap();
    let table = report.table();
    eprintln!("{table}");
    assert_eq!(report.rows.len(), 6);
    for label in [
        "nn",
        "nn+lm",
        "lm (warm)",
        "lm-full (warm)",
        "fb (cold)",
        "fb (warm)",
    ] {
        assert!(table.contains(label), "{label}");
    }
    assert_eq!(report.row(BenchSolver::FbCold).unwrap().frames, vec![0, 4]);
    assert_eq!(report.row(BenchSolver::NnLm).unwrap().latency.len(), 8);
    assert!(report.row(BenchSolver::Lm).unwrap().summary.truth.is_some());
    let ratios = report.ratios();
    assert_eq!(ratios.len(), 6);
    assert!(ratios.iter().all(|r| r.value.is_finite() && r.value > 0.0));

    // without a model only the solvers it can run; asking for nn fails clearly
    let no_model = Inputs {
        guess: None,
        ..inputs
    };
    let report = bench_reconstruct(&no_model, &rec, &options).unwrap();
    let names: Vec<&str> = report.rows.iter().map(|r| r.solver.name()).collect();
    assert_eq!(names, ["lm", "lm-full", "fb-cold", "fb-warm"]);
    let e = bench_reconstruct(
        &no_model,
        &rec,
        &BenchOptions {
            solvers: Some(vec![BenchSolver::Nn]),
            ..options.clone()
        },
    )
    .unwrap_err();
    assert!(matches!(e, SolveError::MissingInput { .. }), "{e}");
    let e = bench_reconstruct(
        &no_model,
        &rec,
        &BenchOptions {
            fb_cold_frames: 0,
            ..options.clone()
        },
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("`BenchOptions::fb_cold_frames`"),
        "{e}"
    );
    assert_eq!(BenchSolver::parse("fb-warm").unwrap(), BenchSolver::FbWarm);
    assert!(BenchSolver::parse("fb").unwrap_err().contains("fb-cold"));
}
