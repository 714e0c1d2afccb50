//! Import of motion-capture exports, on small files written here for the tests: one
//! synthetic scene (a bent BR2 arm seen through a known world transform and known ring
//! offsets) exported as plain CSV, Motive CSV, Vicon Nexus CSV and C3D; units, occlusion
//! (blank fields, NaN, missing rows, C3D residual −1), rings fitted from labelled points
//! with their residual, truncated files and wrong columns.
#![allow(clippy::needless_range_loop)] // frames and markers are indexed as the files are

use std::fmt::Write as _;
use std::path::Path;

use fastrod_core::{Arm, MarkerFrame, Pose, Strain, Vec3, so3};
use fastrod_io::import::{self, Format, ImportOptions, LengthUnit, QuaternionOrder};
use fastrod_io::{MarkerMap, MocapRecording, Registration};

const FRAMES: usize = 5;
const NAMES: [&str; 3] = ["ring1", "ring2", "tip"];

/// The scene: the arm's marker poses per frame (base frame), the world transform and
/// the ring offsets, and the template of labelled points of each ring (body frame).
struct Scene {
    arm: Arm,
    truth: Vec<MarkerFrame>,
    base_from_world: Pose,
    offsets: Vec<Pose>,
    template: Vec<Vec3>,
}

fn pose(phi: [f64; 3], x: [f64; 3]) -> Pose {
    Pose {
        lab_from_material: so3::exp(Vec3(phi)),
        position: Vec3(x),
    }
}

fn scene() -> Scene {
    let arm = Arm::preset("br2").unwrap();
    let truth = (0..FRAMES)
        .map(|t| {
            let mut s: Strain = arm.rest_strain().clone();
            for k in &mut s.kappa {
                *k = Vec3::new(0.5 * t as f64, -0.3 * t as f64, 0.2);
            }
            MarkerFrame::exact(&arm, &s)
        })
        .collect();
    Scene {
        arm,
        truth,
        base_from_world: pose([0.2, -0.4, 1.1], [0.3, 0.8, 1.2]),
        offsets: vec![
            pose([0.3, -0.2, 1.4], [0.002, -0.004, 0.001]),
            pose([-1.1, 0.4, 0.2], [-0.003, 0.001, -0.002]),
            pose([0.05, 0.5, -0.7], [0.0, 0.0, 0.0]),
        ],
        template: vec![
            Vec3::new(0.015, 0.0, 0.0),
            Vec3::new(-0.0075, 0.013, 0.001),
            Vec3::new(-0.0075, -0.013, -0.001),
        ],
    }
}

impl Scene {
    /// `world_from_body` of marker `i` in frame `t`.
    fn body(&self, t: usize, i: usize) -> Pose {
        let f = &self.truth[t];
        let material = Pose {
            lab_from_material: f.lab_from_material[i],
            position: f.position[i],
        };
        self.base_from_world
            .inverse()
            .compose(&material)
            .compose(&self.offsets[i].inverse())
    }

    /// World positions of the tip ring's labelled points in frame `t`.
    fn points(&self, t: usize) -> Vec<Vec3> {
        let b = self.body(t, 2);
        self.template
            .iter()
            .map(|p| b.transform_point(*p))
            .collect()
    }

    /// The map: rings 1–2 tracked bodies, the tip a ring of points with its template.
    fn map(&self) -> MarkerMap {
        let names: Vec<String> = NAMES.iter().map(|s| s.to_string()).collect();
        let mut map = MarkerMap::for_arm(&self.arm, &names, self.base_from_world);
        for (m, o) in map.markers.iter_mut().zip(&self.offsets) {
            m.body_from_material = *o;
        }
        map.markers[2].points = vec!["tip_a".into(), "tip_b".into(), "tip_c".into()];
        map.markers[2].template = self.template.clone();
        map
    }
}

fn quaternion(r: &fastrod_core::Mat3) -> [f64; 4] {
    // Shepperd's method, for the test files only
    let m = &r.0;
    let tr = m[0][0] + m[1][1] + m[2][2];
    if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            0.25 * s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
            (m[1][0] - m[0][1]) / s,
        ]
    }
}

