//! `towfleet check` on the inputs of issue 13 (the strict and bounded input side): every one
//! is refused with exit code 2 and an `error:` line naming the file, and none hangs: a FIFO
//! and `/dev/zero` are refused from their metadata, without being opened or read.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `towfleet check PATH`, killed after `limit` (then `None`).
fn check_within(path: &Path, limit: Duration) -> Option<Output> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_towfleet"))
        .arg("check")
        .arg(path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run towfleet");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return Some(child.wait_with_output().expect("output"));
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn assert_refused(path: &Path, words: &[&str]) {
    let out = check_within(path, Duration::from_secs(20))
        .unwrap_or_else(|| panic!("towfleet check {} did not return", path.display()));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}: {stderr}", path.display());
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(
        stderr.contains(&path.display().to_string()),
        "no file in {stderr}"
    );
    for w in words {
        assert!(stderr.contains(w), "{w:?} not in {stderr}");
    }
}

#[cfg(unix)]
#[test]
fn a_device_and_a_fifo_are_refused_without_reading() {
    assert_refused(Path::new("/dev/zero"), &["not a regular file"]);
    let dir = std::env::temp_dir().join(format!("towfleet-exit-codes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let fifo = dir.join("scenario.toml");
    let made = Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if made {
        assert_refused(&fifo, &["not a regular file (a FIFO)"]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The regression inputs of the sim crate's mutation suite, each refused with exit 2 (the ones
/// whose first line expects an error).
#[test]
fn the_issue_inputs_exit_with_code_2() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../sim/tests/fuzz-regressions");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).expect("regression folder") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("reads");
        if text.starts_with("# expect: ok") {
            continue;
        }
        assert_refused(&path, &[]);
        seen += 1;
    }
    assert!(seen >= 8, "{seen} inputs");
}
