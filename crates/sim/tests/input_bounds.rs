//! Strict and bounded input (issue 13): every array has its exact length, every number its
//! range from `config::limits`, files and counts their caps, the validation itself a bounded
//! cost, and targets that cannot be reached are reported. Each test mutates a small valid
//! scenario and checks the typed error (variant, field, line) or the warning.

use std::path::Path;

use towfleet_sim::SimError;
use towfleet_sim::config::limits::{self, Range};
use towfleet_sim::config::{ConfigError, load_file, load_str};

const FILE: &str = "bounds.toml";

/// A valid scenario with every array field: a leader with a target, two followers (one with
/// an initial velocity), a formation by links, one obstacle, a constant current.
const BASE: &str = r#"name = "bounds"

[simulation]
dt = 0.01
duration = 10.0

[mission]
target = [15.0, 0.0]
speed = 1.0
target_gain = 1.0

[formation]
gain = 1.0
positions = [[4.0, 0.0], [1.0, 3.0], [1.0, -3.0]]
links = [["towfish", "auv1"], ["towfish", "auv2"], ["auv1", "auv2"]]

[avoidance]
gain = 1.0
activation_band = 0.3

[current]
kind = "constant"
velocity = [0.1, 0.0]

[[vehicles]]
name = "towfish"
role = "leader"
preset = "towfish"
initial = [3.0, 0.0, 0.0]

[[vehicles]]
name = "auv1"
model = "kinematic"
speed_max = 1.0
initial = [0.0, 1.0, 0.0]
velocity = [0.0, 0.0, 0.0]

[[vehicles]]
name = "auv2"
model = "kinematic"
speed_max = 1.0
initial = [0.0, -1.0, 0.0]

[[obstacles]]
centre = [6.0, 3.0]
radius = 0.4
safety_distance = 0.5
"#;

fn with(old: &str, new: &str) -> String {
    assert_eq!(BASE.matches(old).count(), 1, "{old:?} must occur once");
    BASE.replacen(old, new, 1)
}

/// The 1-based line of the only line containing `needle`.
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

