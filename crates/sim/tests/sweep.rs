//! Sweep specs at the library's boundary (`towfleet_sim::sweep`): the expansion's counts and
//! order, the seeds, the perturbations' streams, the polar axes, the rows' columns against
//! `summary.json`, the errors of bad specs (file, line, field) and the aggregation of a tiny
//! sweep checked by hand.

use std::path::Path;

use towfleet_sim::Registry;
use towfleet_sim::sweep::{
    Cell, CsvTable, SplitMix64, Status, SweepError, SweepSpec, aggregate, csv_header, flatten,
    run_seed,
};

const BASE: &str = "configs/paper/case3.toml";

/// The paper's Case 3, read once (from the workspace: a crate embeds nothing from outside
/// itself, `cargo xtask tidy`).
fn case3() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(BASE);
        std::fs::read_to_string(path).expect("configs/paper/case3.toml")
    })
}

fn spec(text: &str) -> Result<SweepSpec, SweepError> {
    SweepSpec::from_texts(&Registry::builtin(), text, "spec.toml", case3(), BASE)
}

fn ok(text: &str) -> SweepSpec {
    match spec(text) {
        Ok(s) => s,
        Err(e) => panic!("spec rejected: {e}"),
    }
}

/// A spec that must fail: its message holds `needle`, its field is `field`, its line `line`.
fn rejected(text: &str, field: &str, line: usize, needle: &str) {
    let e = match spec(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    };
    let msg = e.to_string();
    assert!(msg.starts_with("spec.toml:"), "{msg}");
    assert_eq!(e.field(), Some(field), "{msg}");
    assert_eq!(e.line(), Some(line), "{msg}");
    assert!(msg.contains(needle), "{needle:?} not in {msg}");
}

const HEAD: &str = "base = \"case3.toml\"\nseed = 11\n";

#[test]
fn runs_are_the_product_of_the_axes_in_row_major_order() {
    let s = ok(&format!(
        "{HEAD}repetitions = 2\nchunk = 5\n\
         [[axes]]\nfield = \"avoidance.gain\"\nvalues = [0.5, 1.0, 2.0]\n\
         [[axes]]\nfield = \"mission.speed\"\nrange = {{ from = 0.6, to = 1.0, count = 2 }}\n"
    ));
    assert_eq!((s.points(), s.runs(), s.chunks()), (6, 12, 3));
    let order: Vec<(Vec<usize>, u64)> = (0..12)
        .map(|k| {
            let p = s.plan(k).expect("plan");
            assert_eq!(p.point, k / 2);
            (p.indices, p.repetition)
        })
        .collect();
    let expected: Vec<(Vec<usize>, u64)> = (0..3)
        .flat_map(|a| (0..2).flat_map(move |b| (0..2).map(move |r| (vec![a, b], r))))
        .collect();
    assert_eq!(order, expected);
    assert_eq!(s.axes[1].values, vec![vec![0.6], vec![1.0]]);
    assert!(matches!(
        s.plan(12),
        Err(SweepError::NoSuchRun { run: 12, runs: 12 })
    ));
    // Chunks cover the runs; the shards' chunks are disjoint and cover the chunks.
    assert_eq!(s.chunk_range(2), 10..12);
    let (a, b) = (s.shard_chunks(1, 2), s.shard_chunks(2, 2));
    assert_eq!((a.clone(), b.clone()), (vec![0, 2], vec![1]));
    assert!(s.shard_chunks(3, 2).is_empty());
    // The header: run, seed, the axes, status, success, …, error.
    let h = s.header();
    assert_eq!(
        &h[..6],
        [
            "run",
            "seed",
            "avoidance.gain",
            "mission.speed",
            "status",
            "success"
        ]
    );
    assert_eq!(h.last().map(String::as_str), Some("error"));
}

#[test]
fn run_seeds_are_the_splitmix_stream_of_the_sweep_seed() {
    let s = ok(&format!(
        "{HEAD}repetitions = 40\n[[axes]]\nfield = \"avoidance.gain\"\nvalues = [1.0, 2.0]\n"
    ));
    let mut g = SplitMix64::new(11);
    for k in 0..80 {
        let next = g.next_u64();
        assert_eq!(run_seed(11, k), next, "run {k}");
        assert_eq!(s.plan(k).expect("plan").seed, next, "run {k}");
    }
    // A well-known value: SplitMix64 seeded with 0 starts with 0xE220A8397B1DCDAF.
    assert_eq!(run_seed(0, 0), 0xE220_A839_7B1D_CDAF);
}

