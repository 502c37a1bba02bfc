//! `cargo xtask instructions [--baseline BIN]`: instruction counts of the simulation
//! workloads under callgrind (`valgrind --tool=callgrind`), which do not drift with the
//! machine's speed as wall times do. Each workload runs once, on one thread
//! (`towfleet bench --workload W --threads 1 --repeat 1`, set-up included), with the
//! freshly built release binary and, with `--baseline`, with another `towfleet` binary (an
//! earlier commit's) in the same invocation. The table replaces the instruction section of
//! docs/benchmarks.md (between [`BEGIN`] and [`END`]), which `cargo xtask bench` keeps.

use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};

/// Start marker of the instruction section of docs/benchmarks.md.
pub(crate) const BEGIN: &str = "<!-- instructions:begin (cargo xtask instructions) -->";
/// End marker of the instruction section.
pub(crate) const END: &str = "<!-- instructions:end -->";

/// The workloads counted.
const WORKLOADS: [&str; 7] = [
    "case3",
    "medium",
    "large",
    "crowd",
    "coast",
    "cruise",
    "cruise-marine",
];

/// The stages of a step (`Simulation::run_stages`, called by `step` and `step_n`; each
/// `#[inline(never)]` in crates/sim/src/engine.rs, so
/// that callgrind attributes its instructions to it), and the symbols whose inclusive counts
/// they are. With one thread the planning pass runs in `Planner::plan` and the integration in
/// the `integrate` closure, both called from their stage.
const STAGES: [(&str, &str); 9] = [
    (
        "step (all stages)",
        "towfleet_sim::engine::Simulation::run_stages",
    ),
    ("feedback", "towfleet_sim::engine::Simulation::feedback"),
    (
        "prepare (lists)",
        "towfleet_sim::engine::Simulation::prepare",
    ),
    ("plan", "towfleet_sim::engine::Simulation::plan"),
    // The composition beyond its two commonest closed forms, which inline into the plan
    // (`SlackCheck::over`): the third closed form and the choice of path (out of line), then
    // the general path.
    (
        "  of which compose_over",
        "towfleet_task::compose::SlackCheck::compose_over",
    ),
    (
        "  of which compose_general",
        "towfleet_task::compose::Composer::compose_general",
    ),
    ("integrate", "towfleet_sim::engine::Simulation::integrate"),
    ("tow", "towfleet_sim::engine::Simulation::tow"),
    ("observe", "towfleet_sim::engine::Simulation::observe"),
];

/// One workload's count: total instructions, vehicle-steps, and the stages' inclusive counts
/// (those callgrind_annotate found).
struct Count {
    total: u64,
    vehicle_steps: u64,
    stages: Vec<(&'static str, u64)>,
}

/// The workload a baseline binary runs for `w`: `cruise` and `cruise-marine` are the scenes
/// that were called `large` and `medium` before the workloads were redefined (issue 17); a
/// binary that does not know them still has them under the old names, bit for bit.
fn baseline_name(w: &str, knows_cruise: bool) -> Option<&str> {
    match (w, knows_cruise) {
        ("cruise", false) => Some("large"),
        ("cruise-marine", false) => Some("medium"),
        // The old `large` and `medium` are other scenes than today's: no comparison.
        ("large" | "medium", false) => None,
        _ => Some(w),
    }
}

/// Runs the counts and rewrites the section.
pub(crate) fn run(baseline: Option<&str>) -> Result<()> {
    if Command::new("valgrind").arg("--version").output().is_err() {
        bail!("valgrind is not installed (Debian: apt-get install valgrind)");
    }
    crate::cargo(&["build", "--release", "-p", "towfleet"], &[])?;
    let current = "target/release/towfleet";
    let knows_cruise = baseline.is_some_and(|b| {
        Command::new(b)
            .args(["bench", "--help"])
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("cruise-marine"))
    });
    let mut rows = Vec::new();
    for w in WORKLOADS {
        let now = count(current, w)?;
        // A baseline older than a workload does not know it: no baseline figure for that one.
        let base = match baseline.zip(baseline_name(w, knows_cruise)) {
            Some((b, name)) => match count(b, name) {
                Ok(n) => Some((name, n.total)),
                Err(e) => {
                    eprintln!("baseline has no {w} figure: {e:#}");
                    None
                }
            },
            None => None,
        };
        eprintln!(
            "{w}: {} instructions{}",
            now.total,
            match base {
                Some((name, b)) => format!(" (baseline {name}: {b})"),
                None => String::new(),
            }
        );
        rows.push((w, now, base));
    }
    let section = render(&rows, baseline);
    println!("{section}");
    let path = Path::new("docs/benchmarks.md");
    let old = std::fs::read_to_string(path).unwrap_or_default();
    crate::bench::write_atomic(path, &splice(&old, &section))?;
    eprintln!("wrote the instruction section of {}", path.display());
    Ok(())
}

