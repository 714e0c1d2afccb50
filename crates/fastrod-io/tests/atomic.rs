//! Safe files: a writer killed in the middle of a file (SIGKILL, no chance to clean up)
//! leaves nothing in the output folder, and an older file of the same name intact.
//!
//! The writer is this test binary itself, started again as a child process that runs only
//! `child_writer` (which does nothing unless the parent set `FASTROD_ATOMIC_CHILD_DIR`).

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use fastrod_io::npz::NpzOut;

const CHILD_DIR: &str = "FASTROD_ATOMIC_CHILD_DIR";

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// In the child: writes `out.npz` member after member, forever, saying when it has
/// started (the parent kills it then).
#[test]
fn child_writer() {
    let Ok(dir) = std::env::var(CHILD_DIR) else {
        return;
    };
    let mut out = NpzOut::create(&Path::new(&dir).join("out.npz"), false).unwrap();
    let block = vec![1.5_f64; 1 << 17];
    out.f64("first", &[block.len()], block.clone()).unwrap();
    println!("WRITING");
    std::io::stdout().flush().unwrap();
    for i in 0.. {
        out.f64(&format!("a{i}"), &[block.len()], block.clone())
            .unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn kill_mid_write(dir: &Path) {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_writer", "--nocapture", "--test-threads=1"])
        .env(CHILD_DIR, dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let started = lines.any(|l| l.is_ok_and(|l| l.contains("WRITING")));
    assert!(started, "the child never started writing");
    // several more megabytes into the file
    std::thread::sleep(Duration::from_millis(150));
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success());
}

#[test]
fn a_killed_writer_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    kill_mid_write(dir.path());
    assert_eq!(names(dir.path()), Vec::<String>::new());
}

#[test]
fn a_killed_writer_leaves_the_older_file_intact() {
    let dir = tempfile::tempdir().unwrap();
    let old = dir.path().join("out.npz");
    let mut out = NpzOut::create(&old, false).unwrap();
    out.f64("x", &[2], vec![1.0, 2.0]).unwrap();
    out.finish().unwrap();
    let before = std::fs::read(&old).unwrap();
    kill_mid_write(dir.path());
    assert_eq!(names(dir.path()), ["out.npz"]);
    assert_eq!(std::fs::read(&old).unwrap(), before);
}
