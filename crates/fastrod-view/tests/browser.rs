//! The page in a real headless browser: the system's Chromium driven by Playwright
//! (`tests/browser/check.mjs`, playwright-core from npm, no browser download). Skipped with
//! a message when Chromium, Node.js or playwright-core is missing — unless
//! `FASTROD_REQUIRE_BROWSER=1` (as `.ci/run` sets), when a missing tool fails the test.
//!
//! Set up: `apt-get install chromium` and `npm ci --prefix crates/fastrod-view/tests/browser`.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{br2, changed_pixels, drawn_pixels, read_png, trajectory};
use fastrod_view::{Scene, write_html};
use serde_json::Value;

fn driver_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/browser")
}

/// The browser to drive, or why the test cannot run.
fn tools() -> Result<PathBuf, String> {
    let chromium = std::env::var_os("FASTROD_CHROMIUM")
        .map(PathBuf::from)
        .or_else(|| {
            [
                "/usr/bin/chromium",
                "/usr/bin/chromium-browser",
                "/usr/bin/google-chrome",
            ]
            .iter()
            .map(PathBuf::from)
            .find(|p| p.exists())
        })
        .filter(|p| p.exists())
        .ok_or("no Chromium (apt-get install chromium, or set FASTROD_CHROMIUM)")?;
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        return Err("no Node.js (`node` is not on the PATH)".into());
    }
    if !driver_dir()
        .join("node_modules/playwright-core/package.json")
        .exists()
    {
        return Err(format!(
            "no playwright-core (npm ci --prefix {})",
            driver_dir().display()
        ));
    }
    Ok(chromium)
}

/// The browser, or `None` after saying why the test is skipped.
fn browser_or_skip(test: &str) -> Option<PathBuf> {
    match tools() {
        Ok(c) => Some(c),
        Err(why) if std::env::var_os("FASTROD_REQUIRE_BROWSER").is_some() => {
            panic!("{test}: FASTROD_REQUIRE_BROWSER is set but {why}")
        }
        Err(why) => {
            // straight to the terminal: the harness hides what a passing test prints
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), "skipped {test}: {why}");
            None
        }
    }
}

fn run_driver(chromium: &Path, args: &[&str]) -> String {
    let out = Command::new("node")
        .arg(driver_dir().join("check.mjs"))
        .args(args)
        .env("FASTROD_CHROMIUM", chromium)
        .output()
        .expect("node runs");
    assert!(
        out.status.success(),
        "the browser driver failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn the_page_works_in_a_real_browser() {
    let Some(chromium) = browser_or_skip("the_page_works_in_a_real_browser") else {
        return;
    };
    // the BR2 demo's shape: 100 elements, 3 s at 30 Hz, markers, truth and an estimate
    let arm = br2(100);
    let (_, rec, est) = trajectory(&arm, 91, 30.0, 1.5);
    let mut scene = Scene::new("browser test");
    scene.add_recording("recording.npz", rec).unwrap();
    scene.add_reconstruction("reconstruction.npz", est).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let keep = std::env::var_os("FASTROD_KEEP_PLOT").map(PathBuf::from);
    let base = keep.as_deref().unwrap_or(dir.path());
    let page = base.join("view.html");
    let summary = write_html(&scene, &page).unwrap();
    let shots = base.join("browser");
    run_driver(
        &chromium,
        &[page.to_str().unwrap(), shots.to_str().unwrap()],
    );
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(shots.join("report.json")).unwrap()).unwrap();
    eprintln!(
        "{summary}: opened in {:.0} ms (in the page; {} ms from navigation to ready)",
        report["openMs"].as_f64().unwrap(),
        report["wall_ms"]
    );
    assert!(
        report["error"].is_null(),
        "the page reported: {}",
        report["error"]
    );
    assert_eq!(
        report["console_errors"],
        serde_json::json!([]),
        "console errors"
    );
    assert_eq!(report["frames"], 91);
    let steps = &report["steps"];
    let png = |name: &str| read_png(Path::new(steps[name]["gl"].as_str().unwrap())).2;
    let first = png("first");
    let (drawn, colours) = drawn_pixels(&first, 12);
    let total = first.len() / 4;
    assert!(
        drawn > total / 50 && colours > 100,
        "the canvas looks blank: {drawn} of {total} pixels drawn, {colours} colours"
    );
    // the timeline moved by the mouse: another frame, another picture
    let moved = steps["timeline"]["frame"].as_u64().unwrap();
    assert!(
        (60..=80).contains(&moved),
        "the click at 80 % went to frame {moved}"
    );
    let timeline = png("timeline");
    let changed = changed_pixels(&first, &timeline, 12);
    assert!(
        changed > total / 200,
        "moving the timeline changed only {changed} pixels"
    );
    // orbit and zoom move the camera
    let orbit = png("orbit");
    assert!(
        changed_pixels(&timeline, &orbit, 12) > total / 100,
        "orbiting did not change the view"
    );
    assert!(
        changed_pixels(&orbit, &png("zoom"), 12) > total / 100,
        "zooming did not change the view"
    );
    // keys, buttons, play
    assert_eq!(
        steps["keys"]["frame"], 2,
        "two presses of → from the first frame"
    );
    assert_eq!(steps["next"]["frame"], 3, "the next-frame button");
    let played = steps["play"]["frame"].as_u64().unwrap();
    assert!(
        played > 3,
        "playing for 0.7 s did not advance (frame {played})"
    );
    // hiding a layer in the legend hides it
    assert_eq!(steps["legend"]["boxes"], 3);
    let before = read_png(Path::new(steps["legend"]["before"].as_str().unwrap())).2;
    let after = read_png(Path::new(steps["legend"]["after"].as_str().unwrap())).2;
    assert!(
        changed_pixels(&before, &after, 12) > total / 200,
        "the legend toggle did nothing"
    );
    // what the page decoded is what the files hold, to the stated precision
    let resolution = summary.position_resolution * (1.0 + 1e-9);
    let probes = report["probes"].as_array().unwrap();
    assert_eq!(probes.len(), 2, "truth and estimate");
    for p in probes {
        let layer = &scene.layers()[p["layer"].as_u64().unwrap() as usize];
        let postures = &layer.arm.as_ref().unwrap().postures;
        for (key, frame) in [("frame0", 0), ("last", 90)] {
            let got: Vec<f64> = serde_json::from_value(p[key].clone()).unwrap();
            let want: Vec<f64> = postures[frame].position.iter().flat_map(|v| v.0).collect();
            assert_eq!(got.len(), want.len());
            let worst = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= resolution,
                "{}: frame {frame} off by {worst:e} m",
                layer.name
            );
        }
    }
}

