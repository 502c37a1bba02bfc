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
    let mut batches: Vec<Vec<Value>> = vec![Vec::new(); SPECS.len()];
    for _ in 0..BATCHES {
        for (runs, &(name, vehicles, repeat)) in batches.iter_mut().zip(SPECS) {
            runs.push(workload(name, vehicles, None, repeat)?);
        }
    }
    let rows: Vec<Value> = batches.into_iter().map(median_batch).collect();
    // One thread against two, interleaved pair by pair (the machine's drift hits both alike),
    // the order swapped every pair; then the control: one thread against one thread.
    let mut threads = Vec::new();
    for &(name, n, two_threads, repeat) in THREAD_CASES {
        let mut ratios = Vec::new();
        for k in 0..THREAD_PAIRS {
            let time = |t| workload(name, Some(n), Some(t), repeat);
            let (one, two) = if k % 2 == 0 {
                let one = time(1)?;
                (one, time(two_threads)?)
            } else {
                let two = time(two_threads)?;
                (time(1)?, two)
            };
            ratios.push(ThreadPair {
                one: num(&one, "vehicle_steps_per_s"),
                two: num(&two, "vehicle_steps_per_s"),
                used: two["threads"].as_u64().unwrap_or(0),
                parallel: two["parallel_share"].as_f64().unwrap_or(0.0),
            });
        }
        threads.push((name, n, two_threads, repeat, ratios));
    }
    let criterion = criterion_rows()?;
    let mut md = render(&criterion, &rows, &threads, quick)?;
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

/// The workloads timed: (name, vehicles, runs per batch).
const SPECS: &[(&str, Option<usize>, usize)] = &[
    ("case3", None, REPEAT_CASE3),
    ("medium", None, REPEAT_SWARM),
    ("large", None, REPEAT_SWARM),
    ("large", Some(1_000), REPEAT_SWARM),
    ("crowd", None, REPEAT_SWARM),
    ("coast", None, REPEAT_SWARM),
    ("cruise", None, REPEAT_SWARM),
    ("cruise-marine", None, REPEAT_SWARM),
];

/// The scenes at which one thread is timed against `--threads T` (workload, vehicles, T, runs
/// per measurement): two threads on kinematic (`large`) and marine (`medium`) scenes on both
/// sides of the work threshold of `towfleet_sim::PARALLEL_MIN_WORK`, then the control, one
/// thread against one, which shows the noise of the measurement. Each measurement is
/// `towfleet bench --repeat R`, R chosen so that it covers at least about 3·10⁶ vehicle-steps
/// (`large` has 300 steps, `medium` 2,000): with 3 runs of the 1,000-vehicle `large` (30 ms
/// each) the host's drift from one run to the next swung the ratio of two identical runs from
/// 0.64 to 1.30.
const THREAD_CASES: &[(&str, usize, usize, usize)] = &[
    ("large", 1_000, 2, 11),
    ("large", 2_000, 2, 5),
    ("large", 3_000, 2, 3),
    ("large", 10_000, 2, 3),
    ("medium", 1_000, 2, 3),
    ("medium", 2_000, 2, 3),
    ("large", 1_000, 1, 11),
];

/// Interleaved pairs (one thread and two, in turn first) per scene (default 7).
const THREAD_PAIRS: usize = 7;

/// Runs of `case3` per measurement (default 41): one run lasts a few milliseconds, so single
/// runs are at the mercy of the machine's scheduling noise (2× swings seen on the 2-core VM).
const REPEAT_CASE3: usize = 41;

/// Runs of each swarm workload per measurement (default 7).
const REPEAT_SWARM: usize = 7;

/// Batches of measurements per workload (default 5); the batch with the median stepping
/// time is reported, with the range over the batches.
const BATCHES: usize = 5;

/// The verdict on "two threads never slower than one": met when every scene with steps on the
/// pool has a median ratio of at least 1, and every scene that ran all its steps on one thread
/// (the thread plan's choice: the same work as the one-thread run, so a ratio of 1 up to the
/// noise) a median no lower than the control's lowest ratio, the spread of the same run twice
/// in this measurement. (∞: no such scene.)
fn threads_verdict(on_pool: f64, off_pool: f64, control_lo: f64) -> &'static str {
    // NaN on the pool fails the first test.
    let pool_ok = on_pool >= 1.0;
    if !pool_ok {
        "**not met**"
    } else if off_pool >= control_lo || off_pool >= 1.0 {
        "met: at least 1 on the pool; the scenes on one thread within the control's spread"
    } else {
        "**not shown**: a scene that ran every step on one thread (the same work as the \
         one-thread run) measured below the control's spread"
    }
}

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