/// Occlusions of the tracked rings: (frame, ring).
const OCCLUDED: [(usize, usize); 2] = [(2, 1), (3, 0)];

/// A plain CSV export in `unit` (1.0 = m, 1000.0 = mm); ring 2 of frame 2 blank, ring 1
/// of frame 3 NaN, point `tip_b` of frame 4 missing.
fn plain_csv(sc: &Scene, unit: f64, order: Option<QuaternionOrder>) -> String {
    let mut s = match order {
        None => "frame,time,marker,x,y,z,qx,qy,qz,qw\n".to_string(),
        Some(_) => "frame,time,marker,x,y,z,q0,q1,q2,q3\n".to_string(),
    };
    for t in 0..FRAMES {
        for i in 0..2 {
            let b = sc.body(t, i);
            let q = quaternion(&b.lab_from_material);
            let q = match order {
                Some(QuaternionOrder::Wxyz) => [q[3], q[0], q[1], q[2]],
                _ => q,
            };
            let x = b.position * unit;
            if (t, i) == OCCLUDED[0] {
                writeln!(s, "{t},{:?},{},,,,,,,", t as f64 * 0.01, NAMES[i]).unwrap();
            } else if (t, i) == OCCLUDED[1] {
                writeln!(
                    s,
                    "{t},{:?},{},NaN,NaN,NaN,NaN,NaN,NaN,NaN",
                    t as f64 * 0.01,
                    NAMES[i]
                )
                .unwrap();
            } else {
                writeln!(
                    s,
                    "{t},{:?},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
                    t as f64 * 0.01,
                    NAMES[i],
                    x[0],
                    x[1],
                    x[2],
                    q[0],
                    q[1],
                    q[2],
                    q[3]
                )
                .unwrap();
            }
        }
        for (j, p) in sc.points(t).iter().enumerate() {
            if t == 4 && j == 1 {
                continue;
            }
            let p = *p * unit;
            writeln!(
                s,
                "{t},{:?},tip_{},{:?},{:?},{:?},,,,",
                t as f64 * 0.01,
                ["a", "b", "c"][j],
                p[0],
                p[1],
                p[2]
            )
            .unwrap();
        }
    }
    s
}

fn motive_csv(sc: &Scene) -> String {
    let mut s = String::from(
        "Format Version,1.23,Take Name,test,Capture Frame Rate,100.000000,Export Frame Rate,100.000000,Total Exported Frames,5,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n",
    );
    let mut kind = String::from(",");
    let mut name = String::from(",");
    let mut id = String::from(",");
    let mut qty = String::from(",");
    let mut comp = String::from("Frame,Time (Seconds)");
    for (i, n) in NAMES[..2].iter().enumerate() {
        for (q, c) in [
            ("Rotation", "X"),
            ("Rotation", "Y"),
            ("Rotation", "Z"),
            ("Rotation", "W"),
            ("Position", "X"),
            ("Position", "Y"),
            ("Position", "Z"),
            ("Mean Marker Error", ""),
        ] {
            write!(kind, ",Rigid Body").unwrap();
            write!(name, ",{n}").unwrap();
            write!(id, ",{}", i + 1).unwrap();
            write!(qty, ",{q}").unwrap();
            write!(comp, ",{c}").unwrap();
        }
    }
    for (j, n) in ["tip_a", "tip_b", "tip_c"].iter().enumerate() {
        for c in ["X", "Y", "Z"] {
            write!(kind, ",Marker").unwrap();
            write!(name, ",{n}").unwrap();
            write!(id, ",{}", 10 + j).unwrap();
            write!(qty, ",Position").unwrap();
            write!(comp, ",{c}").unwrap();
        }
    }
    for row in [kind, name, id, qty, comp] {
        s.push_str(&row);
        s.push('\n');
    }
    for t in 0..FRAMES {
        write!(s, "{t},{:?}", t as f64 * 0.01).unwrap();
        for i in 0..2 {
            if OCCLUDED.contains(&(t, i)) {
                s.push_str(",,,,,,,,");
                continue;
            }
            let b = sc.body(t, i);
            let q = quaternion(&b.lab_from_material);
            let x = b.position * 1000.0;
            write!(
                s,
                ",{:?},{:?},{:?},{:?},{:?},{:?},{:?},0.0001",
                q[0], q[1], q[2], q[3], x[0], x[1], x[2]
            )
            .unwrap();
        }
        for (j, p) in sc.points(t).iter().enumerate() {
            if t == 4 && j == 1 {
                s.push_str(",,,");
                continue;
            }
            let p = *p * 1000.0;
            write!(s, ",{:?},{:?},{:?}", p[0], p[1], p[2]).unwrap();
        }
        s.push('\n');
    }
    s
}