fn load_err(text: &str) -> ConfigError {
    match load_str(text, FILE) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// A typed `ArrayLength` error for `field` at the line of `needle`, found vs expected.
fn length_err_at(text: &str, needle: &str, field: &str, expected: usize, found: usize) {
    let e = invalid_at(text, needle, field);
    assert!(
        matches!(e, SimError::ArrayLength { expected: x, found: f, .. } if x == expected && f == found),
        "{field}: {e:?}"
    );
    let shown = e.to_string();
    assert!(
        shown.contains(&format!(
            "invalid length {found}, expected exactly {expected}"
        )),
        "{shown}"
    );
}

/// An `Invalid` error for `field` at the line of `needle`; returns the `SimError`.
fn invalid_at(text: &str, needle: &str, field: &str) -> SimError {
    let e = load_err(text);
    let shown = e.to_string();
    let ConfigError::Invalid {
        field: f,
        line,
        source,
        ..
    } = e
    else {
        panic!("expected Invalid, got {e:?}");
    };
    assert_eq!(f, field, "{shown}");
    assert_eq!(line, line_of(text, needle), "{shown}");
    assert!(
        shown.starts_with(&format!("{FILE}:{line}: {field}")),
        "{shown}"
    );
    *source
}

// ---------------------------------------------------------------------------------------------
// Arrays

#[test]
fn base_is_valid() {
    load_str(BASE, FILE).expect("BASE loads");
}

/// Every array field, one item short and one too many: a typed `ArrayLength` error with the
/// field's path, at its line, with the expected and the found length.
#[test]
fn every_array_field_has_its_exact_length() {
    let t = r#"["towfish", "auv2"]"#;
    let cases: Vec<(&str, &str, &str, &str, usize)> = vec![
        (
            "target = [15.0, 0.0]",
            "target = [15.0, 0.0, 1.0]",
            "target = [15.0]",
            "mission.target",
            2,
        ),
        (
            "initial = [3.0, 0.0, 0.0]",
            "initial = [3.0, 0.0, 0.0, 1.0]",
            "initial = [3.0, 0.0]",
            "vehicles[0].initial",
            3,
        ),
        (
            "velocity = [0.0, 0.0, 0.0]",
            "velocity = [0.0, 0.0, 0.0, 0.0]",
            "velocity = [0.0, 0.0]",
            "vehicles[1].velocity",
            3,
        ),
        (
            "velocity = [0.1, 0.0]",
            "velocity = [0.1, 0.0, 0.0]",
            "velocity = [0.1]",
            "current.velocity",
            2,
        ),
        (
            "centre = [6.0, 3.0]",
            "centre = [6.0, 3.0, 0.0]",
            "centre = [6.0]",
            "obstacles[0].centre",
            2,
        ),
        (
            "[1.0, 3.0], [1.0, -3.0]]",
            "[1.0, 3.0, 0.0], [1.0, -3.0]]",
            "[1.0], [1.0, -3.0]]",
            "formation.positions[1]",
            2,
        ),
        (
            t,
            r#"["towfish", "auv2", "auv1"]"#,
            r#"["towfish"]"#,
            "formation.links[1]",
            2,
        ),
        (
            "preset = \"towfish\"",
            "preset = \"towfish\"\ntarget = [1.0, 2.0, 3.0]",
            "preset = \"towfish\"\ntarget = [1.0]",
            "vehicles[0].target",
            2,
        ),
    ];
    for (old, longer, shorter, field, n) in cases {
        for (new, found) in [(longer, n + 1), (shorter, n - 1)] {
            let text = with(old, new);
            let line = new.lines().last().expect("a line");
            length_err_at(&text, line, field, n, found);
        }
    }
}

/// The issue's mixed array: its length is reported, not the first wrong item.
#[test]
fn an_over_long_mixed_array_reports_its_length() {
    let bad = r#"initial = [0, 0, 0, 99, "junk", [1]]"#;
    let text = with("initial = [3.0, 0.0, 0.0]", bad);
    length_err_at(&text, bad, "vehicles[0].initial", 3, 6);
    // An item of the wrong type in an array of the right length is a parse error at its line.
    let bad = r#"initial = [0, "junk", 0]"#;
    let text = with("initial = [3.0, 0.0, 0.0]", bad);
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Parse { .. }), "{e:?}");
    assert_eq!(e.line(), Some(line_of(&text, bad)), "{e}");
    assert!(e.to_string().contains("expected a number"), "{e}");
}

#[test]
fn a_link_of_three_names_is_rejected() {
    let bad = r#"links = [["towfish", "auv1", "towfish"], ["towfish", "auv2"], ["auv1", "auv2"]]"#;
    let text = with(
        r#"links = [["towfish", "auv1"], ["towfish", "auv2"], ["auv1", "auv2"]]"#,
        bad,
    );
    length_err_at(&text, bad, "formation.links[0]", 2, 3);
}

// ---------------------------------------------------------------------------------------------
// Ranges

/// A numeric field's edit: the `old` text of BASE, the replacement with `{}` for the value,
/// the field path, its range.
struct Field {
    old: &'static str,
    new: &'static str,
    field: &'static str,
    range: Range,
}