/// The size target in the browser: 100 elements × 10 000 frames, three layers.
#[test]
fn a_long_trajectory_opens_in_a_real_browser() {
    let Some(chromium) = browser_or_skip("a_long_trajectory_opens_in_a_real_browser") else {
        return;
    };
    let arm = br2(100);
    let (_, rec, est) = trajectory(&arm, 10_000, 30.0, 0.5);
    let mut scene = Scene::new("10 000 frames");
    scene.add_recording("recording.npz", rec).unwrap();
    scene.add_reconstruction("reconstruction.npz", est).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("long.html");
    let summary = write_html(&scene, &page).unwrap();
    let out = run_driver(&chromium, &["--measure", page.to_str().unwrap(), "1"]);
    let report: Value = serde_json::from_str(out.trim()).unwrap();
    for run in report["runs"].as_array().unwrap() {
        assert_eq!(run["errors"], serde_json::json!([]), "console errors");
        let open = run["open_ms"].as_f64().unwrap();
        assert!(open.is_finite() && open > 0.0, "the page did not get ready");
        eprintln!(
            "{summary}: opened in {open:.0} ms in the page ({} ms from navigation to ready); {}",
            run["wall_ms"], run["timings"]
        );
    }
}

/// Pages of other shapes open without errors and draw something: the octopus arm (six strains,
/// tapered), markers alone (no arm), a single frame, and y drawn up.
#[test]
fn other_pages_open_cleanly() {
    let Some(chromium) = browser_or_skip("other_pages_open_cleanly") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let keep = std::env::var_os("FASTROD_KEEP_PLOT").map(PathBuf::from);
    let dir = keep.as_deref().unwrap_or(tmp.path());
    let octopus = fastrod_core::Arm::preset("octopus").unwrap();
    let (ds, _, est) = trajectory(&octopus, 40, 30.0, 0.5);
    let mut a = Scene::new("octopus");
    a.add_dataset("ds.npz", ds).unwrap();
    a.add_reconstruction("est.npz", est).unwrap();
    let (_, mut rec, _) = trajectory(&br2(30), 20, 30.0, 0.0);
    rec.truth = None;
    rec.arm = None;
    let mut b = Scene::new("markers alone");
    b.add_recording("rec.npz", rec).unwrap();
    let (_, rec, est) = trajectory(&br2(30), 1, 30.0, 0.3);
    let mut c = Scene::new("one frame");
    c.add_recording("rec.npz", rec).unwrap();
    c.add_reconstruction("est.npz", est).unwrap();
    c.set_up_axis(1);
    let names = ["octopus", "markers", "single"];
    let pages: Vec<String> = [a, b, c]
        .iter()
        .zip(names)
        .map(|(scene, name)| {
            let page = dir.join(format!("{name}.html"));
            write_html(scene, &page).unwrap();
            page.display().to_string()
        })
        .collect();
    // one browser for the three; the driver fails on a console error or an error a page
    // reports
    let mut args = vec!["--screenshots"];
    args.extend(pages.iter().map(String::as_str));
    run_driver(&chromium, &args);
    for name in names {
        let (_, _, rgba) = read_png(&dir.join(format!("{name}.png")));
        let (drawn, colours) = drawn_pixels(&rgba, 12);
        assert!(
            drawn > rgba.len() / 4 / 50 && colours > 50,
            "{name}: {drawn} pixels in {colours} colours"
        );
    }
}