/// The obstacle centres of a run's scenario.
fn centres(text: &str) -> Vec<[f64; 2]> {
    let doc: toml::Table = text.parse().expect("toml");
    doc["obstacles"]
        .as_array()
        .expect("obstacles")
        .iter()
        .map(|o| {
            let c = o["centre"].as_array().expect("centre");
            [c[0].as_float().expect("x"), c[1].as_float().expect("y")]
        })
        .collect()
}

#[test]
fn perturbations_draw_from_their_own_stream_per_run() {
    let obstacles = format!(
        "{HEAD}repetitions = 4\n[perturb]\nobstacle_centre = {{ distribution = \"normal\", sigma = 0.1 }}\n"
    );
    let s = ok(&obstacles);
    let texts: Vec<String> = (0..4).map(|k| s.scenario_text(k).expect("text")).collect();
    assert_eq!(
        texts[2],
        s.scenario_text(2).expect("text"),
        "not reproducible"
    );
    let c: Vec<Vec<[f64; 2]>> = texts.iter().map(|t| centres(t)).collect();
    assert!(c[0] != c[1] && c[1] != c[2], "runs share their draws");
    assert!(
        c[0].iter()
            .all(|p| (p[0] - 6.0).abs() < 1.0 || (p[0] - 7.0).abs() < 1.0)
    );
    // Adding a heading perturbation leaves the obstacles' draws as they were.
    let both = ok(&format!(
        "{obstacles}initial_heading = {{ distribution = \"uniform\", low = -0.2, high = 0.2 }}\n"
    ));
    for k in 0..4 {
        assert_eq!(
            centres(&both.scenario_text(k).expect("text")),
            c[k as usize]
        );
    }
    // The offsets are columns, and they are what moved the centres.
    let row = s.run(1).expect("run");
    let col = |name: &str| {
        let i = s
            .header()
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        match &row.cells[i] {
            Cell::Float(x) => *x,
            other => panic!("{name}: {other:?}"),
        }
    };
    assert_eq!(6.0 + col("offset.obstacles[0].centre[0]"), c[1][0][0]);
    assert_eq!(3.0 + col("offset.obstacles[1].centre[1]"), c[1][1][1]);
}

#[test]
fn polar_axes_set_a_vectors_length_and_angle() {
    let s = ok(&format!(
        "{HEAD}[set.current]\nkind = \"constant\"\nvelocity = [0.0, 0.0]\n\
         [[axes]]\nname = \"speed\"\nfield = \"current.velocity\"\npolar = \"length\"\nvalues = [0.0, 0.2]\n\
         [[axes]]\nname = \"direction\"\nfield = \"current.velocity\"\npolar = \"angle\"\nvalues = [90.0, 45.0]\n"
    ));
    let velocity = |k: u64| {
        let doc: toml::Table = s.scenario_text(k).expect("text").parse().expect("toml");
        let v = doc["current"]["velocity"]
            .as_array()
            .expect("velocity")
            .clone();
        [v[0].as_float().expect("x"), v[1].as_float().expect("y")]
    };
    assert_eq!(velocity(0), [0.0, 0.0]);
    assert_eq!(velocity(2), [0.0, 0.2]);
    let v = velocity(3);
    assert!((v[0] - 0.2 * 0.5f64.sqrt()).abs() < 1e-16 && (v[1] - v[0]).abs() < 1e-16);
    // Every run is on one thread.
    let doc: toml::Table = s.scenario_text(1).expect("text").parse().expect("toml");
    assert_eq!(doc["simulation"]["threads"].as_integer(), Some(1));
}

