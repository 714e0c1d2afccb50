//! What the command-line tests share: running the `fastrod` binary and reading its output.
#![allow(dead_code)] // each test file uses its own part

use std::process::{Command, Output};

/// Runs the `fastrod` binary built for these tests with `args`.
pub fn fastrod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fastrod"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Output bytes as text (lossy).
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A run's standard error as text.
pub fn stderr(o: &Output) -> String {
    text(&o.stderr)
}
