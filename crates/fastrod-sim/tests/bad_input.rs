//! Bad input gives clear errors that name the field and the fix: non-positive dt, lengths,
//! radii, moduli; pressures outside the chambers' range (clamped, said once); schedules with
//! unsorted times or NaN; a run that goes unstable.

use std::path::Path;

use fastrod_sim::{
    Protocol, RunOptions, Schedule, SetupError, Signal, SimError, SimulationSetup,
    simulate_protocol, simulate_run,
};

fn br2() -> SimulationSetup {
    SimulationSetup::preset("br2").unwrap()
}

fn short(schedule: Schedule) -> Protocol {
    Protocol::single("short", schedule, 0.002)
}

#[test]
fn non_positive_dt_and_fps_are_refused() {
    for dt in [0.0, -1e-5, f64::NAN, f64::INFINITY] {
        let options = RunOptions {
            dt,
            ..RunOptions::default()
        };
        let e = simulate_protocol(&br2(), &short(Schedule::idle()), &options, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`RunOptions::dt`") && e.contains("positive"),
            "{e}"
        );
    }
    let options = RunOptions {
        fps: 0.0,
        ..RunOptions::default()
    };
    let e = simulate_protocol(&br2(), &short(Schedule::idle()), &options, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`RunOptions::fps`"), "{e}");
    let options = RunOptions {
        fps: 1e6,
        ..RunOptions::default()
    };
    let e = simulate_protocol(&br2(), &short(Schedule::idle()), &options, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("faster than one frame per step"), "{e}");
    let e = simulate_protocol(
        &br2(),
        &Protocol::single("x", Schedule::idle(), -1.0),
        &RunOptions::default(),
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("duration") && e.contains("positive"), "{e}");
}

fn setup_error(toml_arm: &str) -> String {
    let text = "arm = \"arm.toml\"\n".to_string();
    let dir = std::env::temp_dir().join(format!("fastrod-sim-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("arm.toml"), toml_arm).unwrap();
    let e = SimulationSetup::from_toml_str(&text, "setup.toml", &dir).unwrap_err();
    e.to_string()
}

#[test]
fn non_positive_lengths_radii_moduli_are_refused() {
    let good = fastrod_core::Arm::preset("br2").unwrap().to_toml_string();
    for (from, to, field) in [
        ("length = 0.288", "length = 0.0", "length"),
        ("length = 0.288", "length = -0.288", "length"),
        ("radius = 0.004", "radius = -0.004", "cross_section.radius"),
        (
            "youngs_modulus = 3000000.0",
            "youngs_modulus = 0.0",
            "material.youngs_modulus",
        ),
        (
            "shear_modulus = 2000000.0",
            "shear_modulus = -2e6",
            "material.shear_modulus",
        ),
        ("density = 700.0", "density = 0.0", "material.density"),
    ] {
        let text = good
            .lines()
            .map(|l| {
                if l.starts_with(from.split('=').next().unwrap().trim())
                    && l.contains(from.split('=').next().unwrap().trim())
                {
                    to.to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let e = setup_error(&text);
        assert!(e.contains(field) && e.contains("positive"), "{field}: {e}");
    }
}

#[test]
fn pressures_outside_range_are_clamped_and_said_once() {
    let schedule = Schedule::new(vec![
        (
            "bend".into(),
            Signal::new("bend", &[(0.0, 0.0), (0.001, 45.0)]).unwrap(),
        ),
        ("twist_cw".into(), Signal::constant(-3.0)),
    ])
    .unwrap();
    let protocol = Protocol {
        name: "p".into(),
        runs: vec![
            short(schedule.clone()).runs[0].clone(),
            short(schedule).runs[0].clone(),
        ],
    };
    let options = RunOptions {
        fps: 1000.0,
        ..RunOptions::default()
    };
    let outcome = simulate_protocol(&br2(), &protocol, &options, None).unwrap();
    assert_eq!(outcome.warnings.len(), 2, "{:?}", outcome.warnings);
    assert!(outcome.warnings[0].contains("bend") && outcome.warnings[0].contains("clamped"));
    assert!(
        outcome.warnings[0].contains("[0, 30] psi"),
        "{}",
        outcome.warnings[0]
    );
    // clamped: the 45 psi run equals a 30 psi run
    let clamped = Schedule::new(vec![(
        "bend".into(),
        Signal::new("bend", &[(0.0, 0.0), (0.001, 45.0)]).unwrap(),
    )])
    .unwrap();
    let capped = Schedule::new(vec![(
        "bend".into(),
        Signal::new("bend", &[(0.0, 0.0), (0.001, 45.0), (0.0010001, 30.0)]).unwrap(),
    )])
    .unwrap();
    let a = simulate_run(&br2(), &short(clamped).runs[0], 0, &options, None).unwrap();
    let b = simulate_run(&br2(), &short(capped).runs[0], 0, &options, None).unwrap();
    assert!(
        a.frames
            .last()
            .unwrap()
            .posture
            .max_position_diff(&b.frames.last().unwrap().posture)
            < 1e-7
    );
}

#[test]
fn schedules_with_unsorted_times_or_nan_are_refused() {
    let e = Signal::new("bend", &[(0.0, 0.0), (2.0, 1.0), (1.0, 3.0)])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bend") && e.contains("increase") && e.contains("sort"),
        "{e}"
    );
    let e = Signal::new("bend", &[(0.0, f64::NAN)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("not finite"), "{e}");
    let e = Schedule::from_csv_str("time,bend\n0,0\n1,1\n0.5,2\n", "s.csv")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("s.csv line 4") && e.contains("sort the rows"),
        "{e}"
    );
    let e = Schedule::from_csv_str("time,bend\n0,nan\n", "s.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2") && e.contains("not finite"), "{e}");
    // a column that drives no actuator
    let s = Schedule::from_csv_str("time,elbow\n0,1\n", "s.csv").unwrap();
    let e = simulate_protocol(&br2(), &short(s), &RunOptions::default(), None).unwrap_err();
    assert!(matches!(e, SetupError::Schedule { .. }));
    let m = e.to_string();
    assert!(
        m.contains("elbow") && m.contains("bend, twist_cw, twist_ccw"),
        "{m}"
    );
}

#[test]
fn unreadable_schedule_and_protocol_files() {
    let e = Protocol::from_path(Path::new("/nonexistent/x.csv"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/x.csv"), "{e}");
    let dir = std::env::temp_dir();
    let p = dir.join(format!("fastrod-sim-sched-{}.txt", std::process::id()));
    std::fs::write(&p, "time,bend\n").unwrap();
    let e = Protocol::from_path(&p, None).unwrap_err().to_string();
    assert!(e.contains(".csv") && e.contains(".toml"), "{e}");
    let e = Protocol::named("br3", 1.0).unwrap_err().to_string();
    assert!(e.contains("br3") && e.contains("br2"), "{e}");
}

/// A time step far beyond the stability limit: the run stops with an error naming run,
/// time and the likely cause; the other runs of the protocol still finish.
#[test]
fn unstable_run_names_run_time_and_cause() {
    let setup = br2();
    let mut protocol = Protocol::builtin("br2", 1.0).unwrap();
    protocol.runs.truncate(2);
    for r in &mut protocol.runs {
        r.duration = 0.02;
    }
    let bad = RunOptions {
        dt: 2e-4,
        fps: 1000.0,
        ..RunOptions::default()
    };
    let outcome = simulate_protocol(&setup, &protocol, &bad, None).unwrap();
    assert_eq!(outcome.failures.len(), 2);
    let e = &outcome.failures[0].error;
    assert!(matches!(e, SimError::Unstable { run: 0, .. }), "{e:?}");
    let m = e.to_string();
    assert!(
        m.contains("run 0") && m.contains("t = ") && m.contains("dt too large?"),
        "{m}"
    );
    // one stable and one unstable run: the stable one is returned
    let mut mixed = protocol.clone();
    mixed.runs[1].duration = 0.0002; // one step: not yet exploded
    let options = RunOptions {
        dt: 2e-4,
        fps: 1000.0,
        ..RunOptions::default()
    };
    let outcome = simulate_protocol(&setup, &mixed, &options, None).unwrap();
    assert!(outcome.failures.iter().any(|f| f.index == 0));
    assert!(
        outcome.runs.iter().all(|r| r.index == 1) && outcome.runs.len() == 1,
        "{:?}",
        outcome.failures
    );
}