#[test]
fn bad_specs_name_their_line_and_field() {
    let axis = |body: &str| format!("{HEAD}\n[[axes]]\n{body}\n");
    // Line 4 is `field`, line 5 the values (HEAD is two lines, then a blank and [[axes]]).
    rejected(
        &axis("field = \"avoidance.gian\"\nvalues = [1.0]"),
        "axes[0].field",
        5,
        "avoidance.gian does not exist",
    );
    rejected(
        &axis("field = \"avoidance.method\"\nvalues = [1.0]"),
        "axes[0].field",
        5,
        "is a string in the base scenario, not a numeric field",
    );
    rejected(
        &axis("field = \"obstacles[5].radius\"\nvalues = [1.0]"),
        "axes[0].field",
        5,
        "the array has 2 items",
    );
    rejected(
        &axis("field = \"avoidance.gain\"\nvalues = []"),
        "axes[0].values",
        6,
        "is empty",
    );
    rejected(
        &axis("field = \"avoidance.gain\"\nrange = { from = 0.0, to = 1.0, count = 0 }"),
        "axes[0].range.count",
        6,
        "is 0",
    );
    // Too many repetitions is the repetitions' fault, on their line (regression: blamed on
    // `axes`, line 1).
    rejected(
        &format!("{HEAD}repetitions = 18446744073709551615\n"),
        "repetitions",
        3,
        "more than 281474976710656 runs",
    );
    // An axis's values are held in memory: a count under 2^48 but far beyond memory is an
    // error, not an abort (regression: 10^12 values asked for 24 TB, SIGABRT).
    rejected(
        &axis(
            "field = \"avoidance.gain\"\nrange = { from = 0.1, to = 1.0, count = 1000000000000 }",
        ),
        "axes[0].range.count",
        6,
        "more than an axis may have",
    );
    rejected(
        &axis(
            "field = \"avoidance.gain\"\nrandom = { distribution = \"uniform\", low = 0.1, high = 1.0, count = 200000000 }",
        ),
        "axes[0].random.count",
        6,
        "more than an axis may have",
    );
    rejected(
        &axis(
            "field = \"avoidance.gain\"\nrandom = { distribution = \"uniform\", low = 2.0, high = 1.0, count = 3 }",
        ),
        "axes[0].random.high",
        6,
        "must be above low",
    );
    rejected(
        &axis("field = \"obstacles[0].centre\"\nvalues = [1.0]"),
        "axes[0].values[0]",
        6,
        "give an array of 2",
    );
    rejected(
        &format!(
            "{HEAD}[perturb]\nobstacle_centre = {{ distribution = \"normal\", sigma = -1.0 }}\n"
        ),
        "perturb.obstacle_centre.sigma",
        4,
        "must be > 0",
    );
    rejected(
        &format!(
            "{HEAD}[perturb]\ninitial_position = {{ distribution = \"cauchy\", low = 0.0 }}\n"
        ),
        "perturb.initial_position.distribution",
        4,
        "unknown 'cauchy' (expected one of uniform, normal)",
    );
    rejected(
        &format!(
            "{HEAD}[perturb]\ncurrent_speed = {{ distribution = \"uniform\", low = 0.0, high = 0.1 }}\n"
        ),
        "perturb.current_speed",
        4,
        "has no constant or gauss-markov current",
    );
    rejected(
        &format!("{HEAD}repetitions = 0\n"),
        "repetitions",
        3,
        "at least 1",
    );
    // An axis value that makes the scenario invalid is found before the sweep starts, and
    // names the base file's line of the field.
    let e = spec(&axis("field = \"avoidance.gain\"\nvalues = [1.0, -2.0]")).expect_err("gain < 0");
    let msg = e.to_string();
    assert!(
        msg.starts_with("spec.toml:6: axes[0] (avoidance.gain) = -2"),
        "{msg}"
    );
    assert!(msg.contains("configs/paper/case3.toml:"), "{msg}");
    // Two axes on one field.
    rejected(
        &format!(
            "{HEAD}[[axes]]\nfield = \"obstacles[1].centre\"\nvalues = [[7.0, 3.0]]\n\
             [[axes]]\nfield = \"obstacles[1].centre[0]\"\nvalues = [7.5]\n"
        ),
        "axes[1].field",
        7,
        "axes[0] already sets obstacles[1].centre",
    );
    // Syntax and unknown keys carry the parser's position.
    let e = spec(&format!("{HEAD}axis = 3\n")).expect_err("unknown key");
    assert!(matches!(e, SweepError::Parse { line: 3, .. }), "{e}");
}

