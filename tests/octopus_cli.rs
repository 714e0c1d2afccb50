//! The octopus testbed from the command line: one reach and its dataset with per-run
//! metadata, bad inputs with clear messages, and a quick `fastrod demo --arm octopus`.

mod common;

use common::{fastrod, stderr, text};
use fastrod_io::StrainDataset;
use fastrod_io::npz::NpzIn;

#[test]
fn one_reach_writes_a_dataset_with_its_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.npz");
    let o = fastrod(&[
        "simulate",
        "octopus",
        "--target",
        "0.12,0.12,0.12",
        "--duration",
        "0.1",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let said = text(&o.stdout);
    assert!(said.contains("53540 it."), "{said}");
    assert!(said.contains("not reached"), "{said}");
    let ds = StrainDataset::read_npz(&out, None).unwrap();
    assert_eq!(ds.arm.name(), "octopus");
    assert_eq!(ds.len(), 4); // t = 0, 33, 67, 100 ms
    let npz = NpzIn::open(&out).unwrap();
    let its = npz.i64("run_controller_iterations", "").unwrap();
    assert_eq!(its.as_slice().unwrap(), [53_540]);
    let target = npz.f64("run_target", "").unwrap();
    assert_eq!(target.shape(), [1, 3]);
    assert!((target[[0, 2]] - 0.12).abs() < 1e-15);
    let act = npz.f64("run_activation", "").unwrap();
    assert_eq!(act.shape(), [1, 7, 100]);
    assert!(act.iter().all(|a| (0.0..=1.0).contains(a)));
    assert_eq!(
        npz.bool("run_reached", "").unwrap().as_slice().unwrap(),
        [false]
    );
    assert!(npz.f64("run_reach_time", "").unwrap()[[0]].is_nan());
    assert_eq!(
        npz.string("muscle_groups", "").unwrap(),
        "TM,LM0,LM1,LM2,LM3,OM_pos,OM_neg"
    );
}

#[test]
fn octopus_bad_inputs_are_refused_or_said() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.npz");
    let out = out.to_str().unwrap();
    let o = fastrod(&[
        "simulate",
        "octopus",
        "--target",
        "nan,0.1,0.1",
        "--out",
        out,
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("NaN"), "{}", stderr(&o));
    let o = fastrod(&["simulate", "octopus", "--target", "0.1,0.1", "--out", out]);
    assert!(stderr(&o).contains("X,Y,Z"), "{}", stderr(&o));
    let o = fastrod(&["simulate", "octopus", "--protocol", "reach99", "--out", out]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("reach27") && e.contains("reach64") && e.contains("br2"),
        "{e}"
    );
    // out of any reach: said, run to the time limit, reported as not reached
    let o = fastrod(&[
        "simulate",
        "octopus",
        "--target",
        "1,1,1",
        "--duration",
        "0.02",
        "--out",
        out,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot be reached"), "{}", stderr(&o));
    assert!(text(&o.stdout).contains("not reached in 0.02 s"));
    // activations outside [0, 1] in a schedule: clamped, said once
    let csv = dir.path().join("acts.csv");
    std::fs::write(&csv, "time,LM1,OM_pos\n0,0,0\n0.01,1.5,-0.2\n").unwrap();
    let o = fastrod(&[
        "simulate",
        "octopus",
        "--schedule",
        csv.to_str().unwrap(),
        "--duration",
        "0.02",
        "--out",
        out,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert_eq!(e.matches("clamped").count(), 2, "{e}");
    assert!(e.contains("`LM1`") && e.contains("[0, 1]"), "{e}");
    let o = fastrod(&[
        "simulate",
        "octopus",
        "--target",
        "0.12,0.12,0.12",
        "--controller-quirks",
        "some",
        "--out",
        out,
    ]);
    assert!(stderr(&o).contains("coomm") && stderr(&o).contains("none"));
}

/// `fastrod demo --arm octopus` in seconds: 2 reaches of the protocol and 1 held out, of
/// `duration` s each, 400 samples, 2 epochs, one network, into `<dir>/demo`.
fn quick_demo(duration: &str) -> (tempfile::TempDir, std::process::Output) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = fastrod(&[
        "demo",
        "--arm",
        "octopus",
        "--out",
        out.to_str().unwrap(),
        "--targets",
        "2",
        "--heldout",
        "1",
        "--duration",
        duration,
        "--samples",
        "400",
        "--epochs",
        "2",
        "--seeds",
        "1",
        "--no-bench",
        "--quiet",
    ]);
    (dir, o)
}

/// Reaches of 1 s (enough frames for the prior): the default solver is nn+map, and the
/// demo also reconstructs every reach offline with the smoother, reach by reach (each is
/// its own take), into the report and `targets.csv`.
#[test]
fn octopus_demo_quick_with_the_smoother() {
    let (dir, o) = quick_demo("1.0");
    let out = dir.path().join("demo");
    assert!(o.status.success(), "{}", stderr(&o));
    let report = text(&o.stdout);
    assert!(
        report.contains("with the default solver (nn+map)")
            && report.contains("offline with the smoother"),
        "{report}"
    );
    let csv = std::fs::read_to_string(out.join("targets.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (centre, smoothed) = (
        col("centreline_error_percent_L"),
        col("smoothed_centreline_error_percent_L"),
    );
    let e_t = col("smoothed_e_t");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            [centre, smoothed, e_t]
                .map(|c| v[c].parse::<f64>().unwrap())
                .to_vec()
        })
        .collect();
    assert_eq!(rows.len(), 3, "{csv}");
    for r in &rows {
        assert!(
            r.iter().all(|v| v.is_finite() && *v > 0.0),
            "every reach has its smoothed errors: {csv}"
        );
        assert!(r[1] < 5.0, "a smoothed centreline error of {} % of L", r[1]);
    }
    // the held-out reach (grid target 5, outside W; none of its frames lies beyond this
    // small prior, so the default answers frame by frame): the smoother, which also uses
    // the frames around, does better
    assert!(!report.contains("beyond the prior"), "{report}");
    assert!(rows[2][1] < rows[2][0], "{csv}");
}

#[test]
fn octopus_demo_quick() {
    let (dir, o) = quick_demo("0.2");
    let out = dir.path().join("demo");
    assert!(o.status.success(), "{}", stderr(&o));
    let report = text(&o.stdout);
    assert!(report.contains("in-sample (2 reaches)"), "{report}");
    assert!(report.contains("out-of-sample (1 reaches)"), "{report}");
    // two 0.2 s reaches give fewer frames than coefficients: a degenerate prior, so the
    // default MAP refinement gives way to nn+lm, and says why
    assert!(
        report.contains("reconstruct with nn+lm: the MAP refinement cannot use the prior"),
        "{report}"
    );
    for f in [
        "dataset.npz",
        "heldout_dataset.npz",
        "basis.npz",
        "training.npz",
        "model.fastrod",
        "recording.npz",
        "reconstruction.npz",
        "heldout_reconstruction.npz",
        "targets.csv",
        "fig4.png",
        "fig4.svg",
        "strains.png",
        "error.svg",
        "report.txt",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("targets.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(
        std::fs::read_to_string(out.join("fig4.svg"))
            .unwrap()
            .contains("e_t")
    );
    let o = fastrod(&["demo", "--arm", "squid", "--out", out.to_str().unwrap()]);
    assert!(stderr(&o).contains("br2") && stderr(&o).contains("octopus"));
}