/// Instructions of one run of `workload` with `binary`, from callgrind's summary line, with
/// the run's vehicle-steps (its JSON line) and the stages' inclusive counts
/// (`callgrind_annotate --inclusive=yes`; none if it is missing or the symbols are not found).
fn count(binary: &str, workload: &str) -> Result<Count> {
    // The mix takes one more run (not timed): left out of the count where the binary knows
    // `--no-mix` (an older one counts no mix anyway).
    let knows = Command::new(binary)
        .args(["bench", "--help"])
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("--no-mix"));
    let no_mix: &[&str] = if knows { &["--no-mix"] } else { &[] };
    let out_file = std::env::temp_dir().join(format!(
        "towfleet-callgrind-{}-{workload}.out",
        std::process::id()
    ));
    let out = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .args([binary, "bench", "--workload", workload])
        .args(["--threads", "1", "--repeat", "1"])
        .args(no_mix)
        .output()
        .with_context(|| format!("running valgrind on {binary}"))?;
    // Every function, however small (the default lists those making up 99 % of the total, so
    // a stage with little work, e.g. the feedback computed by the observe stage, went missing).
    let annotated = Command::new("callgrind_annotate")
        .arg("--inclusive=yes")
        .arg("--threshold=100")
        .arg(&out_file)
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let _ = std::fs::remove_file(&out_file);
    if !out.status.success() {
        bail!(
            "{binary} bench --workload {workload} under callgrind failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    let total = stderr
        .lines()
        .find_map(|l| {
            let (_, n) = l.split_once("Collected :")?;
            n.trim().parse().ok()
        })
        .with_context(|| format!("no `Collected :` line in callgrind's output:\n{stderr}"))?;
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
    let field = |k: &str| {
        report
            .get(k)
            .and_then(serde_json::Value::as_u64)
            .unwrap_or(0)
    };
    let vehicle_steps = field("vehicles") * field("steps");
    let stages = STAGES
        .iter()
        .filter_map(|&(name, symbol)| Some((name, inclusive(&annotated, symbol)?)))
        .collect();
    Ok(Count {
        total,
        vehicle_steps,
        stages,
    })
}

/// The inclusive count of `symbol` in callgrind_annotate's output: the line
/// `N (p%)  file:symbol [binary]` whose function is exactly `symbol` (lines of code inlined
/// from other files carry the same name without the `[binary]` suffix).
fn inclusive(annotated: &str, symbol: &str) -> Option<u64> {
    annotated.lines().find_map(|l| {
        let (count, rest) = l.trim_start().split_once(' ')?;
        let (_, rest) = rest.split_once("%)")?;
        let (place, _) = rest.trim().rsplit_once(" [")?;
        // `file:function`: the first lone colon (the symbol's paths use `::`).
        let b = place.as_bytes();
        let colon = (0..b.len()).find(|&k| {
            b[k] == b':' && b.get(k + 1) != Some(&b':') && (k == 0 || b[k - 1] != b':')
        })?;
        (&place[colon + 1..] == symbol).then(|| count.replace(',', "").parse().ok())?
    })
}

/// A workload's row: its name, its count, and the baseline's (workload run, instructions).
type Row<'a> = (&'a str, Count, Option<(&'a str, u64)>);

fn render(rows: &[Row<'_>], baseline: Option<&str>) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "{BEGIN}\n## Instruction counts (callgrind)\n");
    let _ = writeln!(
        s,
        "`cargo xtask instructions{}`: each workload once on one thread, set-up included \
         (`towfleet bench --workload W --threads 1 --repeat 1 --no-mix` under `valgrind --tool=callgrind`). \
         Instruction counts do not drift with the machine's speed; they are exact for a given \
         binary. `cruise` and `cruise-marine` are the scenes a binary from before issue 17 \
         calls `large` and `medium`; that baseline's `large` and `medium` are other scenes than \
         today's and are not compared.\n",
        if baseline.is_some() {
            " --baseline BIN"
        } else {
            ""
        }
    );
    if let Some(b) = baseline {
        let _ = writeln!(s, "Baseline: `{b}`.\n");
        let _ = writeln!(
            s,
            "| workload | instructions | per vehicle-step | baseline | change |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|");
    } else {
        let _ = writeln!(s, "| workload | instructions | per vehicle-step |");
        let _ = writeln!(s, "|---|---|---|");
    }
    let per = |n: u64, c: &Count| n as f64 / c.vehicle_steps.max(1) as f64;
    for (w, now, base) in rows {
        let total = thousands(now.total);
        let step = now
            .stages
            .first()
            .map_or(String::from("—"), |&(_, n)| format!("{:.0}", per(n, now)));
        match base {
            Some((name, b)) => {
                let change = 100.0 * (now.total as f64 / *b as f64 - 1.0);
                let label = if name == w {
                    String::new()
                } else {
                    format!(" (its `{name}`)")
                };
                let _ = writeln!(
                    s,
                    "| {w} | {total} | {step} | {}{label} | {change:+.1} % |",
                    thousands(*b)
                );
            }
            None if baseline.is_some() => {
                let _ = writeln!(s, "| {w} | {total} | {step} | — | — |");
            }
            None => {
                let _ = writeln!(s, "| {w} | {total} | {step} |");
            }
        }
    }
    // The stages, per vehicle-step of the stepping loop (set-up excluded).
    let _ = writeln!(
        s,
        "\nBy stage (inclusive instructions per vehicle-step of the stepping loop, set-up \
         excluded; this binary; `compose_over` is the composition's third closed form (one \
         barrier binding) and the choice of path, `compose_general` its general path, both \
         beyond the two closed forms that inline into the plan; — where the stage's function \
         was never called in the run):\n"
    );
    let _ = write!(s, "| stage |");
    for (w, _, _) in rows {
        let _ = write!(s, " {w} |");
    }
    let _ = write!(s, "\n|---|");
    for _ in rows {
        let _ = write!(s, "---|");
    }
    let _ = writeln!(s);
    for &(stage, _) in &STAGES {
        let _ = write!(s, "| {stage} |");
        for (_, c, _) in rows {
            match c.stages.iter().find(|(n, _)| *n == stage) {
                Some(&(_, n)) => {
                    let _ = write!(s, " {:.0} |", per(n, c));
                }
                None => {
                    let _ = write!(s, " — |");
                }
            }
        }
        let _ = writeln!(s);
    }
    let _ = write!(s, "\n{END}");
    s
}

/// `old` with its instruction section replaced by `section` (appended if it has none).
pub(crate) fn splice(old: &str, section: &str) -> String {
    splice_between(old, section, BEGIN, END)
}

/// The instruction section of `text`, if it has one.
pub(crate) fn section(text: &str) -> Option<&str> {
    section_between(text, BEGIN, END)
}

/// `old` with its section from `begin` to `end` replaced by `section` (appended if it has
/// none).
pub(crate) fn splice_between(old: &str, section: &str, begin: &str, end: &str) -> String {
    match (old.find(begin), old.find(end)) {
        (Some(a), Some(b)) if b > a => {
            format!("{}{section}{}", &old[..a], &old[b + end.len()..])
        }
        _ => format!("{}\n\n{section}\n", old.trim_end()),
    }
}

/// The section of `text` from `begin` to `end` (markers included), if it has one.
pub(crate) fn section_between<'a>(text: &'a str, begin: &str, end: &str) -> Option<&'a str> {
    let a = text.find(begin)?;
    let b = text.find(end)?;
    (b > a).then(|| &text[a..b + end.len()])
}

fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stage's own line, not the lines of code inlined into it from other files.
    #[test]
    fn inclusive_reads_the_function_line() {
        let text = "\
 342,135,738 (55.79%)  /work/main/crates/sim/src/engine.rs:towfleet_sim::engine::Planner::plan [/t/towfleet]
 30,307,686 ( 4.94%)  /rustc/x/library/core/src/slice/iter/macros.rs:towfleet_sim::engine::Planner::plan
 151,519,059 (24.71%)  /work/main/crates/task/src/compose.rs:towfleet_task::compose::Composer::compose [/t/towfleet]
 125,292,027 (20.43%)  /work/main/crates/task/src/compose.rs:towfleet_task::compose::Composer::compose_stack [/t/towfleet]";
        assert_eq!(
            inclusive(text, "towfleet_sim::engine::Planner::plan"),
            Some(342_135_738)
        );
        assert_eq!(
            inclusive(text, "towfleet_task::compose::Composer::compose"),
            Some(151_519_059)
        );
        assert_eq!(
            inclusive(text, "towfleet_sim::engine::Simulation::tow"),
            None
        );
    }

    #[test]
    fn an_old_baseline_runs_the_cruise_scenes_under_their_old_names() {
        assert_eq!(baseline_name("cruise", false), Some("large"));
        assert_eq!(baseline_name("cruise-marine", false), Some("medium"));
        assert_eq!(baseline_name("large", false), None);
        assert_eq!(baseline_name("large", true), Some("large"));
        assert_eq!(baseline_name("case3", false), Some("case3"));
    }

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(25_638_835), "25,638,835");
    }

    #[test]
    fn splice_replaces_or_appends() {
        let sec = format!("{BEGIN}\nnew\n{END}");
        let doc = format!("head\n{BEGIN}\nold\n{END}\ntail\n");
        assert_eq!(splice(&doc, &sec), format!("head\n{sec}\ntail\n"));
        assert_eq!(splice("head\n", &sec), format!("head\n\n{sec}\n"));
        assert_eq!(section(&doc), Some(&doc[5..doc.len() - 6]));
    }

    /// Any pair of markers, as `cargo xtask bench` keeps the hand-written notes.
    #[test]
    fn sections_between_other_markers() {
        let (b, e) = ("<!-- notes:begin -->", "<!-- notes:end -->");
        let doc = format!("head\n{b}\nmine\n{e}\n");
        let kept = section_between(&doc, b, e).expect("found");
        assert_eq!(kept, format!("{b}\nmine\n{e}"));
        assert_eq!(section_between("head\n", b, e), None);
        assert_eq!(
            splice_between("fresh\n", kept, b, e),
            format!("fresh\n\n{kept}\n")
        );
    }
}
