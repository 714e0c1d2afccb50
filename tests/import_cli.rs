//! A lab's path through the command line: a rest recording and a trial exported as plain
//! CSV, a marker map without calibration, `fastrod calibrate` on the rest recording,
//! `fastrod import` of the trial, and `fastrod reconstruct` of it (also of raw poses with
//! `--map`). The trial registers onto the arm's true marker poses.

mod common;

use std::fmt::Write as _;
use std::path::Path;

use common::{fastrod, stderr};
use fastrod_core::{Arm, MarkerFrame, Pose, Vec3, so3};
use fastrod_io::{MarkerMap, MarkerRecording};

fn pose(phi: [f64; 3], x: [f64; 3]) -> Pose {
    Pose {
        lab_from_material: so3::exp(Vec3(phi)),
        position: Vec3(x),
    }
}

const MAP: &str = r#"
arm = "br2"

[world]
source = "given"
rotation = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
translation = [-0.5, 0.0, 1.0]

[[marker]]
name = "ring1"
s = 0.096

[[marker]]
name = "ring2"
s = 0.192

[[marker]]
name = "tip"
s = 0.288
points = ["tip_a", "tip_b", "tip_c"]
"#;

struct Rig {
    base_from_world: Pose,
    offsets: Vec<Pose>,
    points: Vec<Vec3>,
}

impl Rig {
    fn new() -> Rig {
        let map = MarkerMap::from_toml_str(MAP, "m").unwrap();
        let fastrod_io::Registration::Given { base_from_world } = map.registration else {
            panic!()
        };
        Rig {
            base_from_world,
            offsets: vec![
                pose([0.3, -0.2, 1.4], [0.002, -0.004, 0.001]),
                pose([-1.1, 0.4, 0.2], [-0.003, 0.001, -0.002]),
                pose([0.05, 0.5, -0.7], [0.001, 0.0, 0.003]),
            ],
            points: vec![
                Vec3::new(0.015, 0.0, 0.0),
                Vec3::new(-0.0075, 0.013, 0.001),
                Vec3::new(-0.0075, -0.013, -0.001),
            ],
        }
    }

    /// A plain CSV export in mm of `frames` (the arm's marker poses per frame).
    fn export(&self, frames: &[MarkerFrame]) -> String {
        let mut s = "frame,time,marker,x,y,z,qx,qy,qz,qw\n".to_string();
        for (t, f) in frames.iter().enumerate() {
            for i in 0..3 {
                let material = Pose {
                    lab_from_material: f.lab_from_material[i],
                    position: f.position[i],
                };
                let body = self
                    .base_from_world
                    .inverse()
                    .compose(&material)
                    .compose(&self.offsets[i].inverse());
                if i < 2 {
                    let (axis, angle) = {
                        let phi = so3::log(&body.lab_from_material);
                        let a = phi.norm();
                        (if a > 0.0 { phi * (1.0 / a) } else { Vec3::X }, a)
                    };
                    let (sn, c) = (angle / 2.0).sin_cos();
                    let x = body.position * 1000.0;
                    writeln!(
                        s,
                        "{t},{:?},ring{},{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
                        t as f64 / 100.0,
                        i + 1,
                        x[0],
                        x[1],
                        x[2],
                        axis[0] * sn,
                        axis[1] * sn,
                        axis[2] * sn,
                        c
                    )
                    .unwrap();
                } else {
                    for (j, p) in self.points.iter().enumerate() {
                        let x = body.transform_point(*p) * 1000.0;
                        writeln!(
                            s,
                            "{t},{:?},tip_{},{:?},{:?},{:?},,,,",
                            t as f64 / 100.0,
                            ["a", "b", "c"][j],
                            x[0],
                            x[1],
                            x[2]
                        )
                        .unwrap();
                    }
                }
            }
        }
        s
    }
}

fn bent(arm: &Arm, t: usize) -> MarkerFrame {
    let mut s = arm.rest_strain().clone();
    for k in &mut s.kappa {
        *k = Vec3::new(2.0 + 0.3 * t as f64, -1.0, 0.5);
    }
    MarkerFrame::exact(arm, &s)
}

fn run_ok(args: &[&str]) -> String {
    let o = fastrod(args);
    let e = stderr(&o);
    assert!(o.status.success(), "fastrod {args:?}: {e}");
    e
}