#[test]
fn a_row_has_every_summary_json_field() {
    let s = ok(&format!("{HEAD}[set.simulation]\nduration = 25.0\n"));
    let row = s.run(0).expect("run");
    assert_eq!(row.status, Status::Ok);
    assert_eq!(row.cells.len(), s.header().len());
    // The run's own summary, through serde_json as summary.json is written.
    let scenario = s.scenario(0).expect("run 0").expect("valid");
    let out = towfleet_sim::run(&scenario, &mut |_, _, _| {}).expect("run");
    let json = serde_json::to_value(&out.summary).expect("json");
    let mut expected = Vec::new();
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, serde_json::Value)>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let name = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&name, x, out);
                }
            }
            other => out.push((prefix.to_string(), other.clone())),
        }
    }
    walk("", &json, &mut expected);
    expected.retain(|(k, _)| k != "wall_time_s");
    let flat = flatten(&out.summary, &["wall_time_s"]).expect("flatten");
    let mut names: Vec<&str> = flat.iter().map(|(n, _)| n.as_str()).collect();
    let mut json_names: Vec<&str> = expected.iter().map(|(n, _)| n.as_str()).collect();
    names.sort_unstable();
    json_names.sort_unstable();
    assert_eq!(
        names, json_names,
        "the columns are not summary.json's fields"
    );
    for (name, cell) in &flat {
        let want = &expected.iter().find(|(n, _)| n == name).expect("field").1;
        let got: serde_json::Value = match cell {
            Cell::Empty => serde_json::Value::Null,
            Cell::Bool(b) => (*b).into(),
            Cell::UInt(u) => (*u).into(),
            Cell::Int(i) => (*i).into(),
            Cell::Float(x) if x.is_finite() => (*x).into(),
            Cell::Float(_) => serde_json::Value::Null,
            Cell::Text(t) if want.is_string() => t.clone().into(),
            Cell::Text(t) => serde_json::from_str(t).expect("a JSON cell"),
            other => panic!("{name}: {other:?}"),
        };
        assert_eq!(&got, want, "{name}");
    }
    // The row holds those cells after the fixed columns, and none of them depends on
    // wall time: a second computation gives the same row.
    assert_eq!(s.run(0).expect("run"), row);
    let start = s
        .header()
        .iter()
        .position(|h| h == "scenario")
        .expect("col");
    let cells: Vec<&Cell> = flat.iter().map(|(_, c)| c).collect();
    assert_eq!(
        row.cells[start..start + cells.len()]
            .iter()
            .collect::<Vec<_>>(),
        cells
    );
}

#[test]
fn an_invalid_run_is_a_row_not_an_error() {
    // An obstacle 0.6 m from the towfish (safety distance 0.5 m), jittered by up to 0.3 m:
    // in some runs it covers the towfish's start.
    let s = ok(&format!(
        "{HEAD}repetitions = 12\n[set.simulation]\nduration = 1.0\n\
         [[axes]]\nfield = \"obstacles[0].centre\"\nvalues = [[3.0, 0.6]]\n\
         [perturb]\nobstacles = [0]\nobstacle_centre = {{ distribution = \"uniform\", low = -0.3, high = 0.3 }}\n"
    ));
    let rows: Vec<_> = (0..12).map(|k| s.run(k).expect("run")).collect();
    let invalid: Vec<_> = rows
        .iter()
        .filter(|r| r.status == Status::Invalid)
        .collect();
    assert!(!invalid.is_empty(), "no run put the obstacle on a vehicle");
    let error = match invalid[0].cells.last() {
        Some(Cell::Text(t)) => t.clone(),
        other => panic!("{other:?}"),
    };
    assert!(
        error.contains("configs/paper/case3.toml:") && error.contains("inside its safety distance"),
        "{error}"
    );
    assert!(rows.iter().any(|r| r.status == Status::Ok));
}