fn fields() -> Vec<Field> {
    let f = |old, new, field, range| Field {
        old,
        new,
        field,
        range,
    };
    vec![
        f("dt = 0.01", "dt = {}", "simulation.dt", limits::TIME_STEP),
        f(
            "duration = 10.0",
            "duration = {}",
            "simulation.duration",
            limits::DURATION,
        ),
        f("speed = 1.0", "speed = {}", "mission.speed", limits::SPEED),
        f(
            "target_gain = 1.0",
            "target_gain = {}",
            "mission.target_gain",
            limits::GAIN,
        ),
        f(
            "target = [15.0, 0.0]",
            "target = [{}, 0.0]",
            "mission.target[0]",
            limits::COORDINATE,
        ),
        f(
            "gain = 1.0\npositions",
            "gain = {}\npositions",
            "formation.gain",
            limits::GAIN,
        ),
        f(
            "[1.0, 3.0], [1.0, -3.0]]",
            "[1.0, {}], [1.0, -3.0]]",
            "formation.positions[1][1]",
            limits::COORDINATE,
        ),
        f(
            "gain = 1.0\nactivation_band",
            "gain = {}\nactivation_band",
            "avoidance.gain",
            limits::GAIN,
        ),
        f(
            "activation_band = 0.3",
            "activation_band = {}",
            "avoidance.activation_band",
            limits::LENGTH,
        ),
        f(
            "velocity = [0.1, 0.0]",
            "velocity = [{}, 0.0]",
            "current.velocity[0]",
            limits::CURRENT,
        ),
        f(
            "initial = [3.0, 0.0, 0.0]",
            "initial = [{}, 0.0, 0.0]",
            "vehicles[0].initial[0]",
            limits::COORDINATE,
        ),
        f(
            "initial = [0.0, -1.0, 0.0]",
            "initial = [0.0, -1.0, {}]",
            "vehicles[2].initial[2]",
            limits::HEADING,
        ),
        f(
            "velocity = [0.0, 0.0, 0.0]",
            "velocity = [{}, 0.0, 0.0]",
            "vehicles[1].velocity[0]",
            limits::VELOCITY,
        ),
        f(
            "preset = \"towfish\"",
            "preset = \"towfish\"\nparams = {{ m11 = {} }}",
            "vehicles[0].params.m11",
            limits::MASS,
        ),
        f(
            "preset = \"towfish\"",
            "preset = \"towfish\"\nparams = {{ tau_r_max = {} }}",
            "vehicles[0].params.tau_r_max",
            limits::MOMENT,
        ),
        f(
            "name = \"auv1\"\nmodel = \"kinematic\"\nspeed_max = 1.0",
            "name = \"auv1\"\nmodel = \"kinematic\"\nspeed_max = {}",
            "vehicles[1].speed_max",
            limits::SPEED,
        ),
        f(
            "centre = [6.0, 3.0]",
            "centre = [6.0, {}]",
            "obstacles[0].centre[1]",
            limits::COORDINATE,
        ),
        f(
            "safety_distance = 0.5",
            "safety_distance = {}",
            "obstacles[0].safety_distance",
            limits::LENGTH,
        ),
        f(
            "target_gain = 1.0",
            "target_gain = 1.0\nfollower_headroom = {}",
            "mission.follower_headroom",
            limits::HEADROOM,
        ),
        f(
            "preset = \"towfish\"",
            "preset = \"towfish\"\nguidance = {{ hover_speed = {} }}",
            "vehicles[0].guidance.hover_speed",
            limits::SPEED_FRACTION,
        ),
        f(
            "preset = \"towfish\"",
            "preset = \"towfish\"\nguidance = {{ heading_gain = {} }}",
            "vehicles[0].guidance.heading_gain",
            limits::GAIN,
        ),
        f(
            "preset = \"towfish\"",
            "preset = \"towfish\"\nguidance = {{ current_observer = {} }}",
            "vehicles[0].guidance.current_observer",
            limits::BANDWIDTH,
        ),
    ]
}

fn fill(pattern: &str, value: &str) -> String {
    pattern
        .replace("{{", "\u{1}")
        .replace("}}", "\u{2}")
        .replace("{}", value)
        .replace('\u{1}', "{")
        .replace('\u{2}', "}")
}

/// Every listed field: its upper end is accepted as far as the range goes (the scenario's own
/// constraints aside), twice its upper end and 1e308 are `OutOfRange` at the field's line;
/// for a symmetric range the lower end too.
#[test]
fn numbers_beyond_their_range_are_rejected_at_their_line() {
    for f in fields() {
        let mut bad = vec![2.0 * f.range.max, 1e308];
        if f.range.min < 0.0 {
            bad.extend([2.0 * f.range.min, -1e308]);
        }
        for v in bad {
            let value = format!("{v:e}");
            let new = fill(f.new, &value);
            let text = with(f.old, &new);
            let needle = new
                .lines()
                .find(|l| l.contains(&value))
                .expect("the value's line")
                .to_string();
            let e = invalid_at(&text, &needle, f.field);
            match e {
                SimError::OutOfRange {
                    value, min, max, ..
                } => {
                    assert_eq!(value, v, "{}", f.field);
                    assert_eq!((min, max), (f.range.min, f.range.max), "{}", f.field);
                }
                other => panic!("{}: expected OutOfRange, got {other:?}", f.field),
            }
        }
        // Exactly at the end of the range: not OutOfRange (it may be refused for another
        // reason, e.g. a start far from the formation is still valid; a target inside an
        // obstacle is not).
        let new = fill(f.new, &format!("{:e}", f.range.max));
        if let Err(ConfigError::Invalid { source, .. }) = load_str(&with(f.old, &new), FILE) {
            assert!(
                !matches!(*source, SimError::OutOfRange { .. }),
                "{}: its maximum {} is out of range: {source}",
                f.field,
                f.range.max
            );
        }
    }
}

