//! Optional cross-check against PyElastica itself: a 2 s dynamic reach to grid target 21
//! with the controller's activations, simulated by fastrod and by PyElastica 1.0 with the
//! COOMM muscle, drag and damping models of `tests/pyelastica/octopus_reach.py`; every
//! 30 Hz frame's node positions must agree to 1e-8 m. Skipped, with a message, unless a
//! Python with `elastica` and `numba` is found (`FASTROD_PYELASTICA_PYTHON`, else
//! `python3`). It takes about a minute (PyElastica runs this arm at 3–5 k steps/s, plus
//! its JIT compilation), which is why it is optional.

use std::path::PathBuf;
use std::process::Command;

use fastrod_sim::{ReachOptions, ReachSpec, SimulationSetup, simulate_reach};
use ndarray::{Array1, Array2, ArrayD, IxDyn, arr0};
use ndarray_npy::{NpzReader, NpzWriter};

fn python() -> Option<String> {
    let py = std::env::var("FASTROD_PYELASTICA_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", "import elastica, numba, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(py)
}

#[test]
fn two_second_reach_matches_pyelastica() {
    let Some(py) = python() else {
        eprintln!(
            "skipped: no Python with PyElastica (pip install pyelastica==1.0.0; set FASTROD_PYELASTICA_PYTHON to its interpreter)"
        );
        return;
    };
    let setup = SimulationSetup::preset("octopus").unwrap();
    let spec = ReachSpec::grid(21, setup.arm.length());
    let options = ReachOptions {
        final_time: 2.0,
        ..ReachOptions::default()
    };
    let r = simulate_reach(&setup, &spec, 0, &options, None).unwrap();
    assert!(!r.reached);
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.npz");
    let output = dir.path().join("out.npz");
    {
        let mut w = NpzWriter::new(std::fs::File::create(&input).unwrap());
        let act = Array2::from_shape_fn((7, 100), |(g, k)| r.activations[g][k]);
        w.add_array("activation", &act).unwrap();
        w.add_array("dt", &arr0(options.run.dt)).unwrap();
        w.add_array("duration", &arr0(options.final_time)).unwrap();
        w.add_array("ramp_time", &arr0(options.ramp_time)).unwrap();
        w.add_array("activation_every", &arr0(options.activation_every as f64))
            .unwrap();
        w.add_array("record_every", &arr0(options.run.record_every() as f64))
            .unwrap();
        w.finish().unwrap();
    }
    let script = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/pyelastica/octopus_reach.py"
    ));
    let o = Command::new(&py)
        .arg(&script)
        .arg(&input)
        .arg(&output)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "PyElastica run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut npz = NpzReader::new(std::fs::File::open(&output).unwrap()).unwrap();
    let times: Array1<f64> = npz.by_name("frame_time").unwrap();
    let frames: ArrayD<f64> = npz.by_name("frame_position").unwrap();
    assert_eq!(times.len(), r.run.frames.len());
    let mut worst = 0.0_f64;
    for (f, frame) in r.run.frames.iter().enumerate() {
        assert!((times[f] - frame.time).abs() < 1e-12);
        for (j, x) in frame.posture.position.iter().enumerate() {
            let d = (0..3)
                .map(|a| (x[a] - frames[IxDyn(&[f, a, j])]).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(d);
        }
    }
    let tip = r.run.frames.last().unwrap().posture.tip();
    println!(
        "2 s reach to target 21: {} frames, largest node distance to PyElastica {worst:.2e} m (tip {:?})",
        times.len(),
        tip.0
    );
    assert!(worst < 1e-8, "positions off by {worst:e} m");
}
