//! The command line at its boundary: exit codes, `error:` messages and the files `run` writes.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};
use towfleet_testkit::Scratch;

const CASE3: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper/case3.toml"
);

fn towfleet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_towfleet"))
        .args(args)
        .output()
        .expect("run towfleet")
}

fn scratch(name: &str) -> Scratch {
    Scratch::new("cli-tests", name)
}

/// Run with `args`, expect exit `code` and, for failures, an `error:` line containing `needle`.
fn check(args: &[&str], code: i32, needle: &str) -> Output {
    let out = towfleet(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: stderr {stderr}");
    if code != 0 {
        // Warnings (`warning: ...`) may come first; the failure is one `error: ` line.
        assert!(
            stderr.lines().any(|l| l.starts_with("error: ")),
            "{args:?}: stderr {stderr}"
        );
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in {stderr}"
        );
    }
    out
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    fs::write(&path, text).expect("write config");
    path.display().to_string()
}

#[test]
fn help_documents_the_exit_codes() {
    let out = check(&["--help"], 0, "");
    let help = String::from_utf8_lossy(&out.stdout);
    for line in [
        "Exit codes:",
        "0  success",
        "1  internal failure",
        "2  bad input",
        "3  output error",
    ] {
        assert!(help.contains(line), "--help lacks {line:?}:\n{help}");
    }
    for cmd in ["run", "check", "bench", "sweep"] {
        assert!(help.contains(cmd), "--help lacks {cmd}");
    }
}

#[test]
fn check_accepts_the_paper_case3() {
    let out = check(&["check", CASE3], 0, "");
    assert!(String::from_utf8_lossy(&out.stdout).contains("ok"));
}

#[test]
fn bad_input_exits_with_2() {
    let dir = scratch("bad");
    let unknown = write(&dir, "unknown.toml", "name = \"x\"\nbogus_field = 1\n");
    check(&["check", &unknown], 2, "bogus_field");
    let syntax = write(&dir, "syntax.toml", "name = \n");
    check(&["check", &syntax], 2, "syntax.toml");
    let missing = dir.join("missing.toml").display().to_string();
    check(&["check", &missing], 2, "missing.toml");
    check(&["run", &missing], 2, "missing.toml");
    check(&["bench", "--workload", "huge"], 2, "huge");
    check(
        &["bench", "--workload", "case3", "--repeat", "0"],
        2,
        "repeat",
    );
    check(&["frobnicate"], 2, "frobnicate");
}

