//! README.md runs as written (its shell blocks; `tests/readme.rs` checks its Rust
//! example): every block fenced ```` ```sh ```` is run verbatim, in order, with bash in one
//! fresh temporary folder, with the `fastrod` binary built for these tests
//! first on the PATH (`CARGO_BIN_EXE_fastrod`: cargo builds it before the tests, so nothing
//! here runs cargo). Blocks fenced ```` ```sh no-run ```` (cargo commands, long jobs) and any
//! other fence are not run.
//!
//! This is the slowest test of the suite (its step-by-step block simulates the full BR2
//! protocol and trains the network on 1e5 samples, as a user would: about two minutes on 2
//! cores), because that block is what the README promises.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// The bodies of the README's ```` ```sh ```` blocks, in order, with their first line
/// number.
fn shell_blocks(readme: &str) -> Vec<(usize, String)> {
    let mut blocks = Vec::new();
    let mut current: Option<(usize, String)> = None;
    for (i, line) in readme.lines().enumerate() {
        match &mut current {
            None => {
                if line.trim_end() == "```sh" {
                    current = Some((i + 2, String::new()));
                }
            }
            Some((_, body)) => {
                if line.trim_end() == "```" {
                    blocks.push(current.take().expect("in a block"));
                } else {
                    body.push_str(line);
                    body.push('\n');
                }
            }
        }
    }
    assert!(current.is_none(), "README.md has an unclosed ```sh block");
    blocks
}

#[test]
fn fences_are_told_apart() {
    let text = "a\n```sh\necho 1\n```\n```sh no-run\ncargo test\n```\n```text\nx\n```\n```sh\necho 2\n```\n";
    let b = shell_blocks(text);
    assert_eq!(b, [(3, "echo 1\n".into()), (12, "echo 2\n".into())]);
}

#[test]
fn the_readme_runs_as_written() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let blocks = shell_blocks(&readme);
    assert!(
        blocks.len() >= 2,
        "README.md has fewer ```sh blocks than expected"
    );
    let bin = Path::new(env!("CARGO_BIN_EXE_fastrod"));
    let bin_dir = bin.parent().unwrap();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let dir = tempfile::tempdir().unwrap();
    let all = Instant::now();
    for (line, body) in &blocks {
        let start = Instant::now();
        let out = Command::new("bash")
            .args(["-euo", "pipefail", "-c", body])
            .current_dir(dir.path())
            .env("PATH", &path)
            .output()
            .expect("bash runs");
        let took = start.elapsed().as_secs_f64();
        eprintln!("README.md block at line {line}: {took:.1} s");
        assert!(
            out.status.success(),
            "README.md block at line {line} failed ({}):\n--- block ---\n{body}--- stdout ---\n{}\n--- stderr ---\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    eprintln!(
        "README.md: {} blocks ran in {:.1} s",
        blocks.len(),
        all.elapsed().as_secs_f64()
    );
    // the step-by-step block wrote distinct files (no command overwrote another's output)
    for f in [
        "dataset.npz",
        "heldout.npz",
        "basis.npz",
        "training.npz",
        "model.fastrod",
        "recording.npz",
        "nn-map.npz",
        "nn.npz",
        "lm.npz",
        "lm-full.npz",
        "fb.npz",
        "bench.csv",
        "rest.npz",
        "rest-posture.npz",
    ] {
        assert!(
            dir.path().join(f).is_file(),
            "README.md's commands did not write {f}"
        );
    }
    let solvers: Vec<String> = ["nn-map", "nn", "lm", "lm-full", "fb"]
        .iter()
        .map(|f| {
            fastrod_io::Reconstruction::read_npz(&dir.path().join(format!("{f}.npz")))
                .unwrap()
                .solver
        })
        .collect();
    assert_eq!(solvers, ["nn+map", "nn", "lm", "lm-full", "fb"]);
}
