//! `cargo xtask`: developer tasks that orchestrate cargo (plain `cargo test` and `cargo bench`
//! keep working without it).
//!
//! - `cargo xtask ci`: the checks of `.ci/run`: fmt check, clippy with warnings denied, the
//!   tests, doc build with warnings denied, and `tidy` (`.ci/run` also runs the main job).
//! - `cargo xtask tidy`: machine-checked architecture invariants (see ARCHITECTURE.md).
//! - `cargo xtask proptest [CASES]`: the property tests in release mode with many more cases
//!   (default 20000 per property).
//! - `cargo xtask bench [--quick]`: the criterion benches and the workloads, written to
//!   docs/benchmarks.md.
//! - `cargo xtask instructions [--baseline BIN]`: instruction counts of the workloads
//!   under callgrind, against another binary's in the same run; written to docs/benchmarks.md.
//! - `cargo xtask baseline [--pairs P] [--check]`: towfleet against the numpy/scipy baseline
//!   of `large` (xtask/baselines/), interleaved pairs on one thread each; its section of
//!   docs/benchmarks.md.

mod baseline;
mod bench;
mod instructions;
mod tidy;

use std::process::Command;

use anyhow::{Context, Result, bail};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("ci") => ci(),
        Some("tidy") => tidy::run(),
        Some("proptest") => proptest(args.get(1).map(String::as_str)),
        Some("bench") => bench::run(args.iter().any(|a| a == "--quick")),
        Some("baseline") => {
            let pairs = match args.iter().position(|a| a == "--pairs") {
                None => baseline::PAIRS,
                Some(i) => match args.get(i + 1).and_then(|p| p.parse::<usize>().ok()) {
                    Some(p) if p > 0 => p,
                    _ => bail!("--pairs needs a positive integer"),
                },
            };
            if let Some(other) = args[1..].iter().enumerate().find_map(|(k, a)| {
                let value = k > 0 && args[k] == "--pairs";
                (!value && a != "--pairs" && a != "--check").then_some(a)
            }) {
                bail!("unknown argument {other:?} (expected --pairs P, --check)");
            }
            baseline::run(pairs, args.iter().any(|a| a == "--check"))
        }
        Some("instructions") => {
            let baseline = match args.get(1).map(String::as_str) {
                None => None,
                Some("--baseline") => match args.get(2) {
                    Some(b) => Some(b.as_str()),
                    None => bail!("--baseline needs the path of a towfleet binary"),
                },
                Some(other) => bail!("unknown argument {other:?} (expected --baseline BIN)"),
            };
            instructions::run(baseline)
        }
        _ => {
            eprintln!(
                "usage: cargo xtask <ci | tidy | proptest [CASES] | bench [--quick] | \
                 instructions [--baseline BIN] | baseline [--pairs P] [--check]>"
            );
            bail!("unknown or missing subcommand")
        }
    }
}

/// Runs `cargo` with `args` (and extra environment), failing on a non-zero exit.
pub(crate) fn cargo(args: &[&str], env: &[(&str, &str)]) -> Result<()> {
    eprintln!("$ cargo {}", args.join(" "));
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(args)
        .envs(env.iter().copied())
        .status()
        .with_context(|| format!("running cargo {}", args.join(" ")))?;
    if !status.success() {
        bail!("cargo {} failed ({status})", args.join(" "));
    }
    Ok(())
}

fn ci() -> Result<()> {
    cargo(&["fmt", "--all", "--", "--check"], &[])?;
    cargo(
        &[
            "clippy",
            "--workspace",
            "--all-targets",
            "--",
            "-D",
            "warnings",
        ],
        &[],
    )?;
    cargo(&["test", "--workspace"], &[])?;
    cargo(
        &["doc", "--workspace", "--no-deps"],
        &[("RUSTDOCFLAGS", "-D warnings")],
    )?;
    tidy::run()
}

fn proptest(cases: Option<&str>) -> Result<()> {
    let cases = cases.unwrap_or("20000");
    if cases.parse::<u32>().is_err() {
        bail!("CASES must be a positive integer, got {cases:?}");
    }
    // The property suites: the task layer's algebra (null-space orthogonality, Moore–Penrose,
    // priority), the graph layer's incidence algebra and potentials, the vehicle layer's energy,
    // and the config loader's mutation suite (a longer fuzzing session).
    for (package, test) in [
        ("towfleet-task", "properties"),
        ("towfleet-graph", "properties"),
        ("towfleet-graph", "potentials"),
        ("towfleet-dynamics", "model"),
        ("towfleet-dynamics", "guidance"),
        ("towfleet-sim", "fuzz"),
    ] {
        cargo(
            &["test", "--release", "-p", package, "--test", test],
            &[("PROPTEST_CASES", cases)],
        )?;
    }
    Ok(())
}
