//! The page and the snapshots without a browser: what the page carries (decoded here as the
//! page decodes it), its size for a long trajectory, the snapshots' pixels, and bad input.

mod common;

use common::{br2, changed_pixels, drawn_pixels, read_png, trajectory};
use fastrod_core::Arm;
use fastrod_io::npz::NpzOut;
use fastrod_view::{
    FileKind, LayerRole, PageData, Scene, SnapshotOptions, ViewError, html_page, read_page,
    write_html, write_snapshot,
};
use serde_json::Value;

fn scene(frames: usize, elements: usize) -> Scene {
    let arm = br2(elements);
    let (_, rec, est) = trajectory(&arm, frames, 30.0, 0.5);
    let mut s = Scene::new("test <view> & co");
    s.add_recording("rec.npz", rec).unwrap();
    s.add_reconstruction("est.npz", est).unwrap();
    s
}

/// The page's description and its arrays, decoded as `viewer.js` decodes them.
fn decode(page: &str) -> (Value, PageData) {
    let data = read_page(page).unwrap();
    (data.meta.clone(), data)
}

fn array(_meta: &Value, data: &PageData, name: &str) -> Vec<f64> {
    data.arrays
        .get(name)
        .unwrap_or_else(|| panic!("no array {name}"))
        .clone()
}

#[test]
fn the_page_carries_every_layer_within_its_stated_precision() {
    let s = scene(40, 30);
    let (page, summary) = html_page(&s).unwrap();
    assert!(page.starts_with("<!doctype html>"));
    assert!(page.contains("<title>test &lt;view&gt; &amp; co — fastrod view</title>"));
    // self-contained: nothing is fetched from anywhere
    for needle in ["http://", "https://", "src=", "href=", "@import"] {
        assert!(!page.contains(needle), "the page refers to `{needle}`");
    }
    let (meta, raw) = decode(&page);
    assert!(summary.raw_bytes > summary.compressed_bytes);
    assert_eq!(meta["frames"], 40);
    let layers = meta["layers"].as_array().unwrap();
    let roles: Vec<&str> = layers.iter().map(|l| l["role"].as_str().unwrap()).collect();
    assert_eq!(roles, ["markers", "truth", "estimate"]);
    assert_eq!(meta["reference"], 1);
    let resolution = meta["precision"]["position_m"].as_f64().unwrap();
    assert!(resolution < 5e-6, "positions kept to {resolution} m");
    let close = |a: &[f64], b: &[f64], tol: f64, what: &str| {
        assert_eq!(a.len(), b.len(), "{what}");
        let worst = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst <= tol, "{what}: off by {worst:.3e} > {tol:.3e}");
    };
    for (i, l) in s.layers().iter().enumerate() {
        if let Some(track) = &l.arm {
            let x = array(&meta, &raw, layers[i]["position"].as_str().unwrap());
            let want: Vec<f64> = track
                .postures
                .iter()
                .flat_map(|p| p.position.iter().flat_map(|v| v.0))
                .collect();
            close(&x, &want, resolution * (1.0 + 1e-9), "positions");
            // directors: the 12-bit quaternions give back every frame to 1e-3
            let q = array(&meta, &raw, layers[i]["quaternion"].as_str().unwrap());
            let n = track.arm.elements();
            let sampled: Vec<usize> =
                serde_json::from_value(layers[i]["arm"]["director_elements"].clone()).unwrap();
            assert_eq!(
                (sampled.len(), sampled[0], sampled[sampled.len() - 1]),
                (n.min(33), 0, n - 1)
            );
            for (t, p) in track.postures.iter().enumerate() {
                for (si, &k) in sampled.iter().enumerate() {
                    let r = &p.lab_from_material[k];
                    let o = 4 * (t * sampled.len() + si);
                    let norm = (q[o] * q[o]
                        + q[o + 1] * q[o + 1]
                        + q[o + 2] * q[o + 2]
                        + q[o + 3] * q[o + 3])
                        .sqrt();
                    let [w, x, y, z] = [
                        q[o] / norm,
                        q[o + 1] / norm,
                        q[o + 2] / norm,
                        q[o + 3] / norm,
                    ];
                    let d1 = [
                        1.0 - 2.0 * (y * y + z * z),
                        2.0 * (x * y + w * z),
                        2.0 * (x * z - w * y),
                    ];
                    let gap = (fastrod_core::Vec3(d1) - r.column(0)).max_abs();
                    assert!(gap < 1e-3, "d1 of element {k}, frame {t}: off by {gap:e}");
                }
            }
            // strains, per component, to their own step
            for c in ["kappa1", "kappa2", "kappa3"] {
                let v = array(&meta, &raw, layers[i]["strain"][c].as_str().unwrap());
                let comp = fastrod_core::StrainComponent::from_name(c).unwrap();
                let want: Vec<f64> = track
                    .strains
                    .iter()
                    .flat_map(|st| (0..n - 1).map(move |j| st.get(comp, j)))
                    .collect();
                let span = want.iter().fold(0.0f64, |m, v| m.max(v.abs())) * 2.0;
                close(&v, &want, span / 8188.0 + 1e-12, c);
            }
        }
        if let Some(m) = &l.markers {
            let x = array(
                &meta,
                &raw,
                layers[i]["markers"]["position"].as_str().unwrap(),
            );
            let want: Vec<f64> = m
                .frames
                .iter()
                .flat_map(|f| f.position.iter().flat_map(|v| v.0))
                .collect();
            close(&x, &want, resolution * (1.0 + 1e-9), "marker positions");
        }
    }
    // the estimate's errors: e_t as in the file, centreline error against the truth
    let e = array(&meta, &raw, layers[2]["error"].as_str().unwrap());
    let want = s.layers()[2].error.clone().unwrap();
    close(
        &e,
        &want,
        1e-6 * want.iter().fold(0.0f64, |a, b| a.max(*b)),
        "e_t",
    );
    let ce = array(&meta, &raw, layers[2]["centreline_error"].as_str().unwrap());
    let want = s.centreline_error(2).unwrap().mean;
    assert!(
        want.iter().all(|v| *v > 1e-4),
        "an offset of 0.5 1/m moves the arm"
    );
    close(&ce, &want, 1e-7, "centreline error");
}