fn vicon_csv(sc: &Scene) -> String {
    let mut s = String::from("Segments\n100\n,");
    for n in &NAMES[..2] {
        write!(s, ",arm:{n},,,,,").unwrap();
    }
    s.push_str("\nFrame,Sub Frame");
    for _ in 0..2 {
        s.push_str(",RX,RY,RZ,TX,TY,TZ");
    }
    s.push_str("\n,");
    for _ in 0..2 {
        s.push_str(",deg,deg,deg,mm,mm,mm");
    }
    s.push('\n');
    for t in 0..FRAMES {
        write!(s, "{},0", t + 1).unwrap();
        for i in 0..2 {
            if OCCLUDED.contains(&(t, i)) {
                s.push_str(",,,,,,");
                continue;
            }
            let b = sc.body(t, i);
            let a = so3::log(&b.lab_from_material) * (180.0 / std::f64::consts::PI);
            let x = b.position * 1000.0;
            write!(
                s,
                ",{:?},{:?},{:?},{:?},{:?},{:?}",
                a[0], a[1], a[2], x[0], x[1], x[2]
            )
            .unwrap();
        }
        s.push('\n');
    }
    s.push_str("\nTrajectories\n100\n,,arm:tip_a,,,arm:tip_b,,,arm:tip_c,,\nFrame,Sub Frame,X,Y,Z,X,Y,Z,X,Y,Z\n,,mm,mm,mm,mm,mm,mm,mm,mm,mm\n");
    for t in 0..FRAMES {
        write!(s, "{},0", t + 1).unwrap();
        for (j, p) in sc.points(t).iter().enumerate() {
            if t == 4 && j == 1 {
                s.push_str(",,,");
                continue;
            }
            let p = *p * 1000.0;
            write!(s, ",{:?},{:?},{:?}", p[0], p[1], p[2]).unwrap();
        }
        s.push('\n');
    }
    s
}

