//! Architecture invariants a machine can check (ARCHITECTURE.md, "Architecture invariants"):
//! the math crates know nothing of serde, TOML, files or plots, and the layers depend only
//! downward. Checked with `cargo tree`, the way rust-analyzer's CI does.

use std::process::Command;

use anyhow::{Context, Result, bail};

/// (crate, dependency it must not have, why).
const FORBIDDEN: &[(&str, &str, &str)] = &[
    (
        "towfleet-dynamics",
        "serde",
        "math crates know nothing of serialization",
    ),
    (
        "towfleet-dynamics",
        "toml",
        "math crates know nothing of TOML",
    ),
    (
        "towfleet-dynamics",
        "towfleet-graph",
        "the vehicle layer does not know the graph layer",
    ),
    (
        "towfleet-dynamics",
        "towfleet-task",
        "the vehicle layer does not know the task layer",
    ),
    (
        "towfleet-graph",
        "serde",
        "math crates know nothing of serialization",
    ),
    ("towfleet-graph", "toml", "math crates know nothing of TOML"),
    (
        "towfleet-graph",
        "towfleet-dynamics",
        "the graph layer does not know vehicles",
    ),
    (
        "towfleet-graph",
        "towfleet-task",
        "the graph layer does not know tasks",
    ),
    (
        "towfleet-task",
        "serde",
        "math crates know nothing of serialization",
    ),
    ("towfleet-task", "toml", "math crates know nothing of TOML"),
    (
        "towfleet-task",
        "towfleet-dynamics",
        "the task layer does not know vehicle models",
    ),
    (
        "towfleet-task",
        "towfleet-graph",
        "the task layer does not know the graph layer",
    ),
    (
        "towfleet-sim",
        "plotters",
        "the simulation writes no files and draws no plots",
    ),
    (
        "towfleet-sim",
        "clap",
        "the simulation is a library, not a command line",
    ),
];

pub(crate) fn run() -> Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut failures = Vec::new();
    for &(krate, dep, why) in FORBIDDEN {
        let out = Command::new(&cargo)
            .args(["tree", "--quiet", "-e", "normal", "-p", krate, "-i", dep])
            .output()
            .with_context(|| format!("cargo tree -p {krate} -i {dep}"))?;
        // `cargo tree -i X` prints X's reverse dependencies when X is in the graph, and fails
        // ("did not match any packages") when it is not: the failure is the success case.
        let found = out.status.success() && !out.stdout.is_empty();
        if found {
            failures.push(format!("{krate} depends on {dep}: {why}"));
        }
    }
    // Every Rust file opens with a `//!` doc.
    for dir in ["crates", "xtask"] {
        walk(std::path::Path::new(dir), &mut failures)?;
    }
    if failures.is_empty() {
        eprintln!(
            "tidy: {} dependency rules and file docs hold",
            FORBIDDEN.len()
        );
        Ok(())
    } else {
        for f in &failures {
            eprintln!("tidy: {f}");
        }
        bail!("{} tidy check(s) failed", failures.len())
    }
}

fn walk(dir: &std::path::Path, failures: &mut Vec<String>) -> Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n == "target") {
                continue;
            }
            walk(&path, failures)?;
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path)?;
            if !text.trim_start().starts_with("//!") {
                failures.push(format!("{} has no //! doc at the top", path.display()));
            }
        }
    }
    Ok(())
}
