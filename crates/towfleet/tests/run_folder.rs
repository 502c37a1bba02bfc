//! Whole output folders through the built binary: a second run into a folder leaves only its
//! own files, a folder that is not a run folder is refused and left untouched, a concurrent run
//! is refused while the lock is held, a stale lock is taken over, SIGINT and SIGTERM remove the
//! temporary folder (exit 130 and 143) and leave an earlier run as it was, and an unwritable
//! output location fails before the simulation starts.
//!
//! Long runs are watched through their progress bar (`TOWFLEET_PROGRESS=always` draws it on a
//! pipe): a bar on stderr shows that the simulation is under way, its absence that it never
//! started.
#![cfg(unix)]

use std::fs;
use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use towfleet_testkit::Scratch;

const CASE3: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper/case3.toml"
);

/// Longest a watched run may take to show its first progress bar (a failsafe, not a
/// measurement: the bar appears after about a second).
const PATIENCE: Duration = Duration::from_secs(120);

fn command(args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_towfleet"));
    cmd.args(args).env("TOWFLEET_PROGRESS", "always");
    cmd
}

fn towfleet(args: &[&str]) -> Output {
    command(args).output().expect("run towfleet")
}

fn scratch(name: &str) -> Scratch {
    Scratch::new("run-folder-tests", name)
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Case 3 for 100,000 simulated seconds (10⁷ steps) without stopping at the target: several
/// seconds of simulation even in an optimised build, a small recording.
fn long_config(dir: &Path) -> String {
    let text = fs::read_to_string(CASE3).expect("case3");
    let text = text
        .replacen(
            "duration = 60.0      # s",
            "duration = 100000.0\nrecord_every = 1000",
            1,
        )
        .replacen(
            "formed_threshold = 0.05  # m",
            "formed_threshold = 0.05\nstop_at_target = false",
            1,
        );
    assert!(text.contains("stop_at_target = false") && text.contains("record_every = 1000"));
    let path = dir.join("long.toml");
    fs::write(&path, text).expect("write config");
    s(&path)
}

/// A progress bar line on stderr: the simulation is under way.
fn shows_progress(stderr: &str) -> bool {
    stderr.contains("% t = ")
}

/// A run started in the background, its stderr collected as it comes.
struct Watched {
    child: Child,
    stderr: Arc<Mutex<Vec<u8>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Watched {
    fn start(args: &[&str]) -> Self {
        let mut child = command(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn towfleet");
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let mut pipe = child.stderr.take().expect("stderr");
        let sink = Arc::clone(&stderr);
        let reader = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = pipe.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock().expect("lock").extend_from_slice(&buf[..n]);
            }
        });
        Watched {
            child,
            stderr,
            reader: Some(reader),
        }
    }

    fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.stderr.lock().expect("lock")).into_owned()
    }

    /// Waits until the run draws its progress bar.
    fn wait_for_progress(&mut self) {
        let start = Instant::now();
        while !shows_progress(&self.stderr()) {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                panic!(
                    "the run ended ({status}) before any progress: {}",
                    self.stderr()
                );
            }
            assert!(start.elapsed() < PATIENCE, "no progress: {}", self.stderr());
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn signal(&self, name: &str) {
        let ok = Command::new("kill")
            .args(["-s", name, &self.child.id().to_string()])
            .status()
            .expect("kill")
            .success();
        assert!(ok, "kill -s {name} failed");
    }

    /// Waits for the end of the run: its exit code and its whole stderr.
    fn wait(mut self) -> (Option<i32>, String) {
        let code = self.child.wait().expect("wait").code();
        if let Some(reader) = self.reader.take() {
            reader.join().expect("stderr reader");
        }
        (code, self.stderr())
    }
}

