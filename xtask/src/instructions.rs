//! `cargo xtask instructions [--baseline BIN]`: instruction counts of the three simulation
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
const WORKLOADS: [&str; 4] = ["case3", "medium", "large", "crowd"];

/// Runs the counts and rewrites the section.
pub(crate) fn run(baseline: Option<&str>) -> Result<()> {
    if Command::new("valgrind").arg("--version").output().is_err() {
        bail!("valgrind is not installed (Debian: apt-get install valgrind)");
    }
    crate::cargo(&["build", "--release", "-p", "towfleet"], &[])?;
    let current = "target/release/towfleet";
    let mut rows = Vec::new();
    for w in WORKLOADS {
        let now = count(current, w)?;
        // A baseline older than a workload does not know it: no baseline figure for that one.
        let base = match baseline.map(|b| count(b, w)) {
            Some(Ok(n)) => Some(n),
            Some(Err(e)) => {
                eprintln!("baseline has no {w} figure: {e:#}");
                None
            }
            None => None,
        };
        eprintln!(
            "{w}: {now} instructions{}",
            match base {
                Some(b) => format!(" (baseline {b})"),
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

/// Instructions of one run of `workload` with `binary`, from callgrind's summary line.
fn count(binary: &str, workload: &str) -> Result<u64> {
    let out_file = std::env::temp_dir().join(format!(
        "towfleet-callgrind-{}-{workload}.out",
        std::process::id()
    ));
    let out = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .args([binary, "bench", "--workload", workload])
        .args(["--threads", "1", "--repeat", "1"])
        .output()
        .with_context(|| format!("running valgrind on {binary}"))?;
    let _ = std::fs::remove_file(&out_file);
    if !out.status.success() {
        bail!(
            "{binary} bench --workload {workload} under callgrind failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    stderr
        .lines()
        .find_map(|l| {
            let (_, n) = l.split_once("Collected :")?;
            n.trim().parse().ok()
        })
        .with_context(|| format!("no `Collected :` line in callgrind's output:\n{stderr}"))
}

fn render(rows: &[(&str, u64, Option<u64>)], baseline: Option<&str>) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "{BEGIN}\n## Instruction counts (callgrind)\n");
    let _ = writeln!(
        s,
        "`cargo xtask instructions{}`: each workload once on one thread, set-up included \
         (`towfleet bench --workload W --threads 1 --repeat 1` under `valgrind --tool=callgrind`). \
         Instruction counts do not drift with the machine's speed; they are exact for a given \
         binary.\n",
        if baseline.is_some() {
            " --baseline BIN"
        } else {
            ""
        }
    );
    if let Some(b) = baseline {
        let _ = writeln!(s, "Baseline: `{b}`.\n");
        let _ = writeln!(s, "| workload | instructions | baseline | change |");
        let _ = writeln!(s, "|---|---|---|---|");
    } else {
        let _ = writeln!(s, "| workload | instructions |");
        let _ = writeln!(s, "|---|---|");
    }
    for &(w, now, base) in rows {
        match base {
            Some(b) => {
                let change = 100.0 * (now as f64 / b as f64 - 1.0);
                let _ = writeln!(
                    s,
                    "| {w} | {} | {} | {change:+.1} % |",
                    thousands(now),
                    thousands(b)
                );
            }
            None if baseline.is_some() => {
                let _ = writeln!(s, "| {w} | {} | — | — |", thousands(now));
            }
            None => {
                let _ = writeln!(s, "| {w} | {} |", thousands(now));
            }
        }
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
}
