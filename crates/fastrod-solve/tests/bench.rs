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

/// `nn+map` and `nn+map+filter` run when the options give their prior and process noise,
/// take turns with `nn+lm` frame by frame without changing any answer (each row equals its
/// solver run alone through `reconstruct`), and the table gives their cost over `nn+lm`
/// frame by frame; asked for without a prior, they fail naming it.
#[test]
fn the_map_refinement_and_the_filter_are_benchmarked_against_nn_lm_frame_by_frame() {
    use fastrod_solve::{
        FilterOptions, ProcessNoise, ReconstructOptions, ReconstructorOptions, SolverKind,
        Temporal, reconstruct,
    };
    use std::sync::Arc;

    let model = Arc::new(br2_model());
    let rec = br2_held_out(1, 12, 41);
    let p = 9;
    let mut identity = vec![0.0; p * p];
    for j in 0..p {
        identity[j * p + j] = 1.0;
    }
    let filter = FilterOptions {
        process: Some(Arc::new(
            ProcessNoise::new(identity.clone(), identity, 0.01).unwrap(),
        )),
        ..FilterOptions::default()
    };
    let map = with_map_prior(ReconstructorOptions::new(SolverKind::NnMap), p).map;
    let inputs = Inputs::with_guess(model.clone());
    let options = BenchOptions {
        solvers: Some(vec![
            BenchSolver::NnLm,
            BenchSolver::NnMap,
            BenchSolver::NnMapFilter,
        ]),
        warmup: 2,
        map: map.clone(),
        filter: filter.clone(),
        ..BenchOptions::default()
    };
    let report = bench_reconstruct(&inputs, &rec, &options).unwrap();
    let table = report.table();
    eprintln!("{table}");
    assert!(table.contains("nn+map+filter − nn+lm:"), "{table}");
    assert!(table.contains("nn+map − nn+lm:"), "{table}");
    let costs = report.costs();
    assert_eq!(costs.len(), 2);
    for c in &costs {
        assert_eq!(c.baseline, BenchSolver::NnLm);
        assert_eq!(c.difference.count, 12, "{:?}", c.solver);
        assert!(c.difference.median.is_finite());
    }
    // every row as its solver alone
    for (solver, temporal) in [
        (BenchSolver::NnMap, Temporal::None),
        (BenchSolver::NnMapFilter, Temporal::Filter),
    ] {
        let mut alone = ReconstructOptions::new(SolverKind::NnMap);
        alone.frame = with_map_prior(alone.frame, p)
            .with_temporal(temporal)
            .with_filter(filter.clone());
        // the bench times every frame as it comes (a recording's takes beyond the prior
        // are not smoothed there)
        alone.recording.smooth_beyond_prior = false;
        let out = reconstruct(&inputs, &rec, &alone).unwrap();
        let row = report.row(solver).unwrap();
        let eta = inputs.arm.eta();
        assert_eq!(row.normalized_loss.len(), 12);
        for (t, (a, f)) in row
            .normalized_loss
            .iter()
            .zip(&out.reconstruction.frames)
            .enumerate()
        {
            let b = f.objective / (eta * 3.0);
            assert!(
                (a - b).abs() <= 1e-12 * b.abs(),
                "{solver:?} frame {t}: {a} in the bench, {b} alone"
            );
        }
    }
    // by default with a prior and a process noise; without them left out …
    let every_solver = |base: BenchOptions| BenchOptions {
        solvers: None,
        fb_cold_frames: 1,
        fb_warm_frames: 1,
        fb: FbOptions {
            max_iterations: 50,
            ..FbOptions::default()
        },
        ..base
    };
    let everything = bench_reconstruct(&inputs, &rec, &every_solver(options.clone())).unwrap();
    assert!(everything.row(BenchSolver::NnMapFilter).is_some());
    let plain = bench_reconstruct(&inputs, &rec, &every_solver(BenchOptions::default())).unwrap();
    assert!(plain.row(BenchSolver::NnMap).is_none());
    assert!(plain.costs().is_empty());
    // … and asked for, refused with what is missing
    let e = bench_reconstruct(
        &inputs,
        &rec,
        &BenchOptions {
            solvers: Some(vec![BenchSolver::NnMap]),
            ..BenchOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("prior"), "{e}");
    assert_eq!(
        BenchSolver::parse("nn+map+filter").unwrap(),
        BenchSolver::NnMapFilter
    );
}