#[test]
fn the_aggregate_of_a_tiny_sweep_matches_a_hand_count() {
    // Two barrier gains, three repetitions of a jittered Case 3, a short horizon so that some
    // runs do not reach the target in time.
    let s = ok(&format!(
        "{HEAD}repetitions = 3\n[set.simulation]\nduration = 22.1\n\
         [[axes]]\nfield = \"avoidance.gain\"\nvalues = [0.5, 1.0]\n\
         [perturb]\nobstacle_centre = {{ distribution = \"normal\", sigma = 0.1 }}\n"
    ));
    let mut text = csv_header(s.header());
    for k in 0..s.runs() {
        text.push_str(&s.run(k).expect("run").csv());
    }
    let table = CsvTable::parse(&text).expect("parse");
    assert_eq!(table.rows.len(), 6);
    let groups = aggregate(&table, &["avoidance.gain".to_string()]).expect("aggregate");
    assert_eq!(groups.len(), 2);
    let col = |name: &str| table.column(name).expect("column");
    for (g, rows) in groups.iter().zip(table.rows.chunks(3)) {
        assert_eq!(g.key, vec![rows[0][col("avoidance.gain")].clone()]);
        let successes = rows.iter().filter(|r| r[col("success")] == "true").count() as u64;
        let reached: Vec<f64> = rows
            .iter()
            .filter(|r| r[col("reached_target")] == "true")
            .map(|r| r[col("time_to_target_s")].parse().expect("time"))
            .collect();
        let margins: Vec<f64> = rows
            .iter()
            .map(|r| r[col("min_safety_margin_m")].parse().expect("margin"))
            .collect();
        assert_eq!((g.runs, g.valid, g.successes), (3, 3, successes));
        assert_eq!(g.success_rate, Some(successes as f64 / 3.0));
        assert_eq!(g.reached, reached.len() as u64);
        if !reached.is_empty() {
            let mean = reached.iter().sum::<f64>() / reached.len() as f64;
            assert_eq!(g.time_to_target.mean, Some(mean));
        }
        let mut m = margins.clone();
        m.sort_by(f64::total_cmp);
        // Three values: the 5 % quantile is m0 + 0.1·(m1 − m0), the median m1.
        assert_eq!(g.safety_margin.q50, Some(m[1]));
        assert_eq!(g.safety_margin.q05, Some(m[0] + 0.1 * (m[1] - m[0])));
        assert_eq!(g.safety_margin.min, Some(m[0]));
    }
}

/// The shipped sweep specs load, and so does every one with a number replaced by an extreme
/// or a key's value by a string: a spec never panics, it loads or fails with a typed error
/// that names a line.
#[test]
fn shipped_specs_load_and_their_mutations_fail_cleanly() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/sweeps");
    let mut specs: Vec<_> = std::fs::read_dir(&dir)
        .expect("configs/sweeps")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    specs.sort();
    assert!(!specs.is_empty());
    for path in &specs {
        let s = SweepSpec::load_file(path).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.runs() > 0 && s.scenario_text(s.runs() - 1).is_ok());
        let text = std::fs::read_to_string(path).expect("read");
        let base_path = path.parent().expect("dir").join(
            text.lines()
                .find_map(|l| l.strip_prefix("base = "))
                .expect("base")
                .trim_matches('"'),
        );
        let base = std::fs::read_to_string(&base_path).expect("base");
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            if line.trim_start().starts_with('#') || !line.contains('=') {
                continue;
            }
            for value in ["-1", "0", "1e308", "nan", "\"x\"", "[]", "[1.0, 2.0, 3.0]"] {
                let Some((key, _)) = line.split_once('=') else {
                    continue;
                };
                let mut mutated = lines.clone();
                let replaced = format!("{key}= {value}");
                mutated[i] = &replaced;
                let mutated = mutated.join("\n");
                let result = std::panic::catch_unwind(|| {
                    SweepSpec::from_texts(&Registry::builtin(), &mutated, "m.toml", &base, "b.toml")
                        .map(|s| s.runs())
                });
                match result {
                    Ok(Ok(_)) => {}
                    Ok(Err(e)) => assert!(
                        e.to_string().starts_with("m.toml:") || e.to_string().contains("run "),
                        "line {i} = {value}: {e}"
                    ),
                    Err(_) => panic!("line {} = {value} panics", i + 1),
                }
            }
        }
    }
}

/// `SweepSpec::run_list` (the Python package's `sweep(threads=…)`): any runs, in any order, on
/// two threads, give the rows of the same runs computed one by one; an index beyond the sweep
/// is refused before anything runs.
#[test]
fn a_list_of_runs_on_threads_equals_the_runs_one_by_one() {
    let s = ok(&format!(
        "{HEAD}repetitions = 3\n[set.simulation]\nduration = 2.0\n\
         [perturb]\ninitial_position = {{ distribution = \"normal\", sigma = 0.05 }}\n\
         [[axes]]\nfield = \"avoidance.gain\"\nvalues = [0.5, 1.0]\n"
    ));
    let runs = [5, 0, 3, 3, 1];
    let control = towfleet_sim::sweep::Control::default();
    let rows = s.run_list(&runs, 2, &control).expect("runs of the sweep");
    assert_eq!(rows.len(), runs.len());
    for (row, &k) in rows.iter().zip(&runs) {
        assert_eq!(*row, s.run(k).expect("run"), "run {k}");
    }
    assert_eq!(
        control.runs_done.load(std::sync::atomic::Ordering::Relaxed),
        5
    );
    assert!(matches!(
        s.run_list(&[0, 6], 1, &control),
        Err(SweepError::NoSuchRun { run: 6, runs: 6 })
    ));
}