/// A C3D file (float data, Intel byte order) of labelled points in `units`, written byte
/// by byte after the C3D User Guide: a 512-byte header, parameter blocks (group `POINT`
/// with `USED`, `SCALE`, `RATE`, `FRAMES`, `UNITS`, `LABELS`), then per frame and point
/// `x, y, z` and a residual word, −1 for an invalid sample.
fn c3d_bytes(labels: &[&str], frames: &[Vec<Option<[f32; 3]>>], rate: f32, units: &str) -> Vec<u8> {
    fn record(p: &mut Vec<u8>, name: &str, group: i8, body: &[u8], last: bool) {
        p.push(name.len() as u8);
        p.push(group as u8);
        p.extend_from_slice(name.as_bytes());
        let offset: u16 = if last { 0 } else { (2 + body.len() + 1) as u16 };
        p.extend_from_slice(&offset.to_le_bytes());
        p.extend_from_slice(body);
        p.push(0); // no description
    }
    fn param(kind: i8, dims: &[u8], data: &[u8]) -> Vec<u8> {
        let mut b = vec![kind as u8, dims.len() as u8];
        b.extend_from_slice(dims);
        b.extend_from_slice(data);
        b
    }
    let n = labels.len();
    let t = frames.len();
    let mut p = vec![0x01, 0x50, 0, 0x54];
    // group POINT (id 1): a group record has no type byte; its offset covers the
    // description length byte
    p.push(5);
    p.push((-1i8) as u8);
    p.extend_from_slice(b"POINT");
    p.extend_from_slice(&3u16.to_le_bytes());
    p.push(0);
    record(
        &mut p,
        "USED",
        1,
        &param(2, &[], &(n as i16).to_le_bytes()),
        false,
    );
    record(
        &mut p,
        "SCALE",
        1,
        &param(4, &[], &(-1.0f32).to_le_bytes()),
        false,
    );
    record(
        &mut p,
        "RATE",
        1,
        &param(4, &[], &rate.to_le_bytes()),
        false,
    );
    record(
        &mut p,
        "FRAMES",
        1,
        &param(2, &[], &(t as i16).to_le_bytes()),
        false,
    );
    record(
        &mut p,
        "UNITS",
        1,
        &param(-1, &[units.len() as u8], units.as_bytes()),
        false,
    );
    let width = 8;
    let mut text = Vec::new();
    for l in labels {
        let mut b = l.as_bytes().to_vec();
        b.resize(width, b' ');
        text.extend_from_slice(&b);
    }
    record(
        &mut p,
        "LABELS",
        1,
        &param(-1, &[width as u8, n as u8], &text),
        true,
    );
    let blocks = p.len().div_ceil(512);
    p[2] = blocks as u8;
    p.resize(blocks * 512, 0);
    let data_start = (2 + blocks) as u16;
    let mut h = vec![0u8; 512];
    h[0] = 2;
    h[1] = 0x50;
    h[2..4].copy_from_slice(&(n as u16).to_le_bytes());
    h[6..8].copy_from_slice(&1u16.to_le_bytes());
    h[8..10].copy_from_slice(&(t as u16).to_le_bytes());
    h[12..16].copy_from_slice(&(-1.0f32).to_le_bytes());
    h[16..18].copy_from_slice(&data_start.to_le_bytes());
    h[20..24].copy_from_slice(&rate.to_le_bytes());
    let mut out = h;
    out.extend_from_slice(&p);
    for f in frames {
        for s in f {
            let (x, r) = match s {
                Some(x) => (*x, 0.0f32),
                None => ([0.0; 3], -1.0),
            };
            for v in x {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&r.to_le_bytes());
        }
    }
    let len = out.len().div_ceil(512) * 512;
    out.resize(len, 0);
    out
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn plain_csv_in_metres_and_millimetres_and_both_quaternion_orders() {
    let sc = scene();
    let dir = tempfile::tempdir().unwrap();
    let m = write(dir.path(), "m.csv", &plain_csv(&sc, 1.0, None));
    check_lenient(&sc, &m, Format::Csv, &ImportOptions::default(), 1e-12);
    let mm = write(dir.path(), "mm.csv", &plain_csv(&sc, 1000.0, None));
    let in_mm = ImportOptions {
        units: Some(LengthUnit::Millimetre),
        ..ImportOptions::default()
    };
    check_lenient(&sc, &mm, Format::Csv, &in_mm, 1e-12);
    // read as metres, the millimetre file puts the arm a thousand times too far
    let cap = import::read(&mm, Format::Csv, &ImportOptions::default()).unwrap();
    let mocap = MocapRecording::from_capture(&cap, &sc.map(), None).unwrap();
    assert!(mocap.frames[0].position[0].norm() > 100.0);
    for order in [QuaternionOrder::Xyzw, QuaternionOrder::Wxyz] {
        let p = write(dir.path(), "q.csv", &plain_csv(&sc, 1.0, Some(order)));
        let opts = ImportOptions {
            quaternion_order: Some(order),
            ..ImportOptions::default()
        };
        check_lenient(&sc, &p, Format::Csv, &opts, 1e-12);
        let e = import::read(&p, Format::Csv, &ImportOptions::default()).unwrap_err();
        assert!(e.to_string().contains("--quaternion-order"), "{e}");
    }
}

#[test]
fn frame_4_sees_two_of_three_tip_points() {
    // a ring needs 3 of its points: with 2 seen it would be occluded; this scene's
    // frame 4 misses tip_b, so the tip is occluded there
    let sc = scene();
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "m.csv", &plain_csv(&sc, 1.0, None));
    let cap = import::read(&p, Format::Csv, &ImportOptions::default()).unwrap();
    let mocap = MocapRecording::from_capture(&cap, &sc.map(), None).unwrap();
    assert!(!mocap.frames[4].valid[2]);
    assert!(mocap.fit_residual[4][2].is_nan());
}

