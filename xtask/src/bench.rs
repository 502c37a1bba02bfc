//! `cargo xtask bench [--quick]`: runs the criterion benches of every layer, then the
//! simulation workloads through `towfleet bench --repeat R` (R runs in one process, the median
//! kept, with the fastest and slowest beside it), and
//! writes docs/benchmarks.md: the figures, the scaling ratios, the targets, the machine and the
//! commands, keeping the instruction counts (`cargo xtask instructions`) and the sections
//! measured by other commands, between [`KEEP_BEGIN`] and [`KEEP_END`] lines (the coast notes,
//! the sweep throughput, the tow cable's cost), and refreshing the numpy/scipy baseline's
//! section ([`crate::baseline`]). `--quick` shortens criterion's warm-up and measurement (for
//! CI-sized checks).

use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// (package, bench target, criterion group/bench ids to report, what it measures).
const CRITERION: &[(&str, &str)] = &[
    ("towfleet-task", "compose"),
    ("towfleet-graph", "feedback"),
    ("towfleet-dynamics", "step"),
    ("towfleet-sim", "step"),
];

pub(crate) fn run(quick: bool) -> Result<()> {
    let timing: &[&str] = if quick {
        &["--warm-up-time", "1", "--measurement-time", "2"]
    } else {
        &["--warm-up-time", "2", "--measurement-time", "5"]
    };
    for (package, bench) in CRITERION {
        let mut args = vec!["bench", "-p", package, "--bench", bench, "--"];
        args.extend_from_slice(timing);
        crate::cargo(&args, &[])?;
    }
    crate::cargo(&["build", "--release", "-p", "towfleet"], &[])?;
    // BATCHES batches, the workloads interleaved within each, so that every workload is
    // sampled at several moments of the machine's (shared, drifting) speed.
    let specs: [(&str, Option<usize>, usize); 6] = [
        ("case3", None, REPEAT_CASE3),
        ("medium", None, REPEAT_SWARM),
        ("large", None, REPEAT_SWARM),
        ("large", Some(1_000), REPEAT_SWARM),
        ("crowd", None, REPEAT_SWARM),
        ("coast", None, REPEAT_SWARM),
    ];
    let mut batches: [Vec<Value>; 6] = Default::default();
    for _ in 0..BATCHES {
        for (runs, &(name, vehicles, repeat)) in batches.iter_mut().zip(&specs) {
            runs.push(workload(name, vehicles, repeat)?);
        }
    }
    let [case3, medium, large, large_1k, crowd, coast] = batches.map(median_batch);
    let criterion = criterion_rows()?;
    let mut md = render(
        &criterion,
        [&case3, &medium, &large, &large_1k, &crowd, &coast],
        quick,
    )?;
    // Keep the instruction counts of `cargo xtask instructions` (a separate, slower command)
    // and the sections other commands measure (between KEEP_BEGIN and KEEP_END lines): the
    // coast notes, the sweep throughput, the tow cable's cost.
    let path = Path::new("docs/benchmarks.md");
    let old = std::fs::read_to_string(path).unwrap_or_default();
    if let Some(section) = crate::instructions::section(&old) {
        md = crate::instructions::splice(&md, section);
    }
    for section in kept_sections(&old) {
        md.push('\n');
        md.push_str(section);
        md.push('\n');
    }
    // The numpy/scipy baseline of `large`, timed in pairs against towfleet (its section is
    // refreshed; without a Python with numpy and scipy it says so).
    let python = crate::baseline::python();
    let baseline = crate::baseline::section(crate::baseline::PAIRS, python.as_deref())?;
    md = crate::baseline::splice(&md, &baseline);
    write_atomic(path, &md)?;
    eprintln!("wrote docs/benchmarks.md");
    Ok(())
}

/// Runs of `case3` per measurement (default 41): one run lasts a few milliseconds, so single
/// runs are at the mercy of the machine's scheduling noise (2× swings seen on the 2-core VM).
const REPEAT_CASE3: usize = 41;

/// Runs of each swarm workload per measurement (default 7).
const REPEAT_SWARM: usize = 7;

