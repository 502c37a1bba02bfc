//! `towfleet sweep` at its boundary: a run computed alone (`--only K`) is the same bytes as
//! in the whole sweep, and so is `towfleet run` of its written scenario; two shards merged are
//! the unsharded results byte for byte; a restart recomputes only the missing chunk; SIGTERM
//! keeps the finished chunks; merge refuses other specs, overlapping and missing shards; bad
//! specs exit 2 naming the file, the line and the field.

use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};
use towfleet_testkit::Scratch;

const CASE3: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper/case3.toml"
);

fn towfleet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_towfleet"))
        .args(args)
        .env("TOWFLEET_PROGRESS", "never")
        .output()
        .expect("run towfleet")
}

/// Runs and expects exit `code`; for a failure, an `error:` line holding every needle.
fn check(args: &[&str], code: i32, needles: &[&str]) -> Output {
    let out = towfleet(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: stderr {stderr}");
    if code != 0 {
        let error = stderr
            .lines()
            .find(|l| l.starts_with("error: "))
            .unwrap_or_else(|| panic!("{args:?}: no error line in {stderr}"));
        for n in needles {
            assert!(stderr.contains(n), "{args:?}: {n:?} not in {error}");
        }
    }
    out
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A small sweep of the kinematic Case 3: 2 gains × 2 obstacle positions × 3 repetitions of
/// jittered obstacles and headings, 4 runs per chunk (3 chunks).
fn tiny(dir: &Path, extra: &str) -> String {
    let text = format!(
        "name = \"tiny\"\nbase = {CASE3:?}\nseed = 7\nrepetitions = 3\nchunk = 4\n\
         [set.simulation]\nduration = 24.0\n\
         [[axes]]\nfield = \"avoidance.gain\"\nvalues = [0.5, 1.0]\n\
         [[axes]]\nname = \"obstacle 1\"\nfield = \"obstacles[1].centre\"\nvalues = [[7.0, 3.0], [7.5, 2.5]]\n\
         [perturb]\nobstacle_centre = {{ distribution = \"normal\", sigma = 0.05 }}\n\
         initial_heading = {{ distribution = \"uniform\", low = -0.1, high = 0.1 }}\n{extra}"
    );
    let path = dir.join("tiny.toml");
    fs::write(&path, text).expect("write spec");
    path.display().to_string()
}

fn read(path: &Path) -> String {
    fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn one_run_alone_is_the_same_row_and_the_same_summary() {
    let dir = Scratch::new("sweep-tests", "only");
    let spec = tiny(&dir, "");
    let full = dir.join("full");
    check(
        &["sweep", &spec, "--out", &full.display().to_string()],
        0,
        &[],
    );
    let results = read(&full.join("results.csv"));
    let lines: Vec<&str> = results.lines().collect();
    assert_eq!(lines.len(), 13, "a header and 12 rows");
    for k in [0usize, 5, 11] {
        let only = stdout(&check(&["sweep", &spec, "--only", &k.to_string()], 0, &[]));
        let only: Vec<&str> = only.lines().collect();
        assert_eq!(only, vec![lines[0], lines[k + 1]], "run {k}");
    }
    // Run 5's scenario written out and run by `towfleet run`: its summary.json is the row.
    let scenario = stdout(&check(&["sweep", &spec, "--write-scenario", "5"], 0, &[]));
    assert!(
        scenario.starts_with("# Run 5 of sweep 'tiny'"),
        "{scenario}"
    );
    let file = dir.join("run5.toml");
    fs::write(&file, &scenario).expect("write");
    let run = dir.join("run5");
    check(
        &[
            "run",
            &file.display().to_string(),
            "--out",
            &run.display().to_string(),
            "--no-plots",
        ],
        0,
        &[],
    );
    let summary: serde_json::Value =
        serde_json::from_str(&read(&run.join("summary.json"))).expect("json");
    let header: Vec<&str> = lines[0].split(',').collect();
    let row = parse_row(lines[6]);
    let cell = |name: &str| &row[header.iter().position(|h| *h == name).expect(name)];
    let mut compared = 0;
    for (key, value) in summary.as_object().expect("object") {
        match value {
            serde_json::Value::Number(n) if key != "wall_time_s" => {
                let x = n.as_f64().expect("number");
                let y: f64 = cell(key).parse().expect("a number cell");
                assert_eq!(x.to_bits(), y.to_bits(), "{key}: {x} vs {y}");
                compared += 1;
            }
            serde_json::Value::Bool(b) => {
                assert_eq!(cell(key), &b.to_string(), "{key}");
                compared += 1;
            }
            serde_json::Value::Array(_) => {
                let cell: serde_json::Value = serde_json::from_str(cell(key)).expect("json cell");
                assert_eq!(&cell, value, "{key}");
                compared += 1;
            }
            _ => {}
        }
    }
    assert!(compared >= 15, "only {compared} fields compared");
}

/// The cells of one CSV line (quotes as the results write them).
fn parse_row(line: &str) -> Vec<String> {
    let mut cells = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                cells.last_mut().expect("cell").push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => cells.push(String::new()),
            c => cells.last_mut().expect("cell").push(c),
        }
    }
    cells
}

#[test]
fn shards_merged_are_the_whole_sweep_and_a_restart_fills_only_the_gap() {
    let dir = Scratch::new("sweep-tests", "shards");
    let spec = tiny(&dir, "");
    let p = |name: &str| dir.join(name).display().to_string();
    check(&["sweep", &spec, "--out", &p("full")], 0, &[]);
    let s1 = stdout(&check(
        &["sweep", &spec, "--shard", "1/2", "--out", &p("s1")],
        0,
        &[],
    ));
    assert!(s1.contains("computed       8 runs"), "{s1}");
    assert!(s1.contains("incomplete     8 of 12 runs"), "{s1}");
    assert!(
        !dir.join("s1/aggregate.csv").exists(),
        "a shard has no aggregate"
    );
    check(
        &["sweep", &spec, "--shard", "2/2", "--out", &p("s2")],
        0,
        &[],
    );
    check(
        &["sweep", "merge", &p("s1"), &p("s2"), "--out", &p("merged")],
        0,
        &[],
    );
    for file in ["results.csv", "aggregate.csv"] {
        assert_eq!(
            fs::read(dir.join("merged").join(file)).expect("merged"),
            fs::read(dir.join("full").join(file)).expect("full"),
            "{file}"
        );
    }
    assert!(dir.join("merged/success.png").exists() && dir.join("merged/success.svg").exists());
    // Merge refuses overlapping shards and missing chunks, naming them.
    check(
        &["sweep", "merge", &p("s1"), &p("full"), "--out", &p("m2")],
        2,
        &["chunk 0 (runs 0 to 3) is in both", "s1", "full"],
    );
    check(
        &["sweep", "merge", &p("s1"), "--out", &p("m3")],
        2,
        &["1 of 3 chunks are in none of the folders: 1 (runs 4 to 7)"],
    );
    // A restart after losing a chunk recomputes that chunk only, to the same bytes.
    let before = fs::read(dir.join("full/results.csv")).expect("read");
    fs::remove_file(dir.join("full/chunks/chunk-000001.csv")).expect("remove");
    let again = stdout(&check(&["sweep", &spec, "--out", &p("full")], 0, &[]));
    assert!(
        again.contains("computed       4 runs") && again.contains("8 were done before"),
        "{again}"
    );
    assert_eq!(
        fs::read(dir.join("full/results.csv")).expect("read"),
        before
    );
    // A sweep of another spec into the same folder is refused, and so is merging it.
    let other = dir.join("other.toml");
    fs::write(
        &other,
        read(Path::new(&spec)).replace("seed = 7", "seed = 8"),
    )
    .expect("write");
    let other = other.display().to_string();
    check(
        &["sweep", &other, "--out", &p("full")],
        2,
        &["holds sweep 'tiny' of spec hash", "choose another --out"],
    );
    check(
        &["sweep", &other, "--shard", "2/2", "--out", &p("o2")],
        0,
        &[],
    );
    check(
        &["sweep", "merge", &p("s1"), &p("o2"), "--out", &p("m4")],
        2,
        &["they are shards of different specs", "o2"],
    );
    // A folder that is not a sweep's is never written into.
    fs::create_dir_all(dir.join("mine")).expect("mkdir");
    fs::write(dir.join("mine/notes.txt"), "x").expect("write");
    check(
        &["sweep", &spec, "--out", &p("mine")],
        2,
        &["it holds notes.txt and no manifest.json"],
    );
    check(
        &["sweep", &spec, "--out", "."],
        2,
        &[
            "refusing to use .: it names the current folder",
            "not a towfleet sweep folder",
        ],
    );
}

#[test]
fn sigterm_keeps_the_finished_chunks_and_a_restart_completes_them() {
    let dir = Scratch::new("sweep-tests", "sigterm");
    // 80 chunks of 1 run on one thread: long enough to be stopped on the way.
    let spec = tiny(&dir, "");
    fs::write(
        &spec,
        read(Path::new(&spec))
            .replace("repetitions = 3", "repetitions = 20")
            .replace("chunk = 4", "chunk = 1"),
    )
    .expect("write");
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_towfleet"))
        .args([
            "sweep",
            &spec,
            "--jobs",
            "1",
            "--out",
            &out.display().to_string(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let chunks = out.join("chunks");
    let start = Instant::now();
    while fs::read_dir(&chunks).map_or(0, |d| d.count()) < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no chunk written"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let ok = Command::new("kill")
        .args(["-s", "TERM", &child.id().to_string()])
        .status()
        .expect("kill")
        .success();
    assert!(ok);
    let status = child.wait().expect("wait");
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut stderr);
    }
    assert_eq!(status.code(), Some(143), "{stderr}");
    assert!(stderr.contains("chunks are done and kept"), "{stderr}");
    let kept = fs::read_dir(&chunks).expect("chunks").count();
    assert!((1..80).contains(&kept), "{kept} chunks kept");
    let again = stdout(&check(
        &["sweep", &spec, "--out", &out.display().to_string()],
        0,
        &[],
    ));
    assert!(
        again.contains(&format!("{kept} were done before")),
        "{again}"
    );
    let whole = dir.join("whole");
    check(
        &["sweep", &spec, "--out", &whole.display().to_string()],
        0,
        &[],
    );
    assert_eq!(
        fs::read(out.join("results.csv")).expect("read"),
        fs::read(whole.join("results.csv")).expect("read")
    );
}

#[test]
fn bad_specs_exit_2_naming_file_line_and_field() {
    let dir = Scratch::new("sweep-tests", "bad");
    let write = |name: &str, body: &str| {
        let path = dir.join(name);
        fs::write(&path, format!("base = {CASE3:?}\n{body}")).expect("write");
        path.display().to_string()
    };
    let unknown = write(
        "unknown.toml",
        "[[axes]]\nfield = \"avoidance.gian\"\nvalues = [1.0]\n",
    );
    check(
        &["sweep", &unknown],
        2,
        &["unknown.toml:3: axes[0].field: avoidance.gian does not exist in the base scenario"],
    );
    let text = write("text.toml", "[[axes]]\nfield = \"name\"\nvalues = [1.0]\n");
    check(
        &["sweep", &text, "--only", "0"],
        2,
        &["text.toml:3: axes[0].field: name is a string in the base scenario, not a numeric field"],
    );
    let dist = write(
        "dist.toml",
        "[perturb]\ninitial_position = { distribution = \"uniform\", low = 1.0, high = 1.0 }\n",
    );
    check(
        &["sweep", &dist],
        2,
        &["dist.toml:3: perturb.initial_position.high: must be above low"],
    );
    let empty = write(
        "empty.toml",
        "[[axes]]\nfield = \"avoidance.gain\"\nvalues = []\n",
    );
    check(
        &["sweep", &empty],
        2,
        &["empty.toml:4: axes[0].values: is empty"],
    );
    let value = write(
        "value.toml",
        "[[axes]]\nfield = \"avoidance.gain\"\nvalues = [1.0, -1.0]\n",
    );
    check(
        &["sweep", &value],
        2,
        &[
            "value.toml:4: axes[0] (avoidance.gain) = -1",
            "case3.toml:",
            "avoidance.gain",
        ],
    );
    let syntax = write("syntax.toml", "seed = \n");
    check(&["sweep", &syntax], 2, &["syntax.toml:2:"]);
    let spec = tiny(&dir, "");
    check(
        &["sweep", &spec, "--only", "12"],
        2,
        &["run 12 does not exist: the sweep has 12 runs"],
    );
    check(
        &["sweep", &spec, "--shard", "3/2"],
        2,
        &["K must be 1 to N"],
    );
    check(&["sweep", "merge", "--out", "x"], 2, &[]);
}

#[test]
fn two_scalar_axes_give_a_heat_map_and_an_aggregate_row_per_cell() {
    let dir = Scratch::new("sweep-tests", "map");
    let path = dir.join("map.toml");
    fs::write(
        &path,
        format!(
            "base = {CASE3:?}\n[set.simulation]\nduration = 8.0\n\
             [[axes]]\nfield = \"avoidance.gain\"\nvalues = [0.5, 1.0, 2.0]\n\
             [[axes]]\nfield = \"mission.speed\"\nvalues = [0.5, 1.0]\n"
        ),
    )
    .expect("write");
    let out = dir.join("out");
    let printed = stdout(&check(
        &[
            "sweep",
            &path.display().to_string(),
            "--out",
            &out.display().to_string(),
        ],
        0,
        &[],
    ));
    // 8 s is too short to reach the target: no run succeeds, and the output says so.
    assert!(
        printed.contains("success        0.0 % (0 of 6 valid runs)"),
        "{printed}"
    );
    for file in [
        "success.svg",
        "success.png",
        "success-map.svg",
        "success-map.png",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    let agg = read(&out.join("aggregate.csv"));
    let lines: Vec<&str> = agg.lines().collect();
    assert_eq!(lines.len(), 7, "{agg}");
    assert!(lines[0].starts_with(
        "avoidance.gain,mission.speed,runs,valid,successes,reached,touched,success_rate,"
    ));
    assert!(
        lines[1].starts_with("0.5,0.5,1,1,0,0,0,0,0,"),
        "{}",
        lines[1]
    );
    assert!(lines[6].starts_with("2,1,1,1,0,0,0,0,0,"), "{}", lines[6]);
    let svg = read(&out.join("success-map.svg"));
    assert!(
        svg.contains("0% (1)"),
        "the cells carry their rate and runs"
    );
}