impl Drop for Watched {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The hidden entries towfleet keeps beside `out` while it runs: none once it is over.
fn leftovers(parent: &Path, out: &str) -> Vec<String> {
    entries(parent)
        .into_iter()
        .filter(|e| e.starts_with(&format!(".{out}.")))
        .collect()
}

const RUN_FILES: [&str; 11] = [
    "clearance.png",
    "clearance.svg",
    "distances.png",
    "distances.svg",
    "paths.png",
    "paths.svg",
    "scene.json",
    "summary.json",
    "trajectory.csv",
    "yaw.png",
    "yaw.svg",
];

#[test]
fn a_second_run_leaves_only_its_own_files() {
    let dir = scratch("second");
    let out = dir.join("out");
    let first = towfleet(&["run", CASE3, "--out", &s(&out)]);
    assert_eq!(first.status.code(), Some(0));
    assert_eq!(entries(&out), RUN_FILES);
    // A shorter run without plots: only its CSV, summary and scene remain, no plot of the
    // first.
    let text = fs::read_to_string(CASE3).expect("case3").replacen(
        "duration = 60.0      # s",
        "duration = 5.0",
        1,
    );
    let short = dir.join("short.toml");
    fs::write(&short, text).expect("write");
    let second = towfleet(&["run", &s(&short), "--out", &s(&out), "--no-plots"]);
    assert_eq!(
        second.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    assert_eq!(
        entries(&out),
        ["scene.json", "summary.json", "trajectory.csv"]
    );
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(summary["steps"], 500, "the second run's summary");
    let csv = fs::read_to_string(out.join("trajectory.csv")).expect("csv");
    let last_t: f64 = csv
        .lines()
        .last()
        .and_then(|l| l.split(',').next())
        .and_then(|t| t.parse().ok())
        .expect("last time");
    assert!(
        last_t <= 5.0 + 1e-9,
        "the second run's trajectory: {last_t}"
    );
    assert!(leftovers(&dir, "out").is_empty(), "{:?}", entries(&dir));
}

#[test]
fn a_folder_that_is_not_a_run_folder_is_refused_and_left_untouched() {
    let dir = scratch("foreign");
    // A folder of one's own: refused before anything runs, every file kept.
    let mine = dir.join("mine");
    fs::create_dir(&mine).expect("mkdir");
    fs::write(mine.join("notes.txt"), "keep me").expect("write");
    // A run folder with a file of one's own added.
    let run = dir.join("run");
    assert_eq!(
        towfleet(&["run", CASE3, "--out", &s(&run), "--no-plots"])
            .status
            .code(),
        Some(0)
    );
    fs::write(run.join("analysis.py"), "print(1)").expect("write");
    // A file, and a symbolic link to a run folder.
    let file = dir.join("file");
    fs::write(&file, "a file").expect("write");
    let link = dir.join("link");
    std::os::unix::fs::symlink(&run, &link).expect("symlink");
    for (target, reason) in [
        (&mine, "notes.txt"),
        (&run, "analysis.py"),
        (&file, "is a file"),
        (&link, "symbolic link"),
    ] {
        let out = towfleet(&["run", CASE3, "--out", &s(target)]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {stderr}", target.display());
        assert!(
            stderr.contains("not a towfleet run folder") && stderr.contains(reason),
            "{stderr}"
        );
    }
    assert_eq!(
        fs::read_to_string(mine.join("notes.txt")).expect("kept"),
        "keep me"
    );
    assert_eq!(entries(&mine), ["notes.txt"]);
    assert_eq!(
        entries(&run),
        [
            "analysis.py",
            "scene.json",
            "summary.json",
            "trajectory.csv"
        ]
    );
    assert_eq!(fs::read_to_string(&file).expect("kept"), "a file");
    // `--out .` in a folder of one's own.
    let out = command(&["run", CASE3, "--out", "."])
        .current_dir(&mine)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(entries(&mine), ["notes.txt"]);
    let names = entries(&dir);
    assert!(
        names.iter().all(|n| !n.starts_with('.')),
        "nothing left beside: {names:?}"
    );
}

#[test]
fn a_concurrent_run_is_refused_while_the_lock_is_held() {
    let dir = scratch("concurrent");
    let config = long_config(&dir);
    let out = dir.join("out");
    let mut first = Watched::start(&["run", &config, "--out", &s(&out), "--no-plots"]);
    first.wait_for_progress();
    let lock = dir.join(".out.lock");
    assert_eq!(
        fs::read_to_string(&lock).expect("lock").trim(),
        first.child.id().to_string()
    );
    let second = towfleet(&["run", CASE3, "--out", &s(&out), "--no-plots"]);
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains(&format!("another towfleet run (pid {})", first.child.id()))
            && stderr.contains(".out.lock"),
        "{stderr}"
    );
    assert!(!shows_progress(&stderr), "the second run did not simulate");
    first.signal("TERM");
    assert_eq!(first.wait().0, Some(143));
    assert!(!out.exists(), "no run finished");
    assert!(leftovers(&dir, "out").is_empty(), "{:?}", entries(&dir));
    // Once the first is gone, the folder is free.
    let third = towfleet(&["run", CASE3, "--out", &s(&out), "--no-plots"]);
    assert_eq!(third.status.code(), Some(0));
}

#[test]
fn a_stale_lock_is_taken_over() {
    let dir = scratch("stale");
    let out = dir.join("out");
    // Left by a run that was killed: nobody holds its advisory lock. Its temporary folder is
    // removed too; a folder of the same pattern with a foreign file in it is not.
    fs::write(dir.join(".out.lock"), "4194303\n").expect("write");
    let killed = dir.join(".out.tmp-4194303");
    fs::create_dir(&killed).expect("mkdir");
    fs::write(killed.join(".trajectory.csv.tmp-4194303"), "t,vehicle").expect("write");
    let foreign = dir.join(".out.tmp-4194302");
    fs::create_dir(&foreign).expect("mkdir");
    fs::write(foreign.join("notes.txt"), "keep me").expect("write");
    let run = towfleet(&["run", CASE3, "--out", &s(&out), "--no-plots"]);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert_eq!(
        entries(&out),
        ["scene.json", "summary.json", "trajectory.csv"]
    );
    assert!(
        !killed.exists(),
        "the killed run's temporary folder is removed"
    );
    assert_eq!(leftovers(&dir, "out"), [".out.tmp-4194302"]);
    assert_eq!(entries(&foreign), ["notes.txt"]);
}

/// A signal during the output phase (the CSV of 3·10⁶ rows, then the plots) removes the
/// temporary folder with what was written so far.
#[test]
fn a_signal_while_writing_the_files_removes_them() {
    let dir = scratch("signal-writing");
    let text = fs::read_to_string(CASE3)
        .expect("case3")
        .replacen("duration = 60.0      # s", "duration = 10000.0", 1)
        .replacen(
            "formed_threshold = 0.05  # m",
            "formed_threshold = 0.05\nstop_at_target = false",
            1,
        );
    let config = dir.join("big.toml");
    fs::write(&config, text).expect("write");
    let out = dir.join("out");
    let mut run = Watched::start(&["run", &s(&config), "--out", &s(&out)]);
    let start = Instant::now();
    while !run.stderr().contains("writing trajectory.csv") {
        if let Some(status) = run.child.try_wait().expect("try_wait") {
            panic!("ended ({status}) before writing: {}", run.stderr());
        }
        assert!(start.elapsed() < PATIENCE, "never wrote: {}", run.stderr());
        std::thread::sleep(Duration::from_millis(10));
    }
    let temp = dir.join(format!(".out.tmp-{}", run.child.id()));
    assert!(temp.is_dir(), "the run writes into {}", temp.display());
    run.signal("INT");
    let (exit, stderr) = run.wait();
    assert_eq!(exit, Some(130), "{stderr}");
    assert!(stderr.contains("interrupted by SIGINT"), "{stderr}");
    assert!(!temp.exists() && !out.exists());
    assert!(leftovers(&dir, "out").is_empty(), "{:?}", entries(&dir));
}

#[test]
fn sigint_and_sigterm_remove_the_temporary_folder_and_keep_the_earlier_run() {
    let dir = scratch("signals");
    let config = long_config(&dir);
    let out = dir.join("out");
    assert_eq!(
        towfleet(&["run", CASE3, "--out", &s(&out)]).status.code(),
        Some(0)
    );
    let before = fs::read(out.join("summary.json")).expect("summary");
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let mut run = Watched::start(&["run", &config, "--out", &s(&out)]);
        run.wait_for_progress();
        let temp = dir.join(format!(".out.tmp-{}", run.child.id()));
        assert!(temp.is_dir(), "the run writes into {}", temp.display());
        run.signal(signal);
        let (exit, stderr) = run.wait();
        assert_eq!(exit, Some(code), "SIG{signal}: {stderr}");
        assert!(
            stderr.contains(&format!("interrupted by SIG{signal}")),
            "{stderr}"
        );
        assert!(!temp.exists(), "SIG{signal} left {}", temp.display());
        assert!(leftovers(&dir, "out").is_empty(), "{:?}", entries(&dir));
        assert_eq!(entries(&out), RUN_FILES, "the earlier run is whole");
        assert_eq!(fs::read(out.join("summary.json")).expect("summary"), before);
    }
}

#[test]
fn an_unwritable_output_location_fails_before_the_simulation() {
    let dir = scratch("unwritable");
    let config = long_config(&dir);
    let blocker = dir.join("blocker");
    fs::write(&blocker, "a file, not a folder").expect("write");
    // A name the folder itself could take (250 bytes), but not its temporary folder beside.
    let long_name = dir.join("n".repeat(250));
    let cases = [
        (s(&blocker.join("run")), "blocker"),
        ("/proc/towfleet-forbidden/run".to_string(), "/proc"),
        (s(&long_name), "nnnn"),
        (format!("{}/{}/run", s(&dir), "d".repeat(300)), "ddd"),
    ];
    for (out, needle) in cases {
        let run = towfleet(&["run", &config, "--out", &out, "--no-plots"]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(3), "{out}: {stderr}");
        assert!(stderr.contains("error: cannot write"), "{stderr}");
        assert!(stderr.contains(needle), "{needle} not in {stderr}");
        // A simulation of several seconds would have drawn its bar after one.
        assert!(!shows_progress(&stderr), "{out}: simulated first: {stderr}");
    }
    assert!(!long_name.exists());
    assert_eq!(entries(&dir), ["blocker", "long.toml"]);
}