/// The size target: a 100-element arm over 10 000 frames (markers, truth and estimate).
#[test]
fn a_long_trajectory_stays_a_few_megabytes() {
    let s = scene(10_000, 100);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.html");
    let started = std::time::Instant::now();
    let summary = write_html(&s, &path).unwrap();
    let wall = started.elapsed().as_secs_f64();
    let on_disk = std::fs::metadata(&path).unwrap().len() as usize;
    assert_eq!(on_disk, summary.bytes);
    eprintln!(
        "100 elements × 10 000 frames, 3 layers: page {:.2} MB (arrays {:.1} MB raw → {:.2} MB deflated), written in {wall:.2} s",
        summary.bytes as f64 / 1e6,
        summary.raw_bytes as f64 / 1e6,
        summary.compressed_bytes as f64 / 1e6
    );
    // two arms of 101 nodes, 33 frames and 3 × 99 strains each per frame, and markers:
    // 14.7 million numbers
    let values: u64 = read_page(&std::fs::read_to_string(&path).unwrap())
        .unwrap()
        .arrays
        .values()
        .map(|a| a.len() as u64)
        .sum();
    assert!(values > 14_000_000, "{values} numbers");
    assert!(
        summary.bytes < 7_000_000,
        "the page is {} bytes",
        summary.bytes
    );
}

#[test]
fn snapshots_draw_the_arm_in_png_and_svg() {
    let s = scene(60, 40);
    let dir = tempfile::tempdir().unwrap();
    let keep = std::env::var_os("FASTROD_KEEP_PLOT").map(std::path::PathBuf::from);
    let base = keep.as_deref().unwrap_or(dir.path());
    let png = base.join("snapshot.png");
    let opts = SnapshotOptions {
        frames: Some(vec![5, 30, 59]),
        ..SnapshotOptions::default()
    };
    write_snapshot(&s, &png, &opts).unwrap();
    let (w, h, rgba) = read_png(&png);
    assert_eq!((w, h), (1200, 900));
    let (drawn, distinct) = drawn_pixels(&rgba, 30);
    assert!(
        drawn > 20_000 && distinct > 50,
        "{drawn} pixels drawn in {distinct} colours"
    );
    // the estimate's tube, in (shades of) its palette blue
    let blue = rgba
        .chunks(4)
        .filter(|p| p[2] > 120 && p[2] as i32 - p[0] as i32 > 60 && p[1] > 60)
        .count();
    assert!(blue > 5_000, "only {blue} pixels of the arm's blue");
    // another frame, another picture
    let other = base.join("snapshot_other.png");
    write_snapshot(
        &s,
        &other,
        &SnapshotOptions {
            frames: Some(vec![10]),
            ..SnapshotOptions::default()
        },
    )
    .unwrap();
    let (_, _, rgba2) = read_png(&other);
    assert!(changed_pixels(&rgba, &rgba2, 30) > 10_000);
    let svg = base.join("snapshot.svg");
    write_snapshot(&s, &svg, &opts).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<svg") && text.matches("<polygon").count() > 100);
    assert!(text.contains("t = 1.00 s"), "the instants are labelled");
}