/// `bench --repeat R` reports the median of R runs with the fastest and slowest beside it.
#[test]
fn bench_repeat_reports_the_median_and_the_range() {
    let out = check(
        &[
            "bench",
            "--workload",
            "medium",
            "--vehicles",
            "4",
            "--repeat",
            "3",
        ],
        0,
        "",
    );
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    let num = |k: &str| line[k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(line["runs"], 3);
    assert_eq!(line["vehicles"], 4);
    assert!(num("end_to_end_min_s") <= num("end_to_end_s"));
    assert!(num("end_to_end_s") <= num("end_to_end_max_s"));
    for key in [
        "workload",
        "steps",
        "vehicle_steps_per_s",
        "ns_per_vehicle_step",
        "wall_time_s",
        "peak_rss_mb",
    ] {
        assert!(!line[key].is_null(), "{key} missing");
    }
}

#[test]
fn an_unwritable_output_directory_exits_with_3() {
    let dir = scratch("unwritable");
    let blocker = write(&dir, "blocker", "a file, not a directory");
    let out = format!("{blocker}/run");
    check(&["run", CASE3, "--out", &out, "--no-plots"], 3, "blocker");
}

#[test]
fn run_without_config_runs_the_embedded_case3_and_writes_everything() {
    let dir = scratch("run");
    let out = check(&["run", "--out", &dir.display().to_string()], 0, "");
    let stdout = String::from_utf8_lossy(&out.stdout);
    for word in [
        "scenario",
        "target",
        "formation",
        "safety margin",
        "stalled",
        "output",
    ] {
        assert!(stdout.contains(word), "summary lacks {word:?}:\n{stdout}");
    }
    for file in [
        "trajectory.csv",
        "summary.json",
        "scene.json",
        "paths.svg",
        "paths.png",
        "distances.svg",
        "distances.png",
        "clearance.svg",
        "clearance.png",
        "yaw.svg",
        "yaw.png",
    ] {
        let len = fs::metadata(dir.join(file)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{file} missing or empty");
    }
    let csv = fs::read_to_string(dir.join("trajectory.csv")).expect("csv");
    assert!(csv.starts_with("t,vehicle,x,y,psi,u,v,r\n"));
}

#[test]
fn no_plots_writes_only_the_data() {
    let dir = scratch("no-plots");
    check(
        &[
            "run",
            CASE3,
            "--out",
            &dir.display().to_string(),
            "--no-plots",
        ],
        0,
        "",
    );
    let mut names: Vec<String> = fs::read_dir(&*dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, vec!["scene.json", "summary.json", "trajectory.csv"]);
}

// ---------------------------------------------------------------------------------------------
// Bad configuration files at the command line: `check` and `run` both exit 2 with an `error:`
// line naming the file and the line (issue 5). Each case is the paper's Case 3 with one change.

/// The paper's Case 3 with the single occurrence of `old` replaced by `new`.
fn case3_with(old: &str, new: &str) -> String {
    let text = fs::read_to_string(CASE3).expect("read case3");
    assert_eq!(
        text.matches(old).count(),
        1,
        "{old:?} must occur once in case3.toml"
    );
    text.replacen(old, new, 1)
}

/// 1-based line of the single line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    let hits: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains(needle))
        .map(|(i, _)| i + 1)
        .collect();
    assert_eq!(hits.len(), 1, "{needle:?} on lines {hits:?}");
    hits[0]
}

/// Write case3 with `old` → `new` as `name`, then expect `check` and `run` to exit 2 with
/// `<file>:<line of offending>:` and `words` in the message, and `run` to create no output.
fn rejects(name: &str, old: &str, new: &str, offending: &str, words: &[&str]) {
    let dir = scratch(&format!("reject-{name}"));
    let text = case3_with(old, new);
    let path = write(&dir, &format!("{name}.toml"), &text);
    let located = format!("{path}:{}:", line_of(&text, offending));
    let out_dir = dir.join("out").display().to_string();
    for args in [
        vec!["check", path.as_str()],
        vec![
            "run",
            path.as_str(),
            "--out",
            out_dir.as_str(),
            "--no-plots",
        ],
    ] {
        let out = check(&args, 2, &located);
        let stderr = String::from_utf8_lossy(&out.stderr);
        for w in words {
            assert!(stderr.contains(w), "{args:?}: {w:?} not in {stderr}");
        }
        assert!(
            out.stdout.is_empty(),
            "{args:?}: stdout {:?}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    assert!(
        !dir.join("out").exists(),
        "run wrote output for a bad config"
    );
}

#[test]
fn unknown_nested_field_exits_2_with_file_and_line() {
    rejects(
        "unknown-field",
        "speed = 1.0              # m/s",
        "speeed = 1.0              # m/s",
        "speeed",
        &["unknown field", "speeed"],
    );
}

#[test]
fn negative_radius_exits_2_with_file_line_and_field() {
    rejects(
        "negative-radius",
        "radius = 0.4             # m",
        "radius = -0.4",
        "radius = -0.4",
        &["obstacles[0].radius", "-0.4"],
    );
}

#[test]
fn vehicle_inside_an_obstacle_exits_2_with_file_line_and_field() {
    rejects(
        "inside-obstacle",
        "initial = [0.0, -1.0, -1.5707963267948966]",
        "initial = [6.1, 0.0, 0.0]",
        "initial = [6.1, 0.0, 0.0]",
        &["vehicles[2].initial", "auv2", "safety distance"],
    );
}

#[test]
fn unknown_method_exits_2_with_file_and_line() {
    rejects(
        "unknown-method",
        "method = \"nsb\"",
        "method = \"magic\"",
        "magic",
        &["magic", "nsb"],
    );
}

#[test]
fn zero_time_step_exits_2_with_file_line_and_field() {
    rejects(
        "zero-dt",
        "dt = 0.01            # s",
        "dt = 0.0",
        "dt = 0.0",
        &["simulation.dt", "> 0"],
    );
}

#[test]
fn a_missing_config_file_exits_2() {
    let dir = scratch("missing-file");
    let missing = dir.join("nope.toml").display().to_string();
    check(&["check", &missing], 2, "cannot read");
    let out = dir.join("out").display().to_string();
    check(&["run", &missing, "--out", &out], 2, "nope.toml");
    assert!(!dir.join("out").exists());
}

#[test]
fn check_accepts_every_paper_config() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper");
    let mut seen = 0;
    for entry in fs::read_dir(dir).expect("configs/paper") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = check(&["check", &path.display().to_string()], 0, "");
            assert!(String::from_utf8_lossy(&out.stdout).contains(": ok"));
            seen += 1;
        }
    }
    assert!(seen >= 5, "only {seen} paper configs");
}