/// Batches of measurements per workload (default 5); the batch with the median stepping
/// time is reported, with the range over the batches.
const BATCHES: usize = 5;

/// The batch with the median stepping wall time, with the range of the batches' end-to-end
/// times and throughputs added (`batch_*` fields).
fn median_batch(mut runs: Vec<Value>) -> Value {
    let e2e: Vec<f64> = runs.iter().map(|v| num(v, "end_to_end_s")).collect();
    let rate: Vec<f64> = runs.iter().map(|v| num(v, "vehicle_steps_per_s")).collect();
    let lo = |x: &[f64]| x.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = |x: &[f64]| x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let batches = runs.len();
    runs.sort_by(|a, b| num(a, "wall_time_s").total_cmp(&num(b, "wall_time_s")));
    let mut m = runs.swap_remove(batches / 2);
    if let Value::Object(map) = &mut m {
        map.insert("batches".into(), batches.into());
        map.insert("batch_end_to_end_min_s".into(), lo(&e2e).into());
        map.insert("batch_end_to_end_max_s".into(), hi(&e2e).into());
        map.insert("batch_rate_min".into(), lo(&rate).into());
        map.insert("batch_rate_max".into(), hi(&rate).into());
    }
    m
}

/// Runs `towfleet bench --repeat R` and returns its JSON line (the median run).
fn workload(name: &str, vehicles: Option<usize>, repeat: usize) -> Result<Value> {
    let mut cmd = Command::new("target/release/towfleet");
    let r = repeat.to_string();
    cmd.args(["bench", "--workload", name, "--repeat", &r]);
    let n;
    if let Some(v) = vehicles {
        n = v.to_string();
        cmd.args(["--vehicles", &n]);
    }
    let out = cmd
        .output()
        .context("running target/release/towfleet bench")?;
    if !out.status.success() {
        bail!(
            "towfleet bench --workload {name} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    serde_json::from_slice(&out.stdout).context("parsing the bench JSON line")
}

fn num(v: &Value, key: &str) -> f64 {
    v.get(key).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

/// (bench id, mean ns, throughput elements) from every `new/estimates.json` under
/// target/criterion (benches nest one level per id part: group/function/parameter).
fn criterion_rows() -> Result<Vec<(String, f64, Option<u64>)>> {
    let mut rows = Vec::new();
    collect(Path::new("target/criterion"), &mut rows)?;
    rows.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(rows)
}

fn collect(dir: &Path, rows: &mut Vec<(String, f64, Option<u64>)>) -> Result<()> {
    if !dir.is_dir() || dir.ends_with("report") {
        return Ok(());
    }
    let est = dir.join("new/estimates.json");
    let meta = dir.join("new/benchmark.json");
    if est.exists() {
        let e: Value = serde_json::from_str(&std::fs::read_to_string(&est)?)?;
        let mean = e
            .pointer("/mean/point_estimate")
            .and_then(Value::as_f64)
            .unwrap_or(f64::NAN);
        let m: Option<Value> = std::fs::read_to_string(&meta)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let id = m
            .as_ref()
            .and_then(|m| m.get("full_id").and_then(Value::as_str))
            .map_or_else(|| dir.display().to_string(), str::to_string);
        let elements = m
            .as_ref()
            .and_then(|m| m.pointer("/throughput/Elements").and_then(Value::as_u64));
        rows.push((id, mean, elements));
        return Ok(());
    }
    for entry in std::fs::read_dir(dir)?.filter_map(|e| e.ok()) {
        let path = entry.path();
        if path
            .file_name()
            .is_some_and(|n| n != "base" && n != "new" && n != "change")
        {
            collect(&path, rows)?;
        }
    }
    Ok(())
}

pub(crate) fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let rustc = Command::new("rustc")
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    format!("{cpu}, {cores} cores; {rustc}")
}

fn verdict(ok: bool) -> &'static str {
    if ok { "met" } else { "**not met**" }
}

/// The verdict on the median batch, qualified when the slowest batch disagrees.
fn verdict2(median_ok: bool, worst_ok: bool) -> &'static str {
    match (median_ok, worst_ok) {
        (true, true) => "met (in every batch)",
        (true, false) => "met (not in the slowest batch)",
        (false, _) => "**not met**",
    }
}

