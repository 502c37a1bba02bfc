//! Architecture invariants a machine can check (ARCHITECTURE.md, "Architecture invariants"):
//! the math crates know nothing of serde, TOML, files or plots, the layers depend only
//! downward, the facade without its `cli` feature compiles no command-line dependency, no
//! crate embeds a file from outside itself, and every publishable crate packages. Checked
//! with `cargo tree` and `cargo package --list`, the way rust-analyzer's CI does.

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

/// What the facade must not pull in without its default `cli` feature (a planner's build).
const FACADE_FORBIDDEN: &[&str] = &["towfleet-cli", "clap", "plotters", "serde_json"];

/// The crates that are published (each must package).
const PUBLISHED: &[&str] = &[
    "towfleet-dynamics",
    "towfleet-graph",
    "towfleet-task",
    "towfleet-sim",
    "towfleet-cli",
    "towfleet",
];

/// Whether `krate`'s normal dependency graph (with `extra` flags) contains `dep`.
fn depends(cargo: &str, krate: &str, dep: &str, extra: &[&str]) -> Result<bool> {
    let out = Command::new(cargo)
        .args(["tree", "--quiet", "-e", "normal", "-p", krate])
        .args(extra)
        .args(["-i", dep])
        .output()
        .with_context(|| format!("cargo tree -p {krate} -i {dep}"))?;
    // `cargo tree -i X` prints X's reverse dependencies when X is in the graph, and fails
    // ("did not match any packages") when it is not: the failure is the success case.
    Ok(out.status.success() && !out.stdout.is_empty())
}

pub(crate) fn run() -> Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut failures = Vec::new();
    for &(krate, dep, why) in FORBIDDEN {
        if depends(&cargo, krate, dep, &[])? {
            failures.push(format!("{krate} depends on {dep}: {why}"));
        }
    }
    for dep in FACADE_FORBIDDEN {
        if depends(&cargo, "towfleet", dep, &["--no-default-features"])? {
            failures.push(format!(
                "towfleet (default-features = false) depends on {dep}: a planner linking the library must not compile the command line"
            ));
        }
    }
    for krate in PUBLISHED {
        let out = Command::new(&cargo)
            .args(["package", "--list", "--allow-dirty", "--quiet", "-p", krate])
            .output()
            .with_context(|| format!("cargo package --list -p {krate}"))?;
        if !out.status.success() {
            failures.push(format!(
                "cargo package --list -p {krate} fails: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
    }
    // No crate embeds a file from outside its own directory.
    for entry in std::fs::read_dir("crates").context("reading crates/")? {
        let root = entry?.path();
        if root.is_dir() {
            embedded_paths(&root, &root, &mut failures)?;
        }
    }
    // Every Rust file opens with a `//!` doc.
    for dir in ["crates", "xtask", "python"] {
        walk(std::path::Path::new(dir), &mut failures)?;
    }
    if failures.is_empty() {
        eprintln!(
            "tidy: {} dependency rules, the lean facade, {} packages, in-crate embeds and file docs hold",
            FORBIDDEN.len(),
            PUBLISHED.len()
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

/// Every `include_str!`/`include_bytes!` under `dir` must name a file inside crate `root`.
fn embedded_paths(
    root: &std::path::Path,
    dir: &std::path::Path,
    failures: &mut Vec<String>,
) -> Result<()> {
    let root_abs = std::fs::canonicalize(root)?;
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n == "target") {
                continue;
            }
            embedded_paths(root, &path, failures)?;
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path)?;
            for mac in ["include_str!(\"", "include_bytes!(\""] {
                let mut rest = text.as_str();
                while let Some(at) = rest.find(mac) {
                    rest = &rest[at + mac.len()..];
                    let Some(end) = rest.find('"') else { break };
                    let rel = &rest[..end];
                    let file_dir = path.parent().unwrap_or(std::path::Path::new("."));
                    // Lexically resolve `..` (the file may not exist; that is the compiler's
                    // error, not tidy's) and follow no symlinks: the path must stay in the crate.
                    let mut resolved = std::fs::canonicalize(file_dir)?;
                    for part in std::path::Path::new(rel).components() {
                        match part {
                            std::path::Component::ParentDir => {
                                resolved.pop();
                            }
                            std::path::Component::Normal(p) => resolved.push(p),
                            _ => {}
                        }
                    }
                    if !resolved.starts_with(&root_abs) {
                        failures.push(format!(
                            "{} embeds {rel}, outside its crate {}",
                            path.display(),
                            root.display()
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}
