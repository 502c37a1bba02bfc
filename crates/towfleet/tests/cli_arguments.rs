//! Every numeric argument of every subcommand at its edges (0, 1, the largest accepted, just
//! above, huge, negative, garbage), run through the built binary: no argument panics (exit
//! 101), a bad one exits 2 with an `error:` line, a good one exits 0. `run` and `check` take no
//! numeric argument; their path arguments get the degenerate values instead.

use std::process::{Command, Output};

fn towfleet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_towfleet"))
        .args(args)
        .env("TOWFLEET_PROGRESS", "never")
        .output()
        .expect("run towfleet")
}

/// Runs `args` and checks the exit code: `Some(0)` for success, `Some(2)` for bad input with an
/// `error:` line mentioning `needle`.
fn expect(args: &[&str], code: i32, needle: &str) -> Output {
    let out = towfleet(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("panicked"),
        "{args:?} panicked (exit {:?}): {stderr}",
        out.status.code()
    );
    assert_ne!(out.status.code(), Some(101), "{args:?}: {stderr}");
    assert_eq!(out.status.code(), Some(code), "{args:?}: stderr {stderr}");
    if code != 0 {
        assert!(
            stderr.lines().any(|l| l.starts_with("error: ")),
            "{args:?}: no error line in {stderr}"
        );
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in {stderr}"
        );
    }
    out
}

/// Values no numeric argument accepts, for every argument.
const GARBAGE: [&str; 8] = [
    "-1",
    "-18446744073709551616",
    "18446744073709551616",
    "abc",
    "",
    "1e3",
    "2.5",
    "0x10",
];

const WORKLOADS: [&str; 4] = ["case3", "medium", "large", "crowd"];

/// `--vehicles`: 1 to 100,000 for the swarms; no value at all for case3 (the paper's scene).
#[test]
fn vehicles_at_its_edges() {
    for workload in WORKLOADS {
        let base = ["bench", "--workload", workload];
        let with = |v: &'static str| {
            let mut a = base.to_vec();
            a.extend(["--vehicles", v]);
            a
        };
        for v in ["0", "100001", "18446744073709551615", "1000000000"] {
            expect(&with(v), 2, "--vehicles");
        }
        for v in GARBAGE {
            // clap's own messages: an invalid value, or `-1` taken for an unknown flag.
            expect(&with(v), 2, "");
        }
        if workload == "case3" {
            expect(&with("1"), 2, "case3 is the paper's scene");
            expect(&with("3"), 2, "case3 is the paper's scene");
        } else {
            for v in ["1", "2", "3", "5"] {
                let out = expect(&with(v), 0, "");
                let line: serde_json::Value =
                    serde_json::from_slice(&out.stdout).expect("one JSON line");
                assert_eq!(line["vehicles"].as_u64(), v.parse().ok(), "{workload} {v}");
            }
        }
    }
}

/// `coast` is a fixed scene of 100 vehicles along its coastline, as `case3` is the paper's:
/// a vehicle count is refused before anything is built (the workload's runs themselves are
/// timed by `cargo xtask bench`, and covered by `towfleet-sim`'s tests).
#[test]
fn coast_takes_no_vehicle_count() {
    for v in ["1", "100"] {
        expect(
            &["bench", "--workload", "coast", "--vehicles", v],
            2,
            "coast is a fixed scene",
        );
    }
}

/// `--threads`: 0 (the machine's parallelism) to 256, capped at the machine and one thread per
/// 512 vehicles with a warning naming the requested and used counts; above 256, exit 2.
#[test]
fn threads_at_its_edges() {
    for workload in WORKLOADS {
        let mut base = vec!["bench", "--workload", workload];
        if workload != "case3" {
            base.extend(["--vehicles", "2"]);
        }
        let with = |t: &'static str| {
            let mut a = base.clone();
            a.extend(["--threads", t]);
            a
        };
        for t in ["257", "5000", "18446744073709551615"] {
            expect(&with(t), 2, "--threads");
        }
        for t in GARBAGE {
            expect(&with(t), 2, "");
        }
        for t in ["0", "1"] {
            let out = expect(&with(t), 0, "");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(!stderr.contains("threads than useful"), "{stderr}");
            let line: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
            assert_eq!(
                line["threads"], 1,
                "a scene of 2 or 3 vehicles runs on one thread"
            );
        }
        for t in ["2", "256"] {
            let out = expect(&with(t), 0, "");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(
                stderr.contains(&format!(
                    "--threads = {t} asks for more threads than useful: 1 used"
                )),
                "{workload} --threads {t}: {stderr}"
            );
            let line: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
            assert_eq!(line["threads"], 1);
        }
    }
}

/// `--repeat`: 1 to 10,000 (10,000 runs are not timed here: the upper bound is checked by the
/// value just above it).
#[test]
fn repeat_at_its_edges() {
    for workload in WORKLOADS {
        let mut base = vec!["bench", "--workload", workload];
        if workload != "case3" {
            base.extend(["--vehicles", "1"]);
        }
        let with = |r: &'static str| {
            let mut a = base.clone();
            a.extend(["--repeat", r]);
            a
        };
        for r in ["0", "10001", "4294967296", "18446744073709551615"] {
            expect(&with(r), 2, "--repeat");
        }
        for r in GARBAGE {
            expect(&with(r), 2, "");
        }
        let out = expect(&with("2"), 0, "");
        let line: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        assert_eq!(line["runs"], 2);
    }
}

/// The path arguments of `run` and `check` at their degenerate values: empty, the current
/// folder, the root.
#[test]
fn paths_at_their_edges() {
    expect(&["check", ""], 2, "error");
    expect(&["check", "/"], 2, "error");
    expect(&["run", ""], 2, "error");
    expect(&["run", "--out", "", "--no-plots"], 2, "--out");
    for out in [".", "..", "/"] {
        expect(
            &["run", "--out", out, "--no-plots"],
            2,
            "not a towfleet run folder",
        );
    }
}

/// `numerics.threads` in the configuration is capped as `--threads` is, with the warning.
#[test]
fn configured_threads_are_capped_with_a_warning() {
    let dir = std::env::temp_dir().join(format!("towfleet-cli-arguments-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let case3 = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper/case3.toml"
    );
    let text = std::fs::read_to_string(case3).expect("case3").replacen(
        "integrator = \"rk4\"",
        "integrator = \"rk4\"\nthreads = 600",
        1,
    );
    assert!(text.contains("threads = 600"));
    let config = dir.join("threads.toml");
    std::fs::write(&config, text).expect("write");
    let out = dir.join("out").display().to_string();
    let config = config.display().to_string();
    let run = expect(&["run", &config, "--out", &out, "--no-plots"], 0, "");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains(
            "warning: simulation.threads = 600 asks for more threads than useful: 1 used \
             (capped at one thread per 512 vehicles, rounded up; 3 vehicles"
        ),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