#[test]
fn calibrate_import_and_reconstruct_a_trial() {
    let arm = Arm::preset("br2").unwrap();
    let rig = Rig::new();
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let p = |n: &str| d(n).display().to_string();
    std::fs::write(d("markers.toml"), MAP).unwrap();
    let rest = MarkerFrame::exact(&arm, arm.rest_strain());
    std::fs::write(d("rest.csv"), rig.export(&vec![rest; 4])).unwrap();
    let trial: Vec<MarkerFrame> = (0..6).map(|t| bent(&arm, t)).collect();
    std::fs::write(d("trial.csv"), rig.export(&trial)).unwrap();

    let e = run_ok(&[
        "calibrate",
        &p("rest.csv"),
        "--map",
        &p("markers.toml"),
        "--units",
        "mm",
    ]);
    assert!(
        e.contains("calibrated 3 markers of `br2` from 4 rest frames"),
        "{e}"
    );
    let map = MarkerMap::read(&d("markers.toml")).unwrap();
    assert!(map.calibration.is_some());
    assert_eq!(
        map.markers[2].template.len(),
        3,
        "the tip's template is kept"
    );

    let e = run_ok(&[
        "import",
        &p("trial.csv"),
        "--map",
        &p("markers.toml"),
        "--units",
        "mm",
        "--out",
        &p("trial.npz"),
    ]);
    assert!(e.contains("ring of 3 points"), "{e}");
    assert!(
        e.contains("registered into the arm's base frame of `br2`"),
        "{e}"
    );
    let rec = MarkerRecording::read_npz(&d("trial.npz")).unwrap();
    assert_eq!(rec.len(), 6);
    for (f, g) in rec.frames.iter().zip(&trial) {
        for i in 0..3 {
            assert!((f.position[i] - g.position[i]).max_abs() < 1e-9);
            assert!((f.lab_from_material[i] - g.lab_from_material[i]).max_abs() < 1e-9);
        }
    }
    let e = run_ok(&[
        "reconstruct",
        &p("trial.npz"),
        "--solver",
        "lm-full",
        "--out",
        &p("rec.npz"),
    ]);
    assert!(e.contains("6 frames (6 reconstructed)"), "{e}");
    // the raw poses kept in the file, registered again with the map
    run_ok(&[
        "reconstruct",
        &p("trial.npz"),
        "--map",
        &p("markers.toml"),
        "--solver",
        "lm-full",
        "--out",
        &p("rec2.npz"),
    ]);
    let a = fastrod_io::Reconstruction::read_npz(&d("rec.npz")).unwrap();
    let b = fastrod_io::Reconstruction::read_npz(&d("rec2.npz")).unwrap();
    assert_eq!(a.frames[3].posture, b.frames[3].posture);

    // an output that would replace an input is refused
    let o = fastrod(&[
        "import",
        &p("trial.csv"),
        "--map",
        &p("markers.toml"),
        "--out",
        &p("trial.csv"),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("would replace the input"),
        "{}",
        stderr(&o)
    );
    assert!(Path::new(&d("trial.csv")).exists());
}

#[test]
fn an_uncalibrated_rest_map_imports_raw_poses_and_says_what_next() {
    let arm = Arm::preset("br2").unwrap();
    let rig = Rig::new();
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let p = |n: &str| d(n).display().to_string();
    let map = MAP.replace(
        "source = \"given\"\nrotation = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]\ntranslation = [-0.5, 0.0, 1.0]",
        "source = \"rest\"",
    );
    assert!(map.contains("\"rest\""));
    std::fs::write(d("markers.toml"), map).unwrap();
    let rest = MarkerFrame::exact(&arm, arm.rest_strain());
    std::fs::write(d("rest.csv"), rig.export(&vec![rest; 3])).unwrap();
    let e = run_ok(&[
        "import",
        &p("rest.csv"),
        "--map",
        &p("markers.toml"),
        "--units",
        "mm",
        "--out",
        &p("rest.npz"),
    ]);
    assert!(
        e.contains("not registered") && e.contains("fastrod calibrate"),
        "{e}"
    );
    let o = fastrod(&["reconstruct", &p("rest.npz"), "--solver", "lm-full"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("raw motion-capture poses only"),
        "{}",
        stderr(&o)
    );
    // calibrate from the imported file, then reconstruct it through the map
    let e = run_ok(&["calibrate", &p("rest.npz"), "--map", &p("markers.toml")]);
    assert!(e.contains("world → base fitted from rest"), "{e}");
    let e = run_ok(&[
        "reconstruct",
        &p("rest.npz"),
        "--map",
        &p("markers.toml"),
        "--solver",
        "lm-full",
        "--out",
        &p("r.npz"),
    ]);
    assert!(e.contains("3 frames (3 reconstructed)"), "{e}");
    let r = fastrod_io::Reconstruction::read_npz(&d("r.npz")).unwrap();
    // the rest frames register onto the straight arm: the tip hangs L below the base
    let tip = r.frames[0].posture.tip();
    assert!(
        (tip - Vec3::new(0.0, 0.0, -arm.length())).norm() < 1e-6,
        "{tip:?}"
    );
}