#[test]
fn bad_input_gets_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let arm = br2(20);
    // a file of another kind: a strain basis
    let basis = dir.path().join("basis.npz");
    let mut out = NpzOut::create(&basis, false).unwrap();
    out.f64("mean", &[3], vec![0.0; 3]).unwrap();
    out.f64("components", &[3, 3], vec![0.0; 9]).unwrap();
    out.finish().unwrap();
    let e = FileKind::of_file(&basis).unwrap_err();
    assert!(matches!(e, ViewError::UnknownKind { .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("`components`, `mean`") && msg.contains("marker recording"),
        "{msg}"
    );
    // not an archive at all
    let text = dir.path().join("notes.npz");
    std::fs::write(&text, "hello").unwrap();
    let msg = Scene::default()
        .add_file(&text, None)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("not a .npz archive"), "{msg}");
    // a missing file
    let msg = Scene::default()
        .add_file(&dir.path().join("nope.npz"), None)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("nope.npz"), "{msg}");

    let (ds, rec, est) = trajectory(&arm, 20, 30.0, 0.2);
    // frames of different trajectories
    let (_, _, short) = trajectory(&arm, 15, 30.0, 0.2);
    let mut s = Scene::new("x");
    s.add_recording("rec.npz", rec.clone()).unwrap();
    let msg = s
        .add_reconstruction("short.npz", short)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("`short.npz` has 15 frames but `rec.npz` has 20"),
        "{msg}"
    );
    let (_, _, slow) = trajectory(&arm, 20, 10.0, 0.2);
    let msg = s
        .add_reconstruction("slow.npz", slow)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("frame 1 is at t = 0.1 s in `slow.npz`"),
        "{msg}"
    );
    // a reconstruction on another grid than the truth it is compared with
    let other = br2(10);
    let (_, _, coarse) = trajectory(&other, 20, 30.0, 0.2);
    let msg = s
        .add_reconstruction("coarse.npz", coarse)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("10 elements") && msg.contains("20"), "{msg}");
    // markers where the reconstruction's arm has none
    let moved = arm.with_markers(vec![0.05, 0.1, 0.288]).unwrap();
    let (_, _, mut est_moved) = trajectory(&moved, 20, 30.0, 0.2);
    est_moved.arm = moved;
    let msg = s
        .add_reconstruction("moved.npz", est_moved)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("marker 0 sits at s = 0.096 m in the recording but at s = 0.05 m"),
        "{msg}"
    );
    s.add_reconstruction("est.npz", est).unwrap();
    s.add_dataset("ds.npz", ds).unwrap();
    assert_eq!(s.layers().len(), 4);
    assert_eq!(s.reference(), Some(1));
    // frames out of range
    let msg = write_snapshot(
        &s,
        &dir.path().join("f.png"),
        &SnapshotOptions {
            frames: Some(vec![3, 20]),
            ..SnapshotOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        msg,
        "frame 20 is out of range: the view has 20 frames (0 to 19)"
    );
    let msg = write_snapshot(&s, &dir.path().join("f.jpg"), &SnapshotOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains(".png or .svg"), "{msg}");
    // ground truth without an arm to draw it on
    let mut bare = rec.clone();
    bare.arm = None;
    let msg = Scene::new("x")
        .add_recording("bare.npz", bare.clone())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("--arm"), "{msg}");
    let mut s = Scene::new("x");
    s.set_default_arm(Some(arm.clone()));
    s.add_recording("bare.npz", bare).unwrap();
    // nothing to show
    assert!(matches!(
        html_page(&Scene::new("x")),
        Err(ViewError::NoLayers)
    ));
    // a file without frames
    let mut empty = rec;
    empty.time.clear();
    empty.frames.clear();
    empty.truth = Some(vec![]);
    let msg = Scene::new("x")
        .add_recording("empty.npz", empty)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("no frames"), "{msg}");
}

#[test]
fn occluded_markers_and_markers_alone_make_a_page() {
    let arm = br2(20);
    let (_, mut rec, _) = trajectory(&arm, 30, 30.0, 0.0);
    for f in rec.frames.iter_mut().skip(5).take(10) {
        f.valid[1] = false;
        f.position[1] = fastrod_core::Vec3::new(f64::NAN, f64::NAN, f64::NAN);
    }
    rec.truth = None;
    rec.arm = None;
    let mut s = Scene::new("markers only");
    s.add_recording("rec.npz", rec.clone()).unwrap();
    assert_eq!(s.layers().len(), 1);
    assert_eq!(s.layers()[0].role, LayerRole::Markers);
    let (page, _) = html_page(&s).unwrap();
    let (meta, raw) = decode(&page);
    let v = array(
        &meta,
        &raw,
        meta["layers"][0]["markers"]["valid"].as_str().unwrap(),
    );
    assert_eq!(v.len(), 90);
    assert_eq!(v.iter().filter(|b| **b == 0.0).count(), 10);
    // the seen markers are where they were, the occluded ones decode to finite values
    let x = array(
        &meta,
        &raw,
        meta["layers"][0]["markers"]["position"].as_str().unwrap(),
    );
    assert!(x.iter().all(|v| v.is_finite()));
    let r = meta["precision"]["position_m"].as_f64().unwrap();
    assert!((x[3 * 3 * 20] - rec.frames[20].position[0][0]).abs() <= r * 1.01);
    // a snapshot of markers alone
    let dir = tempfile::tempdir().unwrap();
    write_snapshot(&s, &dir.path().join("m.png"), &SnapshotOptions::default()).unwrap();
    let _ = Arm::preset("br2").unwrap();
}

#[test]
#[ignore = "writes $FASTROD_VIEW_OUT/long.html for measurements"]
fn write_long_page() {
    let s = scene(10_000, 100);
    let out = std::path::PathBuf::from(std::env::var("FASTROD_VIEW_OUT").unwrap());
    eprintln!("{}", write_html(&s, &out.join("long.html")).unwrap());
}