/// A sweep over a base with a `[tow]`: its header has the summary's `tow` column, every row as
/// many cells as the header, and the tow's block in it (regression: the header was taken from
/// a summary without a tow, so every row had one cell too many and the sweep ended in exit 2
/// with no results.csv); a base without a tow keeps the header it had.
#[test]
fn a_sweep_over_a_tow_has_the_tow_column() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tow/ship-turn.toml");
    let base = std::fs::read_to_string(&path).expect("configs/tow/ship-turn.toml");
    let s = SweepSpec::from_texts(
        &Registry::builtin(),
        "name = \"tow\"\nbase = \"ship-turn.toml\"\nrepetitions = 2\n[set.simulation]\nduration = 5.0\n",
        "tow.toml",
        &base,
        "configs/tow/ship-turn.toml",
    )
    .expect("spec");
    let tow = s
        .header()
        .iter()
        .position(|h| h == "tow")
        .expect("a tow column");
    for run in 0..2 {
        let row = s.run(run).expect("runs");
        assert_eq!(row.cells.len(), s.header().len(), "run {run}");
        match &row.cells[tow] {
            Cell::Text(t) => assert!(t.contains("ship_tension_max_n"), "{t}"),
            other => panic!("run {run}: tow cell {other:?}"),
        }
    }
    assert!(
        !ok(&format!("{HEAD}repetitions = 1\n"))
            .header()
            .iter()
            .any(|h| h == "tow")
    );
}

/// A base scenario's relative `points_file` is read from the base's folder, as `towfleet run`
/// of the base reads it, whatever the current directory (the tests run in crates/sim), and
/// the scenario `--write-scenario` prints names it absolutely (regression: the sweep read it
/// from the current directory: not found, or another file of the same name).
#[test]
fn a_base_points_file_is_read_from_the_base_folder() {
    let dir = std::env::temp_dir().join(format!("towfleet-sweep-pf-{}", std::process::id()));
    let (specs, scen) = (dir.join("specs"), dir.join("scen"));
    std::fs::create_dir_all(&specs).expect("mkdir");
    std::fs::create_dir_all(&scen).expect("mkdir");
    std::fs::write(scen.join("wall.csv"), "x,y\n5.0,-20.0\n5.0,-2.0\n").expect("csv");
    std::fs::write(
        scen.join("base.toml"),
        "name = \"pf\"\n[simulation]\nduration = 20.0\n[mission]\ntarget = [10.0, 0.0]\n\
         [[vehicles]]\nname = \"v\"\nrole = \"leader\"\nmodel = \"kinematic\"\ninitial = [0.0, 0.0, 0.0]\n\
         [[polylines]]\nname = \"wall\"\nmargin = 0.3\npoints_file = \"wall.csv\"\n",
    )
    .expect("base");
    std::fs::write(
        specs.join("pf.toml"),
        "base = \"../scen/base.toml\"\nrepetitions = 2\n",
    )
    .expect("spec");
    let s = SweepSpec::load_file(&specs.join("pf.toml")).expect("the spec loads");
    let row = s.run(1).expect("runs");
    assert_eq!(row.status, Status::Ok, "{:?}", row.cells.last());
    let text = s.scenario_text(1).expect("text");
    let file = std::path::absolute(specs.join("../scen/wall.csv")).expect("absolute");
    assert!(
        text.contains(&format!("points_file = \"{}\"", file.display())),
        "{text}"
    );
    // The points are part of the base: other points, another sweep (a restart refuses it).
    std::fs::write(scen.join("wall.csv"), "x,y\n5.0,-20.0\n5.0,-1.0\n").expect("csv");
    let moved = SweepSpec::load_file(&specs.join("pf.toml")).expect("the spec loads");
    assert_ne!(moved.hash(), s.hash());
    // A FIFO in its place is refused as `run` refuses it (regression: the sweep's hash of the
    // file opened it and blocked for good).
    std::fs::remove_file(scen.join("wall.csv")).expect("rm");
    let made = std::process::Command::new("mkfifo")
        .arg(scen.join("wall.csv"))
        .status()
        .is_ok_and(|s| s.success());
    if made {
        let e = SweepSpec::load_file(&specs.join("pf.toml")).expect_err("a FIFO");
        assert!(e.to_string().contains("not a regular file"), "{e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
