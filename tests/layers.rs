//! The layers point one way: every crate of the workspace depends (normal dependencies,
//! what `cargo tree -e normal` shows) only on crates of the layers below it, read from
//! `cargo metadata`.
//!
//! ```text
//! layer 0   fastrod-core                          mathematics, the guess trait
//! layer 1   fastrod-io                            files, figures
//! layer 2   fastrod-sim  fastrod-learn  fastrod-solve   algorithms, side by side
//! above     fastrod (facade + CLI), and any other crate (a live node, a viewer, bindings)
//! ```
//! A crate above the algorithms may depend on any of them; none of the layers may depend
//! on a crate above it, or on one of its own layer.

use std::collections::BTreeMap;
use std::process::Command;

/// The layer of each library crate.
const LAYERS: &[(&str, u32)] = &[
    ("fastrod-core", 0),
    ("fastrod-io", 1),
    ("fastrod-sim", 2),
    ("fastrod-learn", 2),
    ("fastrod-solve", 2),
];

#[test]
fn no_crate_depends_sideways_or_upwards() {
    let cargo = option_env!("CARGO").unwrap_or("cargo");
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml");
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
            "--manifest-path",
            manifest,
        ])
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let metadata: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let packages = metadata["packages"].as_array().expect("packages");
    let members: Vec<&str> = packages
        .iter()
        .map(|p| p["name"].as_str().expect("a name"))
        .collect();
    let layer: BTreeMap<&str, u32> = LAYERS.iter().copied().collect();
    for (name, _) in LAYERS {
        assert!(members.contains(name), "{name} is not in the workspace");
    }
    let mut checked = 0;
    for p in packages {
        let name = p["name"].as_str().expect("a name");
        let normal: Vec<&str> = p["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null()) // normal (not dev, not build)
            .map(|d| d["name"].as_str().expect("a name"))
            .filter(|d| members.contains(d))
            .collect();
        let Some(&own) = layer.get(name) else {
            continue; // above the layers: anything below
        };
        for dep in normal {
            match layer.get(dep) {
                Some(&l) if l < own => {}
                Some(&l) => panic!(
                    "{name} (layer {own}) depends on {dep} (layer {l}): a crate may depend only on layers below it"
                ),
                None => panic!("{name} (layer {own}) depends on {dep}, a crate above the layers"),
            }
            checked += 1;
        }
    }
    // core ← io ← learn, solve; core ← sim
    assert!(checked >= 6, "only {checked} dependencies checked");
}