/// The issue's two cases, by name.
#[test]
fn a_huge_gain_and_a_huge_coordinate_are_rejected() {
    let text = with(
        "gain = 1.0\nactivation_band",
        "gain = 1e308\nactivation_band",
    );
    let e = invalid_at(&text, "gain = 1e308", "avoidance.gain");
    assert!(e.to_string().contains("1e308"), "{e}");
    let text = with("initial = [3.0, 0.0, 0.0]", "initial = [-1e308, 0.0, 0.0]");
    invalid_at(&text, "-1e308", "vehicles[0].initial[0]");
}

#[test]
fn stack_task_gains_have_the_same_range() {
    let text = format!(
        "{BASE}\n[[stack]]\ntasks = [{{ type = \"obstacles\", gain = 1e9 }}]\n[[stack]]\ntasks = [\"mission\"]\n"
    );
    let e = load_err(&text);
    let shown = e.to_string();
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e:?}");
    assert!(shown.contains("stack[0].tasks[0].gain"), "{shown}");
    assert!(shown.contains("out of range"), "{shown}");
}

// ---------------------------------------------------------------------------------------------
// Targets and obstacles

#[test]
fn a_target_inside_a_safety_distance_is_an_error() {
    let text = with("target = [15.0, 0.0]", "target = [6.2, 3.1]");
    let e = invalid_at(&text, "target = [6.2, 3.1]", "mission.target");
    assert!(
        matches!(e, SimError::TargetInsideObstacle { obstacle: 0, .. }),
        "{e:?}"
    );
}

/// `n` obstacles of safety distance `d` on a circle of radius `r` about (cx, 0).
fn ring_of_obstacles(n: usize, r: f64, d: f64, cx: f64, skip: Option<usize>) -> String {
    let mut s = String::new();
    for k in (0..n).filter(|&k| Some(k) != skip) {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        s.push_str(&format!(
            "\n[[obstacles]]\ncentre = [{}, {}]\nradius = {}\nsafety_distance = {d}\n",
            cx + r * a.cos(),
            r * a.sin(),
            d * 0.8
        ));
    }
    s
}

#[test]
fn a_target_walled_off_by_overlapping_obstacles_is_warned_about() {
    // Twelve discs of safety distance 0.6 on a circle of radius 2 about the target: neighbours
    // are 1.04 m apart, so their safety discs overlap into a closed wall.
    let walled = format!("{BASE}{}", ring_of_obstacles(12, 2.0, 0.6, 15.0, None));
    let s = load_str(&walled, FILE).expect("loads: a warning, not an error");
    let w = s.warnings();
    assert!(
        w.iter()
            .any(|w| w.contains("mission.target") && w.contains("walled off")),
        "{w:?}"
    );
    // With one disc left out there is a gap: no warning.
    let gap = format!("{BASE}{}", ring_of_obstacles(12, 2.0, 0.6, 15.0, Some(3)));
    let s = load_str(&gap, FILE).expect("loads");
    assert!(
        !s.warnings().iter().any(|w| w.contains("walled off")),
        "{:?}",
        s.warnings()
    );
    // The same wall round the leader's start (3, 0) separates them too; round neither (far
    // away), it does not.
    let start = format!("{BASE}{}", ring_of_obstacles(12, 2.0, 0.6, 3.0, None));
    let s = load_str(&start, FILE).expect("loads");
    assert!(
        s.warnings().iter().any(|w| w.contains("walled off")),
        "{:?}",
        s.warnings()
    );
    let far = format!("{BASE}{}", ring_of_obstacles(12, 2.0, 0.6, 40.0, None));
    let s = load_str(&far, FILE).expect("loads");
    assert!(
        !s.warnings().iter().any(|w| w.contains("walled off")),
        "{:?}",
        s.warnings()
    );
}

// ---------------------------------------------------------------------------------------------
// Caps and the cost of validation