fn render(
    criterion: &[(String, f64, Option<u64>)],
    [case3, medium, large, large_1k, crowd, coast]: [&Value; 6],
    quick: bool,
) -> Result<String> {
    use std::fmt::Write;
    let mut s = String::new();
    writeln!(s, "# towfleet benchmarks\n")?;
    writeln!(
        s,
        "Generated by `cargo xtask bench{}` (do not edit by hand; re-run it when the code changes), \
         except the sections between `<!-- …:begin -->` and `<!-- …:end -->` markers, which it \
         keeps: the instruction counts (`cargo xtask instructions`) and the sweep throughput \
         (the commands of docs/sweeps.md).\n",
        if quick { " --quick" } else { "" }
    )?;
    writeln!(s, "Machine: {}.\n", machine())?;
    writeln!(
        s,
        "## Workloads (`towfleet bench --workload NAME --repeat R`)\n\n\
        A batch is one `towfleet bench --repeat R` (R = {REPEAT_CASE3} for `case3`, \
        {REPEAT_SWARM} for the others): R runs in one process, each from a freshly built \
        scenario and simulation, reported as the run with the median stepping time. Runs are \
        deterministic, so repeating only filters the machine's timing noise. {BATCHES} batches \
        were taken, the six workloads interleaved; each row is the batch with the median \
        stepping time, and the ranges are over the {BATCHES} batches. End to end is building the \
        scenario (for `case3`, parsing its TOML) and the simulation, then stepping; nothing is \
        written. On this shared VM the speed drifts by up to about 1.9× from minute to minute \
        (another tenant on the same cores), which the ranges show.\n"
    )?;
    writeln!(
        s,
        "| workload | vehicles | steps | threads | vehicle-steps/s | batches' range | ns per vehicle-step | stepping wall (s) | end to end (s) | batches' range (s) | peak RSS (MB) |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|")?;
    for (label, v) in [
        ("case3", case3),
        ("medium", medium),
        ("large", large),
        ("large (1,000 vehicles)", large_1k),
        ("crowd", crowd),
        ("coast", coast),
    ] {
        writeln!(
            s,
            "| {label} | {} | {} | {} | {:.3e} | {:.2e}–{:.2e} | {:.0} | {:.4} | {:.4} | {:.4}–{:.4} | {:.1} |",
            v["vehicles"],
            v["steps"],
            v["threads"],
            num(v, "vehicle_steps_per_s"),
            num(v, "batch_rate_min"),
            num(v, "batch_rate_max"),
            num(v, "ns_per_vehicle_step"),
            num(v, "wall_time_s"),
            num(v, "end_to_end_s"),
            num(v, "batch_end_to_end_min_s"),
            num(v, "batch_end_to_end_max_s"),
            num(v, "peak_rss_mb")
        )?;
    }
    let ratio = num(large, "ns_per_vehicle_step") / num(large_1k, "ns_per_vehicle_step");
    writeln!(s, "\n## Targets (issue 6)\n")?;
    writeln!(
        s,
        "The verdict is on the median batch; the slowest batch is shown beside it.\n"
    )?;
    writeln!(
        s,
        "| target | median batch | slowest batch | verdict |\n|---|---|---|---|"
    )?;
    let (e2e, e2e_worst) = (
        num(case3, "end_to_end_s"),
        num(case3, "batch_end_to_end_max_s"),
    );
    writeln!(
        s,
        "| `case3` end to end, excluding file output, < 5 ms | {:.2} ms | {:.2} ms | {} |",
        e2e * 1e3,
        e2e_worst * 1e3,
        verdict2(e2e < 5e-3, e2e_worst < 5e-3)
    )?;
    let (rate, rate_worst) = (
        num(large, "vehicle_steps_per_s"),
        num(large, "batch_rate_min"),
    );
    writeln!(
        s,
        "| `large` ≥ 10⁷ vehicle-steps/s with the full task stack | {rate:.2e} /s | {rate_worst:.2e} /s | {} |",
        verdict2(rate >= 1e7, rate_worst >= 1e7)
    )?;
    writeln!(
        s,
        "| cost per vehicle-step 1,000 → 10,000 vehicles ≤ 1.3× | {ratio:.2}× | — | {} |",
        verdict(ratio <= 1.3)
    )?;
    writeln!(
        s,
        "| `large` peak memory without trajectory recording < 100 MB | {:.1} MB | — | {} |",
        num(large, "peak_rss_mb"),
        verdict(num(large, "peak_rss_mb") < 100.0)
    )?;
    writeln!(
        s,
        "\n## Criterion benches (`cargo bench -p PACKAGE --bench NAME`)\n"
    )?;
    writeln!(s, "| bench | mean time | per element |\n|---|---|---|")?;
    for (id, mean, elements) in criterion {
        let per = elements.map_or(String::new(), |n| format!("{:.1} ns", mean / n as f64));
        writeln!(s, "| `{id}` | {} | {per} |", human(*mean))?;
    }
    writeln!(
        s,
        "\nThe workload scenes are built by `towfleet_sim::bench::workload` (seeded): `case3` is \
        configs/paper/case3-dynamics.toml for 30 s at 0.01 s; `medium` is 100 marine vehicles (10 × 10, 3 m spacing) \
        among 100 obstacles at 0.01 s for 2,000 steps; `large` is 10,000 kinematic vehicles (100 × 100, 2 m spacing, \
        nearest-4 formation graph) among 1,000 obstacles with 0.5 m separation, 0.05 s for 300 steps; `crowd` is \
        1,000 independent kinematic vehicles (radius 0.5 m, 40 × 25 on a 2 m grid) each going to its point \
        reflection through the centre, 0.1 m separation, 0.05 s for 600 steps; `coast` is 100 independent \
        kinematic vehicles (radius 0.25 m) along a procedurally generated coastline of 10,000 edges (a 10 km \
        polyline) past 33 star-shaped islands (polygons), 0.05 s for 2,000 steps. Nothing is recorded but the \
        first and last states."
    )?;
    Ok(s)
}

