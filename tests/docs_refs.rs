//! The documentation is self-contained: every `docs/<file>.md` reference in the `--help`
//! output of every command and in the sources (code docs, tests, README, docs) names a file
//! of the repository's `docs/`, and a cited section (`§4`, `§3.6`) is a heading of that
//! file. No reference points to documents outside the repository (`conventions §6`,
//! `models.md`, `../shared/…`) any more.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The `--help` text of `fastrod` and of every subcommand, recursively.
fn all_help() -> String {
    fn help(path: &[String], out: &mut String) {
        let mut args: Vec<String> = path.to_vec();
        args.push("--help".into());
        let o = Command::new(env!("CARGO_BIN_EXE_fastrod"))
            .args(&args)
            .output()
            .expect("the binary runs");
        assert!(o.status.success(), "fastrod {args:?} failed");
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        out.push_str(&text);
        // the subcommands listed under "Commands:"
        let mut in_commands = false;
        for line in text.lines() {
            if line.starts_with("Commands:") {
                in_commands = true;
                continue;
            }
            if in_commands {
                if !line.starts_with("  ") {
                    in_commands = false;
                    continue;
                }
                let name = line.split_whitespace().next().unwrap_or("");
                if !name.is_empty() && name != "help" {
                    let mut p = path.to_vec();
                    p.push(name.to_string());
                    help(&p, out);
                }
            }
        }
    }
    let mut out = String::new();
    help(&[], &mut out);
    out
}

/// The text files of the repository that carry references.
fn sources() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                if name != "target"
                    && name != "node_modules"
                    && !name.starts_with('.')
                    && name != "data"
                {
                    walk(&p, out);
                }
            } else if name.ends_with(".rs") || name.ends_with(".md") || name.ends_with(".toml") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    for d in ["crates", "tests", "docs"] {
        walk(&root().join(d), &mut out);
    }
    out.push(root().join("README.md"));
    out
}

/// `(file, sections)` of every `docs/x.md` reference in `text`, with `§N` or `§N.M` that
/// follow it (`§3.2, §3.4`, `§3.2–3.4`: each start).
fn references(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("docs/") {
        let tail = &rest[i + 5..];
        let name: String = tail
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-' || *c == '.')
            .collect();
        rest = &tail[name.len()..];
        let Some(file) = name
            .strip_suffix('.')
            .or(Some(&name))
            .filter(|n| n.ends_with(".md"))
        else {
            continue;
        };
        // sections right after the name: ` §4`, ` §3.6, §3.8`
        let mut sections = Vec::new();
        let mut after = rest;
        loop {
            let t = after.trim_start_matches([' ', ',', '\n', '/', '`']);
            let Some(s) = t.strip_prefix('§') else { break };
            let num: String = s
                .trim_start()
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let num = num.trim_end_matches('.').to_string();
            if num.is_empty() {
                break;
            }
            let skip = s.len() - s.trim_start().len() + num.len();
            after = &s[skip..];
            sections.push(num);
            // a range `§3.2–3.4`: its end is a section too
            if let Some(r) = after.strip_prefix('–') {
                let end: String = r
                    .chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.')
                    .collect();
                if !end.is_empty() {
                    sections.push(end.trim_end_matches('.').to_string());
                    after = &r[end.len()..];
                }
            }
        }
        out.push((file.to_string(), sections));
    }
    out
}

/// Whether `doc` has a heading for section `n` (`## 4. …`, `### 3.6 …`).
fn has_section(doc: &str, n: &str) -> bool {
    doc.lines().any(|l| {
        let t = l.trim_start_matches('#');
        l.starts_with('#')
            && (t.trim_start().starts_with(&format!("{n}. "))
                || t.trim_start().starts_with(&format!("{n} ")))
    })
}

fn check(text: &str, where_: &str, seen: &mut BTreeSet<String>, problems: &mut Vec<String>) {
    for (file, sections) in references(text) {
        let path = root().join("docs").join(&file);
        let Ok(doc) = std::fs::read_to_string(&path) else {
            problems.push(format!("{where_}: docs/{file} does not exist"));
            continue;
        };
        seen.insert(file.clone());
        for s in sections {
            if !has_section(&doc, &s) {
                problems.push(format!("{where_}: docs/{file} has no section §{s}"));
            }
        }
    }
    // references to documents users do not have
    for stale in [
        "conventions §",
        "`conventions.md`",
        "(conventions.md",
        "`models.md`",
        "(models.md",
        "shared/",
        "design.md",
        "style.md",
    ] {
        for (i, line) in text.lines().enumerate() {
            if line.replace("docs/", "DOCS:").contains(stale) {
                problems.push(format!(
                    "{where_}:{}: `{stale}` is not in the repository's docs/: {}",
                    i + 1,
                    line.trim()
                ));
            }
        }
    }
}

#[test]
fn the_reference_parser_reads_sections() {
    let r = references(
        "see docs/conventions.md §4 and (docs/models.md §3.2, §3.4; x) and docs/markers.md.",
    );
    assert_eq!(
        r,
        [
            ("conventions.md".into(), vec!["4".into()]),
            ("models.md".into(), vec!["3.2".into(), "3.4".into()]),
            ("markers.md".into(), vec![]),
        ]
    );
    let r = references("(docs/conventions.md §1–2)");
    assert_eq!(r[0].1, ["1", "2"]);
    assert!(has_section("# t\n## 4. Energy\n### 3.6 Actuators\n", "4"));
    assert!(has_section("### 3.6 Actuators\n", "3.6"));
    assert!(!has_section("## 4. Energy\n", "3"));
}

#[test]
fn every_docs_reference_resolves() {
    let mut seen = BTreeSet::new();
    let mut problems = Vec::new();
    let help = all_help();
    assert!(
        help.contains("docs/"),
        "--help refers to no docs/ file at all"
    );
    check(&help, "--help", &mut seen, &mut problems);
    for f in sources() {
        if f.ends_with("docs_refs.rs") {
            continue; // this file quotes the stale forms it looks for
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let shown = f.strip_prefix(root()).unwrap_or(&f).display().to_string();
        check(&text, &shown, &mut seen, &mut problems);
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    for must in ["conventions.md", "models.md", "markers.md"] {
        assert!(seen.contains(must), "nothing refers to docs/{must}");
    }
}
