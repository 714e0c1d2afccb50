//! Errors that help and files that are safe, through the real binary: negative numbers
//! parse as values, messages carry no `Debug` dump and no repeated text, a file of the
//! wrong kind is named as such, `simulate pressures.csv` points to `--schedule`, `arm show`
//! round-trips its actuators with `--setup` (and says so without), an output that would
//! replace an input is refused, and a killed or failing `simulate` or `train` leaves no
//! output file.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{fastrod, stderr, text};

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn fails_with(args: &[&str], needle: &str) -> String {
    let o = fastrod(args);
    let e = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert!(e.contains(needle), "{args:?}: `{needle}` not in: {e}");
    assert!(
        !e.contains("{ ") && !e.contains("Some("),
        "a Debug dump: {e}"
    );
    e
}

/// A small BR2 dataset, basis and training set in `dir` (through the library: fast).
fn small_pipeline(dir: &Path) {
    let arm = fastrod_core::Arm::preset("br2").unwrap();
    let ds = fastrod_learn::synthetic::br2_like(&arm, 6, 10, 1);
    ds.write_npz(&dir.join("dataset.npz")).unwrap();
    let basis =
        fastrod_learn::StrainBasis::fit_dataset(&ds, &fastrod_learn::BasisOptions::for_arm(&arm))
            .unwrap();
    basis.write_npz(&dir.join("basis.npz")).unwrap();
    let set = fastrod_learn::sample(
        &basis,
        &fastrod_learn::SampleOptions {
            count: 3000,
            ..fastrod_learn::SampleOptions::default()
        },
    )
    .unwrap();
    set.write_npz(&dir.join("training.npz")).unwrap();
    let rec = fastrod_io::MarkerRecording::from_dataset(&ds, &fastrod_core::MarkerNoise::NONE, 0);
    rec.write_npz(&dir.join("recording.npz")).unwrap();
}

#[test]
fn negative_numbers_are_values_and_messages_say_things_once() {
    let dir = tempfile::tempdir().unwrap();
    small_pipeline(dir.path());
    let p = |n: &str| dir.path().join(n).display().to_string();
    for form in [
        vec!["--noise-position", "-0.1"],
        vec!["--noise-position=-0.1"],
    ] {
        let mut args = vec!["markers", "--dataset"];
        let ds = p("dataset.npz");
        let out = p("r.npz");
        args.push(&ds);
        args.extend(["--out", &out]);
        args.extend(form.iter().copied());
        fails_with(&args, "must be finite and non-negative");
        let basis = p("basis.npz");
        let mut args = vec!["sample", &basis, "--out", &out];
        args.extend(form.iter().copied());
        let e = fails_with(&args, "non-negative");
        assert!(!e.contains("MarkerNoise"), "{e}");
    }
    fails_with(&["simulate", "br2", "--dt", "-1e-5"], "positive time step");
    // a missing file: the system's words once
    let e = fails_with(&["train", &p("nothing.npz")], "No such file");
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
}

#[test]
fn files_of_the_wrong_kind_are_named() {
    let dir = tempfile::tempdir().unwrap();
    small_pipeline(dir.path());
    let p = |n: &str| dir.path().join(n).display().to_string();
    fails_with(
        &[
            "reconstruct",
            &p("recording.npz"),
            "--model",
            &p("dataset.npz"),
        ],
        "is a strain dataset (written by `fastrod simulate`), not a model file",
    );
    fails_with(
        &[
            "reconstruct",
            &p("recording.npz"),
            "--basis",
            &p("training.npz"),
            "--solver",
            "lm",
        ],
        "is a training set",
    );
    fails_with(
        &["reconstruct", &p("dataset.npz"), "--arm", "br2"],
        "is a strain dataset",
    );
    fails_with(
        &["train", &p("basis.npz"), "--out", &p("m.fastrod")],
        "is a strain basis (written by `fastrod reduce`), not a training set",
    );
    fails_with(
        &["reduce", &p("recording.npz"), "--out", &p("b.npz")],
        "is a marker recording",
    );
    fails_with(
        &["sample", &p("dataset.npz"), "--out", &p("t.npz")],
        "not a strain basis",
    );
    std::fs::write(dir.path().join("pressures.csv"), "time,bend\n0,0\n1,10\n").unwrap();
    fails_with(&["simulate", &p("pressures.csv")], "--schedule");
}

#[test]
fn outputs_never_replace_inputs() {
    let dir = tempfile::tempdir().unwrap();
    small_pipeline(dir.path());
    let p = |n: &str| dir.path().join(n).display().to_string();
    let before = std::fs::read(dir.path().join("recording.npz")).unwrap();
    fails_with(
        &[
            "reconstruct",
            &p("recording.npz"),
            "--arm",
            "br2",
            "--solver",
            "lm-full",
            "--out",
            &p("recording.npz"),
        ],
        "would replace the input",
    );
    fails_with(
        &[
            "reduce",
            &p("dataset.npz"),
            "--out",
            &format!("{}/./dataset.npz", dir.path().display()),
        ],
        "would replace the input",
    );
    fails_with(
        &["train", &p("training.npz"), "--out", &p("training.npz")],
        "would replace the input",
    );
    assert_eq!(
        std::fs::read(dir.path().join("recording.npz")).unwrap(),
        before
    );
}

#[test]
fn arm_show_keeps_its_actuators_with_setup_and_says_so_without() {
    let o = fastrod(&["arm", "show", "br2"]);
    assert!(o.status.success());
    let e = stderr(&o);
    assert!(e.contains("no actuators") && e.contains("--setup"), "{e}");
    let o = fastrod(&["arm", "show", "br2", "--setup"]);
    assert!(o.status.success());
    let dir = tempfile::tempdir().unwrap();
    let setup = dir.path().join("setup.toml");
    std::fs::write(&setup, text(&o.stdout)).unwrap();
    let back = fastrod_sim::SimulationSetup::resolve(&setup.display().to_string()).unwrap();
    assert_eq!(back.actuator_names(), ["bend", "twist_cw", "twist_ccw"]);
    let preset = fastrod_sim::SimulationSetup::preset("br2").unwrap();
    assert_eq!(back.spec, preset.spec);
    assert_eq!(back.arm, preset.arm);
}

/// Starts `fastrod args` in `dir`, lets it work for `after`, kills it (SIGKILL).
fn kill_after(dir: &Path, args: &[&str], after: Duration) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fastrod"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    assert!(
        child.try_wait().unwrap().is_none(),
        "fastrod {args:?} finished before it could be killed"
    );
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn a_killed_simulate_or_train_leaves_no_output_file() {
    let dir = tempfile::tempdir().unwrap();
    kill_after(
        dir.path(),
        &["simulate", "br2", "--duration", "2", "--out", "dataset.npz"],
        Duration::from_millis(1500),
    );
    assert_eq!(names(dir.path()), Vec::<String>::new());
    small_pipeline(dir.path());
    let inputs = names(dir.path());
    kill_after(
        dir.path(),
        &[
            "train",
            "training.npz",
            "--epochs",
            "100000",
            "--out",
            "model.fastrod",
        ],
        Duration::from_millis(1500),
    );
    assert_eq!(names(dir.path()), inputs);
}

#[test]
fn a_simulate_that_fails_after_starting_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dataset.npz").display().to_string();
    fails_with(
        &[
            "simulate",
            "br2",
            "--dt",
            "2e-3",
            "--duration",
            "0.5",
            "--out",
            &out,
            "--quiet",
        ],
        "no dataset was written",
    );
    assert_eq!(names(dir.path()), Vec::<String>::new());
}
