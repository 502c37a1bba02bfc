//! `cargo xtask baseline [--pairs P] [--check]`: towfleet against the vectorised numpy/scipy
//! baseline of the `large` workload (xtask/baselines/large_numpy.py), timed in interleaved
//! pairs on one thread each, written to the section of docs/benchmarks.md between
//! [`BEGIN`] and the keep-end marker (which `cargo xtask bench` keeps, and refreshes by calling
//! [`section`]).
//!
//! Each pair is `towfleet bench --workload large --vehicles N --threads 1 --repeat 3` (the
//! median of 3 runs in one process: a 1,000-vehicle run lasts tens of milliseconds) followed by
//! one run of the baseline on the same N; the ratio towfleet/numpy of their vehicle-steps per
//! second is reported per pair, with the median and range over the pairs. Without a Python
//! that imports numpy and scipy the section says so and nothing is timed (not an error).
//! `--check` first runs the baseline's checks against towfleet (test_large_numpy.py: the scene
//! bit for bit, short trajectories within tolerance).
//!
//! The Python: `$TOWFLEET_PYTHON`, else the venv of the install steps (`.venv-baseline`, see
//! docs/benchmarks.md), else `python3`.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// First line of the baseline's section in docs/benchmarks.md.
pub(crate) const BEGIN: &str =
    "<!-- keep:begin numpy baseline (cargo xtask baseline; cargo xtask bench refreshes it) -->";

/// Pairs per vehicle count (default 5).
pub(crate) const PAIRS: usize = 5;

/// The vehicle counts compared.
const COUNTS: [usize; 2] = [10_000, 1_000];

/// Runs of towfleet per pair (`--repeat`, default 3).
const TOWFLEET_REPEAT: usize = 3;

const SCRIPT: &str = "xtask/baselines/large_numpy.py";
const CHECKS: &str = "xtask/baselines/test_large_numpy.py";

pub(crate) fn run(pairs: usize, check: bool) -> Result<()> {
    let python = python();
    if check {
        let Some(py) = &python else {
            bail!("--check needs a Python with numpy and scipy (see docs/benchmarks.md)");
        };
        eprintln!("$ {} {CHECKS}", py.display());
        let status = Command::new(py)
            .arg(CHECKS)
            .status()
            .with_context(|| format!("running {CHECKS}"))?;
        if !status.success() {
            bail!("the baseline's checks failed ({status})");
        }
    }
    crate::cargo(&["build", "--release", "-p", "towfleet"], &[])?;
    let text = section(pairs, python.as_deref())?;
    let path = Path::new("docs/benchmarks.md");
    let old = std::fs::read_to_string(path).unwrap_or_default();
    crate::bench::write_atomic(path, &splice(&old, &text))?;
    eprintln!("wrote the numpy baseline section of docs/benchmarks.md");
    Ok(())
}

