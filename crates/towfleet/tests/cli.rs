//! The command line at its boundary: exit codes, `error:` messages and the files `run` writes.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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
    let dir =
        std::env::temp_dir().join(format!("towfleet-cli-tests-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("create scratch dir");
    Scratch(dir)
}

/// A fresh, empty directory for one test, removed when dropped.
struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// Run with `args`, expect exit `code` and, for failures, an `error:` line containing `needle`.
fn check(args: &[&str], code: i32, needle: &str) -> Output {
    let out = towfleet(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: stderr {stderr}");
    if code != 0 {
        assert!(stderr.starts_with("error: "), "{args:?}: stderr {stderr}");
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
    for cmd in ["run", "check", "bench"] {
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
    check(&["frobnicate"], 2, "frobnicate");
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
        "paths.svg",
        "paths.png",
        "distances.svg",
        "distances.png",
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
    assert_eq!(names, vec!["summary.json", "trajectory.csv"]);
}