/// Runs `towfleet bench --repeat R` (with `--vehicles` and `--threads` when given) and returns
/// its JSON line (the median run).
fn workload(
    name: &str,
    vehicles: Option<usize>,
    threads: Option<usize>,
    repeat: usize,
) -> Result<Value> {
    let mut cmd = Command::new("target/release/towfleet");
    let r = repeat.to_string();
    cmd.args(["bench", "--workload", name, "--repeat", &r]);
    if let Some(v) = vehicles {
        cmd.args(["--vehicles", &v.to_string()]);
    }
    if let Some(t) = threads {
        cmd.args(["--threads", &t.to_string()]);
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

/// The median and range of `x` (NaN for none).
fn median_range(x: &mut [f64]) -> (f64, f64, f64) {
    x.sort_by(f64::total_cmp);
    match x {
        [] => (f64::NAN, f64::NAN, f64::NAN),
        _ => (x[x.len() / 2], x[0], x[x.len() - 1]),
    }
}

/// The label of a row of [`SPECS`].
fn label(name: &str, vehicles: Option<usize>) -> String {
    match vehicles {
        Some(n) => format!("{name} ({n} vehicles)"),
        None => name.to_string(),
    }
}

/// The median batch of workload `name` at its default size.
fn row<'a>(rows: &'a [Value], name: &str) -> &'a Value {
    let k = SPECS
        .iter()
        .position(|&(n, v, _)| n == name && v.is_none())
        .unwrap_or(0);
    &rows[k]
}

/// One interleaved pair: the rates (vehicle-steps/s) with one thread and with T, the threads
/// the plan granted, and the share of steps that ran on the pool.
struct ThreadPair {
    one: f64,
    two: f64,
    used: u64,
    parallel: f64,
}