/// The Python to run the baseline with, if one imports numpy and scipy.
pub(crate) fn python() -> Option<PathBuf> {
    let candidates = [
        std::env::var_os("TOWFLEET_PYTHON").map(PathBuf::from),
        Some(PathBuf::from(".venv-baseline/bin/python")).filter(|p| p.exists()),
        Some(PathBuf::from("python3")),
    ];
    candidates.into_iter().flatten().find(|py| {
        Command::new(py)
            .args(["-c", "import numpy, scipy"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// `old` with its baseline section replaced by `section` (appended when it has none).
pub(crate) fn splice(old: &str, section: &str) -> String {
    if let Some(start) = old.find(BEGIN)
        && let Some(len) = old[start..].find(crate::bench::KEEP_END)
    {
        let end = start + len + crate::bench::KEEP_END.len();
        return format!("{}{}{}", &old[..start], section.trim_end(), &old[end..]);
    }
    let mut s = old.trim_end().to_string();
    if !s.is_empty() {
        s.push_str("\n\n");
    }
    s.push_str(section.trim_end());
    s.push('\n');
    s
}

/// One pair's figures.
struct Pair {
    towfleet: f64,
    numpy: f64,
}

/// Measures `pairs` pairs per vehicle count with `python` (none: the section says why nothing
/// was measured) and renders the section, markers included. Expects target/release/towfleet.
pub(crate) fn section(pairs: usize, python: Option<&Path>) -> Result<String> {
    use std::fmt::Write;
    let mut s = String::new();
    writeln!(s, "{BEGIN}")?;
    writeln!(
        s,
        "## numpy/scipy baseline (`cargo xtask baseline`)\n\n\
         The `large` workload in vectorised numpy/scipy ({SCRIPT}): the same scene, generated \
         by the same seeded xorshift64* and checked bit for bit against \
         `bench::workload(\"large\", Some(N))`; the same stack, gates, tie-break, blocked turn \
         and closed-form projector, the general path's level problems solved by the same \
         incremental program vectorised over the vehicles that need one; cKDTree look-ups \
         (candidate pairs within reach + towfleet's skins, re-queried when stale) instead of grids. \
         `cargo xtask baseline --check` ({CHECKS}) fails unless the scene is bit for bit \
         towfleet's and the positions after 40 steps of 400 vehicles, 10 of 10,000 and all \
         300 of 1,000 and of 10,000 agree within 1e-9 m with the same composition paths taken (they agreed \
         to the last bit when this was written; the paths below compare the timed runs). \
         Pairs are interleaved: \
         `towfleet bench --workload large --vehicles N --threads 1 --repeat {TOWFLEET_REPEAT}` \
         (the median of {TOWFLEET_REPEAT} runs in one process), then \
         `{} {SCRIPT} --vehicles N` (one run); both time the stepping loop only, on one \
         thread each. The ratio is towfleet's vehicle-steps/s over numpy's.\n",
        python.map_or_else(|| "python3".into(), |p| p.display().to_string())
    )?;
    let Some(py) = python else {
        writeln!(
            s,
            "Not measured: no Python that imports numpy and scipy was found \
             (`$TOWFLEET_PYTHON`, `.venv-baseline/bin/python`, `python3`); see the install \
             steps below.\n"
        )?;
        install_steps(&mut s)?;
        writeln!(s, "{}", crate::bench::KEEP_END)?;
        return Ok(s);
    };
    let versions = run_json(
        Command::new(py).args([
            "-c",
            "import json, sys, numpy, scipy; print(json.dumps({'python': sys.version.split()[0], \
             'numpy': numpy.__version__, 'scipy': scipy.__version__}))",
        ]),
        "python versions",
    )?;
    let pairs = pairs.max(1);
    let mut results: Vec<(usize, Vec<Pair>, Value, Value)> = Vec::new();
    for n in COUNTS {
        let mut runs = Vec::with_capacity(pairs);
        let (mut last_t, mut last_n) = (Value::Null, Value::Null);
        for p in 0..pairs {
            eprintln!("baseline: N = {n}, pair {}/{pairs}", p + 1);
            let nn = n.to_string();
            let repeat = TOWFLEET_REPEAT.to_string();
            let t = run_json(
                Command::new("target/release/towfleet").args([
                    "bench",
                    "--workload",
                    "large",
                    "--vehicles",
                    &nn,
                    "--threads",
                    "1",
                    "--repeat",
                    &repeat,
                ]),
                "towfleet bench",
            )?;
            let b = run_json(
                Command::new(py).args([SCRIPT, "--vehicles", &nn]),
                "the numpy baseline",
            )?;
            runs.push(Pair {
                towfleet: num(&t, "vehicle_steps_per_s"),
                numpy: num(&b, "vehicle_steps_per_s"),
            });
            (last_t, last_n) = (t, b);
        }
        results.push((n, runs, last_t, last_n));
    }
    writeln!(
        s,
        "Measured with Python {}, numpy {}, scipy {}; machine: {}.\n",
        versions["python"].as_str().unwrap_or("?"),
        versions["numpy"].as_str().unwrap_or("?"),
        versions["scipy"].as_str().unwrap_or("?"),
        crate::bench::machine()
    )?;
    writeln!(
        s,
        "| vehicles | ratio towfleet/numpy: median | range | towfleet vehicle-steps/s (median pair) | numpy vehicle-steps/s (median pair) |\n|---|---|---|---|---|"
    )?;
    for (n, runs, _, _) in &results {
        let (median, lo, hi, m) = summary(runs);
        writeln!(
            s,
            "| {n} | {median:.1}× | {lo:.1}×–{hi:.1}× | {:.3e} | {:.3e} |",
            runs[m].towfleet, runs[m].numpy
        )?;
    }
    writeln!(s, "\nEvery pair:\n")?;
    writeln!(
        s,
        "| vehicles | pair | towfleet vehicle-steps/s | numpy vehicle-steps/s | ratio |\n|---|---|---|---|---|"
    )?;
    for (n, runs, _, _) in &results {
        for (k, p) in runs.iter().enumerate() {
            writeln!(
                s,
                "| {n} | {} | {:.3e} | {:.3e} | {:.1}× |",
                k + 1,
                p.towfleet,
                p.numpy,
                p.towfleet / p.numpy
            )?;
        }
    }
    writeln!(
        s,
        "\nComposition paths over the run (vehicle-steps; the same counts on both sides when \
         the trajectories agree):\n"
    )?;
    writeln!(
        s,
        "| vehicles | towfleet single / closed form / general | numpy single / closed form / general | numpy: general vehicles composed by the scalar fallback |\n|---|---|---|---|"
    )?;
    for (n, _, t, b) in &results {
        let path = |v: &Value, k: &str| v["mix"]["paths"][k].as_u64().unwrap_or(0);
        writeln!(
            s,
            "| {n} | {} / {} / {} | {} / {} / {} | {} |",
            path(t, "single"),
            path(t, "closed_form"),
            path(t, "general"),
            path(b, "single"),
            path(b, "closed_form"),
            path(b, "general"),
            b["mix"]["scalar_fallbacks"].as_u64().unwrap_or(0)
        )?;
    }
    writeln!(s)?;
    install_steps(&mut s)?;
    writeln!(s, "{}", crate::bench::KEEP_END)?;
    Ok(s)
}

fn install_steps(s: &mut String) -> Result<()> {
    use std::fmt::Write;
    writeln!(
        s,
        "Install steps (tested with Python 3.11; these pin the numpy and scipy versions \
         measured):\n\n\
         ```sh\n\
         python3 -m venv .venv-baseline\n\
         .venv-baseline/bin/pip install -r xtask/baselines/requirements.txt\n\
         cargo xtask baseline --check          # checks, then 5 pairs per vehicle count\n\
         cargo xtask baseline --pairs 9        # more pairs\n\
         .venv-baseline/bin/python -m pytest xtask/baselines   # the checks alone\n\
         ```\n"
    )?;
    Ok(())
}

/// (median ratio, lowest, highest, index of the median pair).
fn summary(runs: &[Pair]) -> (f64, f64, f64, usize) {
    let mut idx: Vec<usize> = (0..runs.len()).collect();
    let ratio = |k: usize| runs[k].towfleet / runs[k].numpy;
    idx.sort_by(|&a, &b| ratio(a).total_cmp(&ratio(b)));
    let m = idx[idx.len() / 2];
    let median = if idx.len() % 2 == 1 {
        ratio(m)
    } else {
        0.5 * (ratio(idx[idx.len() / 2 - 1]) + ratio(m))
    };
    (median, ratio(idx[0]), ratio(idx[idx.len() - 1]), m)
}

fn num(v: &Value, key: &str) -> f64 {
    v.get(key).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

fn run_json(cmd: &mut Command, what: &str) -> Result<Value> {
    let out = cmd.output().with_context(|| format!("running {what}"))?;
    if !out.status.success() {
        bail!("{what} failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    let line = String::from_utf8_lossy(&out.stdout);
    let last = line.lines().last().unwrap_or("");
    serde_json::from_str(last).with_context(|| format!("parsing the JSON line of {what}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splice_replaces_the_section_or_appends_it() {
        let section = format!("{BEGIN}\nnew\n{}\n", crate::bench::KEEP_END);
        let old = format!(
            "head\n\n{BEGIN}\nold\n{}\n\n<!-- keep:begin x -->\nX\n{}\n",
            crate::bench::KEEP_END,
            crate::bench::KEEP_END
        );
        let new = splice(&old, &section);
        assert!(new.contains("\nnew\n") && !new.contains("old"));
        assert!(new.contains("<!-- keep:begin x -->\nX\n"));
        assert_eq!(
            splice("head\n", &section),
            format!("head\n\n{BEGIN}\nnew\n{}\n", crate::bench::KEEP_END)
        );
    }

    #[test]
    fn summary_takes_the_median_ratio_and_the_range() {
        let runs = [(10.0, 1.0), (30.0, 1.0), (20.0, 1.0)]
            .map(|(towfleet, numpy)| Pair { towfleet, numpy });
        let (median, lo, hi, m) = summary(&runs);
        assert_eq!((median, lo, hi, m), (20.0, 10.0, 30.0, 2));
    }
}