/// A file of `n` kinematic vehicles on a circle with formation `graph` of `kind`.
fn circle(n: usize, graph: &str, kind: &str) -> String {
    let r = (n as f64 * 0.5 / std::f64::consts::PI).max(5.0);
    let mut pos = Vec::with_capacity(n);
    let mut veh = String::new();
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        let (x, y) = (r * a.cos(), r * a.sin());
        pos.push(format!("[{x:.4}, {y:.4}]"));
        veh.push_str(&format!(
            "[[vehicles]]\nname = \"v{i}\"\nmodel = \"kinematic\"\ninitial = [{:.4}, {:.4}, 0.0]\n",
            1.01 * x,
            1.01 * y
        ));
    }
    format!(
        "name = \"circle\"\n[simulation]\nduration = 1.0\n[formation]\nkind = \"{kind}\"\ngraph = \"{graph}\"\npositions = [{}]\n{veh}",
        pos.join(", ")
    )
}

/// The issue's slow case: a distance-based ring of 5,000 vehicles is checked without the
/// rigidity SVD and reported not rigid by counting.
#[test]
fn a_large_distance_ring_is_checked_by_counting() {
    let s = load_str(&circle(5000, "ring", "distance"), FILE).expect("loads");
    let w = s.warnings();
    assert!(
        w.iter()
            .any(|w| w.contains("not infinitesimally rigid") && w.contains("5000 distinct links")),
        "{w:?}"
    );
}

/// A minimally rigid graph above the SVD's size: the check is skipped with a warning.
#[test]
fn a_large_rigid_candidate_skips_the_svd_with_a_warning() {
    let n = towfleet_graph::RIGIDITY_MAX_RANK; // 2N − 3 > the rank limit
    let s = load_str(&circle(n, "minimally-rigid", "distance"), FILE).expect("loads");
    assert!(
        s.warnings().iter().any(|w| w.contains("not checked")),
        "{:?}",
        s.warnings()
    );
    // A small one is checked: rigid, no rigidity warning.
    let s = load_str(&circle(20, "minimally-rigid", "distance"), FILE).expect("loads");
    assert!(
        !s.warnings().iter().any(|w| w.contains("rigid")),
        "{:?}",
        s.warnings()
    );
}

#[test]
fn a_complete_graph_above_the_link_cap_is_rejected_before_it_is_built() {
    // The smallest N whose complete graph exceeds the cap.
    let n = (2..)
        .find(|n: &usize| n * (n - 1) / 2 > limits::MAX_LINKS)
        .expect("exists");
    let text = circle(n, "complete", "displacement");
    let e = invalid_at(&text, "graph = \"complete\"", "formation.graph");
    assert!(
        matches!(e, SimError::TooMany { limit, count, .. } if limit == limits::MAX_LINKS && count == n * (n - 1) / 2),
        "{e:?}"
    );
    // The issue's 8,000 vehicles, likewise.
    let text = circle(8000, "complete", "displacement");
    invalid_at(&text, "graph = \"complete\"", "formation.graph");
}

#[test]
fn too_many_vehicles_or_obstacles() {
    let text = circle(limits::MAX_VEHICLES + 1, "ring", "displacement");
    let e = load_err(&text);
    assert!(
        matches!(&e, ConfigError::Invalid { field, source, .. } if field == "vehicles" && matches!(**source, SimError::TooMany { .. })),
        "{e:?}"
    );
    let mut text = BASE.to_string();
    for k in 0..=limits::MAX_OBSTACLES {
        text.push_str(&format!(
            "[[obstacles]]\ncentre = [{}, 100.0]\nradius = 0.1\n",
            k as f64
        ));
    }
    let e = load_err(&text);
    assert!(
        matches!(&e, ConfigError::Invalid { field, source, .. } if field == "obstacles" && matches!(**source, SimError::TooMany { .. })),
        "{e:?}"
    );
}

/// The issue's 10,000-item `initial`: rejected for its length.
#[test]
fn a_ten_thousand_item_array_is_rejected_for_its_length() {
    let items = vec!["0.5"; 10_000].join(", ");
    let bad = format!("initial = [{items}]");
    let text = with("initial = [3.0, 0.0, 0.0]", &bad);
    length_err_at(&text, &bad, "vehicles[0].initial", 3, 10_000);
}