/// One scene's pairs: (workload, vehicles, T, runs per measurement, pairs).
type ThreadPairs = (&'static str, usize, usize, usize, Vec<ThreadPair>);

fn render(
    criterion: &[(String, f64, Option<u64>)],
    rows: &[Value],
    threads: &[ThreadPairs],
    quick: bool,
) -> Result<String> {
    use std::fmt::Write;
    let mut s = String::new();
    writeln!(s, "# towfleet benchmarks\n")?;
    writeln!(
        s,
        "Generated by `cargo xtask bench{}` (do not edit by hand; re-run it when the code changes), \
         except the sections between `<!-- …:begin -->` and `<!-- …:end -->` markers, which it \
         keeps: the instruction counts (`cargo xtask instructions`) and the sections measured by \
         other commands (each names its command).\n",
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
        were taken, the workloads interleaved; each row is the batch with the median \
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
    for (&(name, vehicles, _), v) in SPECS.iter().zip(rows) {
        writeln!(
            s,
            "| {} | {} | {} | {} | {:.3e} | {:.2e}–{:.2e} | {:.0} | {:.4} | {:.4} | {:.4}–{:.4} | {:.1} |",
            label(name, vehicles),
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
    // The mix each workload states and what it did (`towfleet_sim::bench::mix_bounds`).
    writeln!(
        s,
        "\n## What each workload exercises (its mix)\n\n\
        Shares of vehicle-steps (from the bench JSON's `mix`): with an obstacle or shape barrier \
        active, i.e. within its band (`obstacle`), with two (`2 obst.`), with an active \
        separation barrier (`separation`), with a constraint kept by the gating (`kept`), and composed by \
        the general path (`general`; the others are the one-task `single` path and the exact \
        method's `closed_form`); counts of tie-breaks, rank-deficient compositions and \
        candidate-list rebuilds. Each workload states bounds on these shares \
        (`towfleet_sim::bench::mix_bounds`), checked by `crates/sim/tests/bench_mix.rs` and \
        here.\n"
    )?;
    writeln!(
        s,
        "| workload | obstacle | 2 obst. | separation | kept | single | closed form | general | tie-breaks | rank-deficient | list rebuilds | bounds |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|")?;
    for (&(name, vehicles, _), v) in SPECS.iter().zip(rows) {
        if vehicles.is_some() {
            continue;
        }
        let m = &v["mix"];
        let steps = m["vehicle_steps"].as_f64().unwrap_or(f64::NAN);
        let share = |source: &str, key: &str| {
            m["sources"]
                .as_array()
                .and_then(|a| a.iter().find(|x| x["name"] == source))
                .and_then(|x| x[key].as_f64())
                .unwrap_or(0.0)
        };
        let path = |p: &str| m["paths"][p].as_f64().unwrap_or(0.0) / steps;
        let violations = v["mix_violations"].as_array().map_or(0, Vec::len);
        writeln!(
            s,
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} | {} | {} |",
            share("obstacles", "active_share"),
            share("obstacles", "two_active_share"),
            share("separation", "active_share"),
            num(m, "constrained_share"),
            path("single"),
            path("closed_form"),
            path("general"),
            m["tie_breaks"],
            m["rank_deficient"],
            m["list_builds"],
            if violations == 0 {
                "held".to_string()
            } else {
                format!("**{violations} broken**: {}", v["mix_violations"])
            }
        )?;
    }
    // One thread against two.
    writeln!(
        s,
        "\n## One thread against two (`--threads 1` and `--threads 2`)\n\n\
        {THREAD_PAIRS} interleaved pairs per scene (in turn one thread first and two threads \
        first), each measurement one `towfleet bench --repeat R` (R runs, the median taken; R in \
        the table, enough for about 3·10⁶ vehicle-steps); the ratio is two threads' rate over one's \
        (above 1: two are faster). The machine's two cores are one core's two hyperthreads. \
        `threads used` is what the thread plan granted for `--threads 2` (one thread per 512 \
        vehicles at most); `on the pool` is the share of its steps whose estimated work reached \
        `PARALLEL_MIN_WORK` (the others ran on one thread). The last row is the control: one \
        thread against one thread, the same run twice, whose spread is the measurement's noise.\n"
    )?;
    writeln!(
        s,
        "| workload | vehicles | R | one thread (median /s) | T threads (median /s) | T | threads used | on the pool | ratio median | ratio range |\n|---|---|---|---|---|---|---|---|---|---|"
    )?;
    // The slowest median ratio of the two-thread scenes with steps on the pool, and of those
    // that ran every step on one thread (the same work as the one-thread run); the control's
    // median and lowest ratio (one thread against one: the measurement's noise).
    let (mut slowest_on_pool, mut slowest_off_pool) = (f64::INFINITY, f64::INFINITY);
    let (mut control, mut control_lo) = (f64::NAN, f64::NAN);
    for (name, n, t, repeat, pairs) in threads {
        let mut one: Vec<f64> = pairs.iter().map(|p| p.one).collect();
        let mut two: Vec<f64> = pairs.iter().map(|p| p.two).collect();
        let mut ratio: Vec<f64> = pairs.iter().map(|p| p.two / p.one).collect();
        let used = pairs.iter().map(|p| p.used).max().unwrap_or(0);
        let parallel = pairs.iter().map(|p| p.parallel).fold(0.0, f64::max);
        let (r, lo, hi) = median_range(&mut ratio);
        if *t == 1 {
            (control, control_lo) = (r, lo);
        } else if parallel > 0.0 {
            slowest_on_pool = slowest_on_pool.min(r);
        } else {
            slowest_off_pool = slowest_off_pool.min(r);
        }
        writeln!(
            s,
            "| `{name}` | {n} | {repeat} | {:.3e} | {:.3e} | {t} | {used} | {:.0} % | {r:.2} | {lo:.2}–{hi:.2} |",
            median_range(&mut one).0,
            median_range(&mut two).0,
            100.0 * parallel,
        )?;
    }
    let (case3, large, large_1k, cruise) = (
        row(rows, "case3"),
        row(rows, "large"),
        &rows[SPECS
            .iter()
            .position(|&(n, v, _)| n == "large" && v == Some(1_000))
            .unwrap_or(0)],
        row(rows, "cruise"),
    );
    let ratio = num(large, "ns_per_vehicle_step") / num(large_1k, "ns_per_vehicle_step");
    writeln!(s, "\n## Targets (issues 6 and 17)\n")?;
    writeln!(
        s,
        "The verdict is on the median batch; the slowest batch is shown beside it. Issue 6's \
         throughput target was set on the scene now called `cruise` (the former `large`, no \
         barrier binding); issue 17's `large` has its barriers and separations active.\n"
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
        "| `case3` end to end, excluding file output, < 5 ms (issue 6) | {:.2} ms | {:.2} ms | {} |",
        e2e * 1e3,
        e2e_worst * 1e3,
        verdict2(e2e < 5e-3, e2e_worst < 5e-3)
    )?;
    writeln!(
        s,
        "| `case3` end to end < 1 ms (issue 17) | {:.2} ms | {:.2} ms | {} |",
        e2e * 1e3,
        e2e_worst * 1e3,
        verdict2(e2e < 1e-3, e2e_worst < 1e-3)
    )?;
    for (label, v) in [
        ("`cruise` (the former `large`)", cruise),
        ("`large` (issue 17's)", large),
    ] {
        let (rate, rate_worst) = (num(v, "vehicle_steps_per_s"), num(v, "batch_rate_min"));
        writeln!(
            s,
            "| {label} ≥ 10⁷ vehicle-steps/s with the full task stack | {rate:.2e} /s | {rate_worst:.2e} /s | {} |",
            verdict2(rate >= 1e7, rate_worst >= 1e7)
        )?;
    }
    writeln!(
        s,
        "| `large` cost per vehicle-step 1,000 → 10,000 vehicles ≤ 1.3× | {ratio:.2}× | — | {} |",
        verdict(ratio <= 1.3)
    )?;
    writeln!(
        s,
        "| two threads never slower than one (every two-thread scene above) | slowest median ratio {:.3} on the pool, {:.3} on one thread (the control, the same run twice: median {control:.3}, lowest {control_lo:.3}) | — | {} |",
        slowest_on_pool,
        slowest_off_pool,
        threads_verdict(slowest_on_pool, slowest_off_pool, control_lo)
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
        "\nThe workload scenes are built by `towfleet_sim::bench::workload` (seeded; its module \
        docs describe each): `case3` is configs/paper/case3-dynamics.toml for 30 s at 0.01 s; \
        `medium` is 100 marine vehicles (10 × 10, 3 m spacing, starts perturbed ±0.6 m) through \
        100 obstacles in their lanes with 0.8 m separation, 0.01 s for 2,000 steps; `large` is \
        10,000 kinematic vehicles (100 × 100, 1.2 m spacing, nearest-4 graph of 2.0 links per \
        vehicle, starts perturbed ±0.24 m) through 2,500 obstacles in their lanes with 0.5 m \
        separation, 0.05 s for 300 steps; `crowd` is 1,000 independent kinematic vehicles \
        (radius 0.5 m, 40 × 25 on a 2 m grid) each going to its point reflection through the \
        centre, 0.1 m separation, 0.05 s for 600 steps; `coast` is 100 independent kinematic \
        vehicles (radius 0.25 m) along a procedurally generated coastline of 10,000 edges (a \
        10 km polyline) past 33 star-shaped islands (polygons), 0.05 s for 2,000 steps; \
        `cruise` and `cruise-marine` are the former `large` and `medium` (in formation from \
        the start, obstacles beside the lanes). Nothing is recorded but the first and last \
        states."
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

    #[test]
    fn the_threads_verdict_holds_the_pool_to_1_and_one_thread_runs_to_the_noise() {
        let met = |v: &str| v.starts_with("met");
        // On the pool: below 1 is slower, whatever the control.
        assert!(!met(threads_verdict(0.99, 1.2, 0.9)));
        assert_eq!(threads_verdict(f64::NAN, 1.0, 0.9), "**not met**");
        // On one thread: judged against the same run twice.
        assert!(met(threads_verdict(1.3, 0.995, 0.99)));
        assert!(!met(threads_verdict(1.3, 0.98, 0.99)));
        assert!(met(threads_verdict(1.3, 1.0, f64::NAN)));
        // No scene of a kind (∞).
        assert!(met(threads_verdict(f64::INFINITY, 1.01, 0.99)));
        assert!(met(threads_verdict(1.1, f64::INFINITY, f64::NAN)));
    }
}