#[test]
fn motive_vicon_and_c3d_exports() {
    let sc = scene();
    let dir = tempfile::tempdir().unwrap();
    let opts = ImportOptions::default();
    let p = write(dir.path(), "take.csv", &motive_csv(&sc));
    assert_eq!(import::detect(&p), Some(Format::MotiveCsv));
    check_lenient(&sc, &p, Format::MotiveCsv, &opts, 1e-12);
    let p = write(dir.path(), "trial.csv", &vicon_csv(&sc));
    assert_eq!(import::detect(&p), Some(Format::ViconCsv));
    check_lenient(&sc, &p, Format::ViconCsv, &opts, 1e-12);
    // C3D: every ring from three labelled points (float32, millimetres)
    let labels = [
        "r1_a", "r1_b", "r1_c", "r2_a", "r2_b", "r2_c", "tip_a", "tip_b", "tip_c",
    ];
    let frames: Vec<Vec<Option<[f32; 3]>>> = (0..FRAMES)
        .map(|t| {
            (0..3)
                .flat_map(|i| {
                    let b = sc.body(t, i);
                    sc.template
                        .iter()
                        .enumerate()
                        .map(move |(j, p)| {
                            let x = b.transform_point(*p) * 1000.0;
                            let hidden =
                                (t == 2 && i == 1 && j == 0) || (t == 4 && i == 2 && j == 1);
                            (!hidden).then(|| [x[0] as f32, x[1] as f32, x[2] as f32])
                        })
                        .collect::<Vec<_>>()
                })
                .collect()
        })
        .collect();
    let p = dir.path().join("trial.c3d");
    std::fs::write(&p, c3d_bytes(&labels, &frames, 100.0, "mm")).unwrap();
    assert_eq!(import::detect(&p), Some(Format::C3d));
    let cap = import::read(&p, Format::C3d, &opts).unwrap();
    assert_eq!(cap.len(), FRAMES);
    assert!((cap.time[1] - 0.01).abs() < 1e-12);
    let mut map = sc.map();
    for (i, m) in map.markers.iter_mut().enumerate() {
        m.points = labels[3 * i..3 * i + 3]
            .iter()
            .map(|s| s.to_string())
            .collect();
        m.template = sc.template.clone();
    }
    let mocap = MocapRecording::from_capture(&cap, &map, None).unwrap();
    let rec = mocap.register(&map, "map.toml", None).unwrap();
    for t in 0..FRAMES {
        for i in 0..3 {
            let hidden = (t, i) == (2, 1) || (t, i) == (4, 2);
            assert_eq!(rec.frames[t].valid[i], !hidden, "c3d frame {t} marker {i}");
            if !hidden {
                // float32 millimetres: ~1e-8 m
                let dx = (rec.frames[t].position[i] - sc.truth[t].position[i]).max_abs();
                assert!(dx < 1e-6, "{dx}");
                assert!(mocap.fit_residual[t][i] < 1e-6);
            }
        }
    }
    // truncated C3D: the data cut short
    let mut bytes = c3d_bytes(&labels, &frames, 100.0, "mm");
    bytes.truncate(bytes.len() - 512);
    std::fs::write(&p, &bytes).unwrap();
    let e = import::read(&p, Format::C3d, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated"), "{e}");
    // a C3D cut inside its parameters
    std::fs::write(&p, &bytes[..700]).unwrap();
    let e = import::read(&p, Format::C3d, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("C3D"), "{e}");
    // a CSV given as C3D
    let csv = write(dir.path(), "notc3d.c3d", "frame,time,marker,x,y,z\n");
    let e = import::read(&csv, Format::C3d, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a C3D file"), "{e}");
}

/// Imports `path` and checks every visible marker against the scene to `tol`, and the
/// occlusions: the tracked rings' of [`OCCLUDED`], and the tip ring in frame 4, where
/// only 2 of its 3 points are seen.
fn check_lenient(sc: &Scene, path: &Path, format: Format, options: &ImportOptions, tol: f64) {
    let cap = import::read(path, format, options).unwrap();
    let map = sc.map();
    let mocap = MocapRecording::from_capture(&cap, &map, None).unwrap();
    let rec = mocap.register(&map, "map.toml", Some(&sc.arm)).unwrap();
    for t in 0..FRAMES {
        for i in 0..3 {
            let hidden = OCCLUDED.contains(&(t, i)) || (t, i) == (4, 2);
            assert_eq!(
                rec.frames[t].valid[i], !hidden,
                "{format} frame {t} marker {i}"
            );
            if hidden {
                continue;
            }
            let dx = (rec.frames[t].position[i] - sc.truth[t].position[i]).max_abs();
            let dr =
                (rec.frames[t].lab_from_material[i] - sc.truth[t].lab_from_material[i]).max_abs();
            assert!(
                dx < tol && dr < 1e-10,
                "{format} frame {t} marker {i}: {dx:e} {dr:e}"
            );
        }
    }
    // the ring fitted from points has a residual, round-off here
    let (max, _, n) = mocap.fit_summary().unwrap();
    assert_eq!(n, FRAMES - 1);
    assert!(max < 1e-9, "{max}");
}

#[test]
fn a_ring_from_points_reports_its_residual() {
    let sc = scene();
    let dir = tempfile::tempdir().unwrap();
    let mut text = plain_csv(&sc, 1.0, None);
    // move tip_a of frame 1 by 2 mm along z
    let p = sc.points(1)[0];
    let old = format!("1,{:?},tip_a,{:?},{:?},{:?}", 0.01, p[0], p[1], p[2]);
    let new = format!(
        "1,{:?},tip_a,{:?},{:?},{:?}",
        0.01,
        p[0],
        p[1],
        p[2] + 0.002
    );
    assert!(text.contains(&old));
    text = text.replace(&old, &new);
    let path = write(dir.path(), "moved.csv", &text);
    let cap = import::read(&path, Format::Csv, &ImportOptions::default()).unwrap();
    let mocap = MocapRecording::from_capture(&cap, &sc.map(), None).unwrap();
    let r = &mocap.fit_residual;
    assert!(r[1][2] > 3e-4 && r[1][2] < 2e-3, "{}", r[1][2]);
    assert!(r[0][2] < 1e-12 && r[3][2] < 1e-12);
    assert!(r[1][0].is_nan(), "tracked bodies have no fit residual");
    let (max, _, _) = mocap.fit_summary().unwrap();
    assert_eq!(max, r[1][2]);
}

#[test]
fn truncated_files_and_wrong_columns_are_named() {
    let sc = scene();
    let dir = tempfile::tempdir().unwrap();
    let opts = ImportOptions::default();
    let cases: Vec<(Format, String, &str)> = vec![
        {
            let t = plain_csv(&sc, 1.0, None);
            let cut = t.len() - 30;
            (Format::Csv, t[..cut].to_string(), "truncated")
        },
        (
            Format::Csv,
            plain_csv(&sc, 1.0, None).replacen("marker", "label", 1),
            "no `marker` column",
        ),
        (
            Format::Csv,
            plain_csv(&sc, 1.0, None).replacen("qw\n", "w\n", 1),
            "all four columns",
        ),
        (
            Format::MotiveCsv,
            motive_csv(&sc).replacen("Quaternion", "XYZ", 1),
            "Rotation Type = Quaternion",
        ),
        {
            let t = motive_csv(&sc);
            let cut = t.len() - 40;
            (Format::MotiveCsv, t[..cut].to_string(), "truncated")
        },
        (
            Format::MotiveCsv,
            "frame,time\n1,2\n".to_string(),
            "not a Motive CSV export",
        ),
        (
            Format::ViconCsv,
            vicon_csv(&sc).replacen(",TZ", ",TQ", 1),
            "lacks one of the columns",
        ),
        {
            let t = vicon_csv(&sc);
            let cut = t.find("\nTrajectories").unwrap() - 20;
            (Format::ViconCsv, t[..cut].to_string(), "truncated")
        },
        (
            Format::ViconCsv,
            "hello\n".to_string(),
            "no `Segments` or `Trajectories`",
        ),
        (
            Format::Csv,
            plain_csv(&sc, 1.0, None).replacen(",ring1,", ",ring1,abc", 1),
            "not a number",
        ),
    ];
    for (format, text, needle) in cases {
        let p = write(dir.path(), "bad.csv", &text);
        let e = import::read(&p, format, &opts).unwrap_err().to_string();
        assert!(e.contains(needle), "{format} {needle}: {e}");
        assert!(e.contains("bad.csv"), "{e}");
    }
}

#[test]
fn names_the_capture_lacks_are_listed() {
    let sc = scene();
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "m.csv", &plain_csv(&sc, 1.0, None));
    let cap = import::read(&p, Format::Csv, &ImportOptions::default()).unwrap();
    let mut map = sc.map();
    map.markers[1].name = "ring9".into();
    let e = MocapRecording::from_capture(&cap, &map, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("ring9") && e.contains("ring1, ring2"), "{e}");
    let mut map = sc.map();
    map.markers[2].points.clear();
    map.markers[2].template.clear();
    map.markers[2].name = "tip_a".into();
    let e = MocapRecording::from_capture(&cap, &map, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("labelled point, not a pose"), "{e}");
    let mut map = sc.map();
    map.registration = Registration::RigidBody {
        name: "mount".into(),
        body_from_base: Pose::IDENTITY,
    };
    let e = MocapRecording::from_capture(&cap, &map, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("rigid body `mount`"), "{e}");
}

#[test]
fn the_import_file_round_trips_its_raw_poses() {
    let sc = scene();
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "m.csv", &plain_csv(&sc, 1.0, None));
    let cap = import::read(&p, Format::Csv, &ImportOptions::default()).unwrap();
    let map = sc.map();
    let mocap = MocapRecording::from_capture(&cap, &map, None).unwrap();
    let rec = mocap.register(&map, "map.toml", Some(&sc.arm)).unwrap();
    let out = dir.path().join("rec.npz");
    fastrod_io::write_import(&out, &mocap, &map, Some(&rec)).unwrap();
    let back = MocapRecording::read_npz(&out).unwrap();
    assert_eq!(back.names, mocap.names);
    assert_eq!(back.templates, mocap.templates);
    for (a, b) in back.frames.iter().zip(&mocap.frames) {
        assert_eq!(a.valid, b.valid);
        for i in 0..3 {
            if a.valid[i] {
                assert_eq!(a.position[i], b.position[i]);
                assert_eq!(a.lab_from_material[i], b.lab_from_material[i]);
            }
        }
    }
    let registered = fastrod_io::MarkerRecording::read_npz(&out).unwrap();
    assert_eq!(registered.frames.len(), FRAMES);
    registered.check_for(&sc.arm, "rec.npz").unwrap();
    // without registration, only raw poses: reading it as a recording says what to do
    let raw = dir.path().join("raw.npz");
    fastrod_io::write_import(&raw, &mocap, &map, None).unwrap();
    let e = fastrod_io::MarkerRecording::read_npz(&raw)
        .unwrap_err()
        .to_string();
    assert!(e.contains("raw motion-capture poses only"), "{e}");
    MocapRecording::read_npz(&raw).unwrap();
}