#[test]
fn an_output_directory_under_proc_exits_with_3() {
    check(
        &[
            "run",
            CASE3,
            "--out",
            "/proc/towfleet-forbidden/run",
            "--no-plots",
        ],
        3,
        "cannot write /proc/towfleet-forbidden/run",
    );
}

#[test]
fn a_bad_config_is_reported_before_an_unwritable_output_directory() {
    let dir = scratch("bad-and-unwritable");
    let bad = write(
        &dir,
        "bad.toml",
        &case3_with("dt = 0.01            # s", "dt = -1.0"),
    );
    check(
        &["run", &bad, "--out", "/proc/towfleet-forbidden/run"],
        2,
        "simulation.dt",
    );
}

#[test]
fn a_step_count_too_large_to_run_exits_2() {
    let dir = scratch("too-many-steps");
    let out = dir.join("out").display().to_string();
    // 1e17 steps: the recording's capacity cannot be allocated.
    let long = write(
        &dir,
        "long.toml",
        &case3_with("duration = 60.0      # s", "duration = 1e15"),
    );
    check(
        &["run", &long, "--out", &out, "--no-plots"],
        2,
        "simulation.duration",
    );
    // duration/dt saturates u64: the record count overflows.
    let tiny = write(
        &dir,
        "tiny.toml",
        &case3_with("dt = 0.01            # s", "dt = 1e-300"),
    );
    check(
        &["run", &tiny, "--out", &out, "--no-plots"],
        2,
        "simulation.dt",
    );
}

/// The `[[stack]]` section: an unknown task name, a parameter of the wrong type and a level
/// with no task are bad input (exit 2) naming the file, the line and the field; a valid stack
/// runs, and the summary names it.
#[test]
fn stack_errors_name_file_line_and_field() {
    let dir = scratch("stack");
    let base = fs::read_to_string(CASE3).expect("case3");
    let with_stack = |stack: &str| format!("{base}\n{stack}");
    let unknown = write(
        &dir,
        "unknown-task.toml",
        &with_stack("[[stack]]\ntasks = [\"obstacles\", \"teleport\"]\n"),
    );
    let text = fs::read_to_string(&unknown).expect("read");
    let line = text
        .lines()
        .position(|l| l.contains("teleport"))
        .expect("line")
        + 1;
    check(
        &["check", &unknown],
        2,
        &format!("unknown-task.toml:{line}: stack[0].tasks[1]: unknown task `teleport`"),
    );
    let wrong = write(
        &dir,
        "wrong-type.toml",
        &with_stack("[[stack]]\ntasks = [{ type = \"comm-range\", range = \"far\" }]\n"),
    );
    check(
        &["check", &wrong],
        2,
        "stack[0].tasks[0].range: task `comm-range`: invalid type",
    );
    let empty = write(
        &dir,
        "empty-level.toml",
        &with_stack("[[stack]]\ntasks = []\n"),
    );
    check(
        &["check", &empty],
        2,
        "stack[0].tasks: level 0 of the stack has no task",
    );
    let good = write(
        &dir,
        "good.toml",
        &with_stack(
            "[[stack]]\ntasks = [\"obstacles\", { type = \"comm-range\", range = 6.0 }]\n[[stack]]\ntasks = [\"mission\"]\n",
        ),
    );
    let out = dir.join("good-run");
    check(
        &[
            "run",
            &good,
            "--no-plots",
            "--out",
            &out.display().to_string(),
        ],
        0,
        "",
    );
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(summary["stack"], "(obstacles + comm-range) / mission");
    assert!(summary["reached_target"].as_bool().expect("bool"));
}