fn human(ns: f64) -> String {
    if ns >= 1e6 {
        format!("{:.3} ms", ns / 1e6)
    } else if ns >= 1e3 {
        format!("{:.3} µs", ns / 1e3)
    } else {
        format!("{ns:.1} ns")
    }
}

/// Writes `text` to `path` through a temporary file and a rename.
/// Start of a section of docs/benchmarks.md that `cargo xtask bench` keeps as it is: measured
/// by another command (stated in the section), e.g. a tow cable's cost per node.
pub(crate) const KEEP_BEGIN: &str = "<!-- keep:begin";
/// End of a kept section.
pub(crate) const KEEP_END: &str = "<!-- keep:end -->";

/// The kept sections of `text`, each from its `KEEP_BEGIN` line through its `KEEP_END` line, in
/// order; an unterminated one is dropped.
fn kept_sections(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find(KEEP_BEGIN) {
        let Some(len) = rest[start..].find(KEEP_END) else {
            break;
        };
        let end = start + len + KEEP_END.len();
        out.push(&rest[start..end]);
        rest = &rest[end..];
    }
    out
}

pub(crate) fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("md.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming onto {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_sections_are_found_in_order_and_an_open_one_is_dropped() {
        let text = "a\n<!-- keep:begin x -->\nX\n<!-- keep:end -->\nb\n<!-- keep:begin y -->\nY\n<!-- keep:end -->\n<!-- keep:begin z -->\nZ";
        assert_eq!(
            kept_sections(text),
            vec![
                "<!-- keep:begin x -->\nX\n<!-- keep:end -->",
                "<!-- keep:begin y -->\nY\n<!-- keep:end -->"
            ]
        );
        assert!(kept_sections("no sections").is_empty());
    }
}
