//! Run protocols: the built-in BR2 protocol's runs, recording every k-th step from t = 0,
//! schedules from CSV and TOML, parallel runs that are deterministic.

use fastrod_sim::{
    Protocol, RunOptions, Schedule, SimulationSetup, simulate_protocol, simulate_run,
};

#[test]
fn recording_every_3333_steps_at_30_hz() {
    let options = RunOptions::default();
    assert_eq!(options.record_every(), 3333);
    assert_eq!(options.steps(3.0), 300_000);
    let o = RunOptions {
        fps: 100.0,
        ..options
    };
    assert_eq!(o.record_every(), 1000);
    // a 3 s run gives 91 frames, a 4 s run 121 (as COBRA's callbacks)
    assert_eq!(options.steps(3.0) / options.record_every() + 1, 91);
    assert_eq!(options.steps(4.0) / options.record_every() + 1, 121);
}

#[test]
fn parallel_runs_are_deterministic_and_ordered() {
    let setup = SimulationSetup::preset("br2").unwrap();
    let mut protocol = Protocol::builtin("br2", 1.0).unwrap();
    // the first and last simultaneous runs, cw and ccw, shortened
    protocol.runs = vec![
        protocol.runs[5].clone(),
        protocol.runs[11].clone(),
        protocol.runs[28].clone(),
        protocol.runs[40].clone(),
    ];
    for r in &mut protocol.runs {
        r.duration = 0.05;
    }
    let options = RunOptions {
        fps: 200.0,
        ..RunOptions::default()
    };
    let a = simulate_protocol(&setup, &protocol, &options, None).unwrap();
    let b = simulate_protocol(&setup, &protocol, &options, None).unwrap();
    assert!(a.failures.is_empty());
    assert_eq!(a.runs.len(), 4);
    for (i, (x, y)) in a.runs.iter().zip(&b.runs).enumerate() {
        assert_eq!(x.index, i);
        assert_eq!(x.frames, y.frames, "run {i} differs between two executions");
        assert_eq!(x.frames.len(), 11);
        assert_eq!(x.frames[0].time, 0.0);
        // each alone gives the same frames as in parallel
        let alone = simulate_run(&setup, &protocol.runs[i], i, &options, None).unwrap();
        assert_eq!(alone.frames, x.frames);
    }
    // cw and ccw twist in opposite directions
    let k3 = |r: &fastrod_sim::RunResult| r.frames.last().unwrap().strain.kappa[50][2];
    assert!(
        k3(&a.runs[0]) < 0.0 && k3(&a.runs[2]) > 0.0,
        "{} {}",
        k3(&a.runs[0]),
        k3(&a.runs[2])
    );
}

#[test]
fn csv_and_toml_schedules_drive_the_chambers() {
    let dir = std::env::temp_dir().join(format!("fastrod-sim-protocol-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("ramp.csv");
    std::fs::write(
        &csv,
        "time,bend,twist_cw,twist_ccw\n0,0,0,0\n0.01,30,25,0\n",
    )
    .unwrap();
    let from_csv = Protocol::from_path(&csv, Some(0.02)).unwrap();
    let toml = dir.join("ramp.toml");
    std::fs::write(
        &toml,
        "duration = 0.02\n[inputs]\nbend = [[0.0, 0.0], [0.01, 30.0]]\ntwist_cw = [[0.0, 0.0], [0.01, 25.0]]\n",
    )
    .unwrap();
    let from_toml = Protocol::from_path(&toml, None).unwrap();
    let built = Protocol::single(
        "ramp",
        Schedule::from_keyframes(&[
            ("bend", vec![(0.0, 0.0), (0.01, 30.0)]),
            ("twist_cw", vec![(0.0, 0.0), (0.01, 25.0)]),
        ]),
        0.02,
    );
    let setup = SimulationSetup::preset("br2").unwrap();
    let options = RunOptions {
        fps: 500.0,
        ..RunOptions::default()
    };
    let run = |p: &Protocol| {
        simulate_run(&setup, &p.runs[0], 0, &options, None)
            .unwrap()
            .frames
    };
    let (a, b, c) = (run(&from_csv), run(&from_toml), run(&built));
    assert_eq!(a.len(), 11);
    assert_eq!(a, c);
    assert_eq!(b, c);
    // the CSV's duration defaults to its last row
    assert_eq!(
        Protocol::from_path(&csv, None).unwrap().runs[0].duration,
        0.01
    );
}

#[test]
fn setup_file_resolves_arm_relative_to_itself() {
    let dir = std::env::temp_dir().join(format!("fastrod-sim-setup-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let arm = fastrod_core::Arm::preset("br2").unwrap().to_toml_string();
    std::fs::write(dir.join("my_arm.toml"), arm).unwrap();
    std::fs::write(
        dir.join("sim.toml"),
        "arm = \"my_arm.toml\"\ngravity = [0.0, 0.0, -9.80665]\n[damping]\nkind = \"damping_constant\"\ndamping_constant = 0.05\n[[actuator]]\nkind = \"br2_chambers\"\n",
    )
    .unwrap();
    let s = SimulationSetup::resolve(dir.join("sim.toml").to_str().unwrap()).unwrap();
    assert_eq!(s.actuator_names(), ["bend", "twist_cw", "twist_ccw"]);
    assert_eq!(s.spec, {
        let mut p = SimulationSetup::preset("br2").unwrap().spec;
        p.arm = "my_arm.toml".into();
        p
    });
    // an arm file alone gets the plain setup
    let plain = SimulationSetup::resolve(dir.join("my_arm.toml").to_str().unwrap()).unwrap();
    assert!(plain.actuator_names().is_empty());
}