#[test]
fn text_above_the_size_cap_is_rejected_unparsed() {
    let mut text = BASE.to_string();
    let pad = "#".repeat(1023) + "\n";
    while (text.len() as u64) <= limits::MAX_FILE_BYTES {
        text.push_str(&pad);
    }
    let e = load_err(&text);
    assert!(
        matches!(e, ConfigError::TooLarge { limit, .. } if limit == limits::MAX_FILE_BYTES),
        "{e:?}"
    );
}

/// `load_file` with a deadline: a FIFO would block an open, so the check must come first.
fn load_file_within(path: &Path, seconds: u64) -> Result<(), ConfigError> {
    let (tx, rx) = std::sync::mpsc::channel();
    let p = path.to_path_buf();
    std::thread::spawn(move || {
        let _ = tx.send(load_file(&p).map(|_| ()));
    });
    rx.recv_timeout(std::time::Duration::from_secs(seconds))
        .expect("load_file returned in time")
}

#[cfg(unix)]
#[test]
fn devices_fifos_and_directories_are_not_read() {
    let e = load_file_within(Path::new("/dev/zero"), 5).expect_err("rejected");
    assert!(matches!(e, ConfigError::NotAFile { .. }), "{e:?}");
    assert!(e.to_string().starts_with("/dev/zero: cannot read"), "{e}");
    let dir = std::env::temp_dir().join(format!("towfleet-bounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let e = load_file_within(&dir, 5).expect_err("rejected");
    assert!(
        matches!(e, ConfigError::NotAFile { kind, .. } if kind == "a directory"),
        "{e:?}"
    );
    let fifo = dir.join("scenario.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if made {
        let e = load_file_within(&fifo, 5).expect_err("rejected");
        assert!(
            matches!(e, ConfigError::NotAFile { kind, .. } if kind == "a FIFO"),
            "{e:?}"
        );
    }
    let big = dir.join("big.toml");
    let f = std::fs::File::create(&big).expect("create");
    f.set_len(limits::MAX_FILE_BYTES + 1).expect("sparse file");
    let e = load_file_within(&big, 5).expect_err("rejected");
    assert!(matches!(e, ConfigError::TooLarge { .. }), "{e:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------
// The doubled link of the paper's Case 1 matrix

/// The warning counts links as the config comment does: "columns 2 and 4" (from 1).
#[test]
fn the_doubled_link_warning_counts_columns_as_the_config_comment_does() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/paper/case3.toml");
    let text = std::fs::read_to_string(&path).expect("case3.toml");
    assert!(
        text.contains("columns 2 and 4"),
        "the comment this test relies on"
    );
    let s = load_str(&text, "case3.toml").expect("loads");
    let w = s.warnings();
    assert!(
        w.iter().any(|w| w.contains("links 2 and 4")
            && w.contains("counted from 1")
            && w.contains("auv1 -> auv2")),
        "{w:?}"
    );
}

/// A dense field of overlapping obstacles: the walled-off check stops collecting pairs at its
/// cap and says it was skipped, instead of building a quadratic overlap graph.
#[test]
fn the_walled_off_check_is_skipped_above_its_pair_cap() {
    // n discs all overlapping one another: n(n-1)/2 pairs, just above the cap.
    let n = (2..)
        .find(|n: &usize| n * (n - 1) / 2 > limits::MAX_ENCLOSURE_PAIRS)
        .expect("exists");
    let mut text = BASE.to_string();
    for k in 0..n {
        text.push_str(&format!(
            "[[obstacles]]\ncentre = [{}, -50.0]\nradius = 0.4\nsafety_distance = 0.5\n",
            -50.0 - 1e-4 * k as f64
        ));
    }
    let s = load_str(&text, FILE).expect("loads");
    assert!(
        s.warnings()
            .iter()
            .any(|w| w.contains("walled off") && w.contains("skipped")),
        "{:?}",
        s.warnings()
    );
}

// ---------------------------------------------------------------------------------------------
// Polygons and polylines (issue 14)

/// A pier beside the base's path, its points inline.
const PIER: &str =
    "\n[[polylines]]\nname = \"pier\"\nmargin = 0.2\npoints = [[10.0, 5.0], [10.0, 2.0]]\n";

#[test]
fn shape_numbers_beyond_their_range_are_rejected() {
    let base = format!("{BASE}{PIER}");
    for (old, new, field, unit) in [
        (
            "[10.0, 2.0]",
            "[10.0, 2e6]",
            "polylines[0].points[1][1]",
            "m",
        ),
        (
            "[10.0, 5.0]",
            "[-1e7, 5.0]",
            "polylines[0].points[0][0]",
            "m",
        ),
        ("margin = 0.2", "margin = 1e6", "polylines[0].margin", "m"),
    ] {
        assert_eq!(base.matches(old).count(), 1);
        let text = base.replacen(old, new, 1);
        let e = invalid_at(&text, new, field);
        assert!(matches!(e, SimError::OutOfRange { .. }), "{field}: {e:?}");
        assert!(e.to_string().contains(unit), "{e}");
    }
}

#[test]
fn too_many_shapes_or_points() {
    let mut text = BASE.to_string();
    for k in 0..=limits::MAX_SHAPES {
        text.push_str(&format!(
            "[[polylines]]\npoints = [[{k}, 100.0], [{k}, 100.5]]\n"
        ));
    }
    let e = load_err(&text);
    assert!(
        matches!(&e, ConfigError::Invalid { field, source, .. } if field == "polylines" && matches!(**source, SimError::TooMany { limit, .. } if limit == limits::MAX_SHAPES)),
        "{e:?}"
    );
    // One polyline of MAX_SHAPE_POINTS + 1 points inline: refused before any is built.
    let points: Vec<String> = (0..=limits::MAX_SHAPE_POINTS)
        .map(|k| format!("[{k}, 100]"))
        .collect();
    let text = format!("{BASE}\n[[polylines]]\npoints = [{}]\n", points.join(", "));
    let e = load_err(&text);
    assert!(
        matches!(&e, ConfigError::Invalid { field, source, .. } if field == "polylines[0].points" && matches!(**source, SimError::TooMany { .. })),
        "{e:?}"
    );
}

/// A `points_file` counts against the same cap, as it is read.
#[test]
fn a_points_file_above_the_point_cap_is_refused() {
    let dir = towfleet_testkit::Scratch::new("bounds", "points-cap");
    let rows: String = (0..=limits::MAX_SHAPE_POINTS)
        .map(|k| format!("{k},100\n"))
        .collect();
    std::fs::write(dir.join("coast.csv"), rows).expect("write");
    let text = format!("{BASE}\n[[polylines]]\npoints_file = \"coast.csv\"\n");
    std::fs::write(dir.join("case.toml"), &text).expect("write");
    let e = load_file(&dir.join("case.toml")).expect_err("refused");
    assert!(
        matches!(&e, ConfigError::Invalid { field, line, source, .. } if field == "polylines[0].points_file" && *line == line_of(&text, "coast.csv") && matches!(**source, SimError::TooMany { .. })),
        "{e:?}"
    );
}

#[cfg(unix)]
#[test]
fn a_points_file_that_is_not_a_file_is_not_read() {
    let text = format!("{BASE}\n[[polylines]]\npoints_file = \"/dev/zero\"\n");
    let e = invalid_at(&text, "/dev/zero", "polylines[0].points_file");
    assert!(e.to_string().contains("not a regular file"), "{e}");
}

/// A 10,000-edge coastline from a file loads, is indexed and validated quickly.
#[test]
fn a_ten_thousand_edge_coastline_loads() {
    let dir = towfleet_testkit::Scratch::new("bounds", "coastline");
    let rows: String = (0..=10_000)
        .map(|k| format!("{},{}\n", k as f64 - 5000.0, -20.0 + (k as f64 * 0.1).sin()))
        .collect();
    std::fs::write(dir.join("coast.csv"), format!("x,y\n{rows}")).expect("write");
    let text = format!("{BASE}\n[[polylines]]\nname = \"coast\"\npoints_file = \"coast.csv\"\n");
    std::fs::write(dir.join("case.toml"), &text).expect("write");
    let t = std::time::Instant::now();
    let s = load_file(&dir.join("case.toml")).expect("loads");
    assert_eq!(s.shapes[0].shape.edge_count(), 10_000);
    assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
}