/// `towfleet run CONFIG --out OUT --no-plots`, expected to succeed: its report (stdout).
fn run_report(config: &str, out: &Path) -> String {
    let out = check(
        &[
            "run",
            config,
            "--out",
            &out.display().to_string(),
            "--no-plots",
        ],
        0,
        "",
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A tow run's summary names the tensions, and a secondary cable that hung taut and vertical
/// is called out (the shipped ship turn with the towfish held at 15.2 m, 14.8 m above its
/// depressor on a 15 m cable; found black-box: 1.2 kN at the towfish, unwarned).
#[test]
fn a_taut_vertical_secondary_is_called_out() {
    let ship_turn = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/tow/ship-turn.toml"
    );
    let text = fs::read_to_string(ship_turn).expect("read ship-turn");
    let dir = scratch("taut-secondary");
    for (depth, taut) in [("28.0", false), ("15.2", true)] {
        let config = write(
            &dir,
            &format!("ship-turn-{depth}.toml"),
            &text.replace("depth = 28.0 ", &format!("depth = {depth} ")),
        );
        let out_dir = dir.join(format!("run-{depth}"));
        let stdout = run_report(&config, &out_dir);
        let line = stdout
            .lines()
            .find(|l| l.starts_with("tow "))
            .unwrap_or_else(|| panic!("no tow line in {stdout}"));
        assert!(line.contains("towfish tension"), "{line}");
        assert_eq!(line.contains("TAUT"), taut, "depth {depth}: {line}");
    }
}

/// A vehicle whose centre reached a wall is a COLLISION line of `run`'s report, naming the
/// vehicle, the wall and the time; the exit code stays 0 (the run itself worked). A run
/// whose walls held has no such line.
#[test]
fn a_vehicle_that_reaches_a_wall_is_reported_as_a_collision() {
    let scene = |sway: &str| {
        format!(
            "name = \"slide\"\n[simulation]\ndt = 0.05\nduration = 5.0\n[mission]\nspeed = 1.0\n\
             [[vehicles]]\nname = \"s0\"\nmodel = \"marine\"\npreset = \"small_auv\"\n\
             initial = [0.0, 0.0, 1.5707963267948966]\ntarget = [0.0, 10.0]\n\
             velocity = [0.0, {sway}, 0.0]\n[[polylines]]\nname = \"quay\"\nmargin = 0.3\n\
             points = [[0.85, -30.0], [0.85, 30.0]]\n"
        )
    };
    let dir = scratch("collision");
    for (sway, collides) in [("-1.5", true), ("0.0", false)] {
        let config = write(&dir, &format!("slide{sway}.toml"), &scene(sway));
        let out_dir = dir.join(format!("run{sway}"));
        let stdout = run_report(&config, &out_dir);
        let line = stdout.lines().find(|l| l.starts_with("COLLISION"));
        assert_eq!(line.is_some(), collides, "sway {sway}: {stdout}");
        if let Some(line) = line {
            assert!(
                line.contains("s0 crossed polyline 'quay' at t = "),
                "{line}"
            );
        }
    }
}
