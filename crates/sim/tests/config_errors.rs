//! Bad configuration input, one class per test: every error is a [`ConfigError`] (never a
//! panic) that names the file, the field and the line it concerns.
//!
//! Each test starts from [`BASE`], a small valid scenario, changes one thing, and checks the
//! error variant, its message and its line. Expected lines are found by searching the mutated
//! text for the offending key, never hard-coded.

use towfleet_sim::SimError;
use towfleet_sim::config::{ConfigError, load_str};

const FILE: &str = "test.toml";

/// A valid scenario touching every table: a marine leader, two kinematic followers, a
/// displacement formation given by links, one obstacle.
const BASE: &str = r#"name = "base"
description = "minimal valid scenario for the error tests"

[simulation]
dt = 0.01
duration = 10.0
integrator = "rk4"

[mission]
target = [15.0, 0.0]
speed = 1.0

[formation]
kind = "displacement"
gain = 1.0
positions = [[4.0, 0.0], [1.0, 3.0], [1.0, -3.0]]
links = [
  ["towfish", "auv1"],
  ["towfish", "auv2"],
  ["auv1", "auv2"],
]

[avoidance]
method = "nsb"
activation_band = 0.3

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

[[vehicles]]
name = "auv2"
model = "kinematic"
speed_max = 1.0
initial = [0.0, -1.0, 0.0]

[[obstacles]]
centre = [6.0, 0.0]
radius = 0.4
safety_distance = 0.5
"#;

// ---------------------------------------------------------------------------------------------
// Helpers

/// `BASE` with the single occurrence of `old` replaced by `new`.
fn with(old: &str, new: &str) -> String {
    replace_in(BASE, old, new)
}

fn replace_in(text: &str, old: &str, new: &str) -> String {
    assert_eq!(
        text.matches(old).count(),
        1,
        "{old:?} must occur exactly once"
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
    assert_eq!(
        hits.len(),
        1,
        "{needle:?} must be on exactly one line, found {hits:?}"
    );
    hits[0]
}

/// 1-based line of the `n`-th (0-based) line of `text` equal to `header` (e.g. `[[vehicles]]`).
fn nth_header(text: &str, header: &str, n: usize) -> usize {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim() == header)
        .nth(n)
        .map(|(i, _)| i + 1)
        .unwrap_or_else(|| panic!("no {header} number {n}"))
}

/// The lines of the table that starts at `header_line` (1-based): from the header to the line
/// before the next table header (or the end).
fn block(text: &str, header_line: usize) -> std::ops::RangeInclusive<usize> {
    let lines: Vec<&str> = text.lines().collect();
    let end = (header_line..lines.len())
        .find(|&i| lines[i].trim_start().starts_with('['))
        .unwrap_or(lines.len());
    header_line..=end
}

fn load_err(text: &str) -> ConfigError {
    match load_str(text, FILE) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            // Every error names the file and its line in its message.
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("{FILE}:")), "no file in {msg:?}");
            let line = e.line().expect("a load_str error has a line");
            assert!(
                msg.starts_with(&format!("{FILE}:{line}:")),
                "no line in {msg:?}"
            );
            e
        }
    }
}

/// Expect `ConfigError::Parse` at `line`, with `words` in the message; returns the message.
fn parse_err(text: &str, line: usize, words: &[&str]) -> String {
    let e = load_err(text);
    let ConfigError::Parse {
        line: got, message, ..
    } = &e
    else {
        panic!("expected Parse, got {e:?}");
    };
    let shown = e.to_string();
    assert_eq!(*got, line, "{shown}");
    for w in words {
        assert!(shown.contains(w), "{w:?} not in {shown:?}");
    }
    message.clone()
}

/// Expect `ConfigError::Invalid` for `field` at `line`, with `words` in the message; returns
/// the underlying `SimError`.
fn invalid(text: &str, field: &str, line: usize, words: &[&str]) -> SimError {
    let e = load_err(text);
    let shown = e.to_string();
    let ConfigError::Invalid {
        field: got_field,
        line: got_line,
        source,
        ..
    } = e
    else {
        panic!("expected Invalid, got {e:?}");
    };
    assert_eq!(got_field, field, "{shown}");
    assert_eq!(got_line, line, "{shown}");
    assert!(shown.contains(field), "field {field:?} not in {shown:?}");
    for w in words {
        assert!(shown.contains(w), "{w:?} not in {shown:?}");
    }
    *source
}

/// The offending line of a mutation: the last line of `new` (the changed or inserted one).
fn last_line(new: &str) -> &str {
    new.lines().last().expect("non-empty")
}

/// `invalid` for a mutation `old` → `new`, expected at the line holding the last line of `new`.
fn invalid_at(old: &str, new: &str, field: &str, words: &[&str]) -> SimError {
    let text = with(old, new);
    let line = line_of(&text, last_line(new));
    invalid(&text, field, line, words)
}

/// `parse_err` for a mutation `old` → `new`, expected at the line holding the last line of `new`.
fn parse_at(old: &str, new: &str, words: &[&str]) -> String {
    let text = with(old, new);
    let line = line_of(&text, last_line(new));
    parse_err(&text, line, words)
}

// ---------------------------------------------------------------------------------------------
// The base is valid, and the helpers find what they should.

#[test]
fn base_is_valid() {
    let s = load_str(BASE, FILE).expect("BASE loads");
    assert_eq!(s.vehicles.len(), 3);
    assert_eq!(s.obstacles.len(), 1);
}

#[test]
fn io_error_names_the_file_and_has_no_line() {
    let path = std::path::Path::new("/nonexistent/towfleet/missing.toml");
    let e = towfleet_sim::config::load_file(path).expect_err("missing file");
    assert!(matches!(e, ConfigError::Io { .. }), "{e:?}");
    assert_eq!(e.line(), None);
    assert!(e.to_string().contains("missing.toml"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Syntax

#[test]
fn syntax_error() {
    parse_at("duration = 10.0", "duration = 10.0 10", &[]);
}

#[test]
fn duplicate_key() {
    let text = with("dt = 0.01\n", "dt = 0.01\ndt = 0.02\n");
    parse_err(&text, line_of(&text, "dt = 0.02"), &["duplicate key"]);
}

// ---------------------------------------------------------------------------------------------
// Unknown fields

#[test]
fn unknown_top_level_field() {
    parse_at(
        "name = \"base\"",
        "name = \"base\"\nbogus = 1",
        &["unknown field", "bogus"],
    );
}

#[test]
fn unknown_field_in_mission() {
    parse_at("speed = 1.0", "speeed = 1", &["unknown field", "speeed"]);
}

#[test]
fn unknown_field_in_simulation() {
    parse_at(
        "integrator = \"rk4\"",
        "integrator = \"rk4\"\ntime_step = 0.1",
        &["time_step"],
    );
}

#[test]
fn unknown_field_in_a_vehicle() {
    let text = with("name = \"auv2\"", "name = \"auv2\"\ncolour = \"red\"");
    parse_err(
        &text,
        line_of(&text, "colour"),
        &["unknown field", "colour"],
    );
}

#[test]
fn unknown_field_in_an_obstacle() {
    parse_at(
        "radius = 0.4",
        "radius = 0.4\ndiameter = 0.8",
        &["unknown field", "diameter"],
    );
}

#[test]
fn unknown_table() {
    let text = with(
        "[avoidance]",
        "[obstacle]\ncentre = [1.0, 1.0]\n\n[avoidance]",
    );
    parse_err(
        &text,
        line_of(&text, "[obstacle]"),
        &["unknown field", "obstacle"],
    );
}

#[test]
fn unknown_vehicle_parameter() {
    parse_at(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nparams = { m11 = 30.0, m12 = 1.0 }",
        &["unknown field", "m12"],
    );
}

// ---------------------------------------------------------------------------------------------
// Wrong types

#[test]
fn wrong_type_string_for_number() {
    parse_at("dt = 0.01", "dt = \"fast\"", &["invalid type", "fast"]);
}

#[test]
fn every_parse_error_names_the_key() {
    parse_at("dt = 0.01", "dt = \"fast\"", &["dt"]);
    // A wrong item in an array (a wrong length is a typed error with the field's path, see
    // `wrong_array_length`).
    parse_at(
        "initial = [0.0, 1.0, 0.0]",
        "initial = [0.0, \"one\", 0.0]",
        &["initial"],
    );
    let text = with("dt = 0.01\n", "dt = 0.01\ndt = 0.02\n");
    parse_err(&text, line_of(&text, "dt = 0.02"), &["dt"]);
}

#[test]
fn wrong_type_number_for_string() {
    parse_at("name = \"auv1\"", "name = 1", &["invalid type"]);
}

#[test]
fn wrong_array_length() {
    let e = invalid_at(
        "initial = [0.0, 1.0, 0.0]",
        "initial = [0.0, 1.0]",
        "vehicles[1].initial",
        &["invalid length 2", "3"],
    );
    assert!(
        matches!(
            e,
            SimError::ArrayLength {
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn negative_integer_for_a_count() {
    parse_at(
        "integrator = \"rk4\"",
        "integrator = \"rk4\"\nrecord_every = -1",
        &["-1"],
    );
}

#[test]
fn boolean_for_a_table() {
    parse_at(
        "[[obstacles]]\ncentre = [6.0, 0.0]",
        "[[obstacles]]\ncentre = true",
        &["invalid type"],
    );
}

// ---------------------------------------------------------------------------------------------
// Missing values

#[test]
fn missing_name() {
    let text = with("name = \"base\"\n", "");
    let msg = parse_err(&text, 1, &["missing field", "name"]);
    assert!(msg.contains("`name`"), "{msg}");
}

#[test]
fn missing_vehicle_initial() {
    let text = with(
        "speed_max = 1.0\ninitial = [0.0, 1.0, 0.0]\n",
        "speed_max = 1.0\n",
    );
    let e = load_err(&text);
    let ConfigError::Parse { line, message, .. } = &e else {
        panic!("expected Parse, got {e:?}")
    };
    assert!(
        message.contains("missing field") && message.contains("initial"),
        "{e}"
    );
    // The line is inside the second [[vehicles]] table, the one lacking `initial`.
    let table = block(&text, nth_header(&text, "[[vehicles]]", 1));
    assert!(table.contains(line), "{e}: line {line} not in {table:?}");
}

#[test]
fn missing_vehicle_name() {
    let text = with("name = \"auv2\"\n", "");
    let e = load_err(&text);
    let ConfigError::Parse { line, message, .. } = &e else {
        panic!("expected Parse, got {e:?}")
    };
    assert!(
        message.contains("missing field") && message.contains("name"),
        "{e}"
    );
    let table = block(&text, nth_header(&text, "[[vehicles]]", 2));
    assert!(table.contains(line), "{e}: line {line} not in {table:?}");
}

#[test]
fn missing_obstacle_radius() {
    let text = with("radius = 0.4\n", "");
    let e = load_err(&text);
    let ConfigError::Parse { line, message, .. } = &e else {
        panic!("expected Parse, got {e:?}")
    };
    assert!(
        message.contains("missing field") && message.contains("radius"),
        "{e}"
    );
    let table = block(&text, nth_header(&text, "[[obstacles]]", 0));
    assert!(table.contains(line), "{e}: line {line} not in {table:?}");
}

#[test]
fn missing_formation_positions() {
    let text = with("positions = [[4.0, 0.0], [1.0, 3.0], [1.0, -3.0]]\n", "");
    let e = load_err(&text);
    let ConfigError::Parse { line, message, .. } = &e else {
        panic!("expected Parse, got {e:?}")
    };
    assert!(
        message.contains("missing field") && message.contains("positions"),
        "{e}"
    );
    let table = block(&text, line_of(&text, "[formation]"));
    assert!(table.contains(line), "{e}: line {line} not in {table:?}");
}

#[test]
fn no_vehicles_at_all() {
    let start = BASE.find("[[vehicles]]").expect("vehicles");
    let end = BASE.find("[[obstacles]]").expect("obstacles");
    let text = format!("{}{}", &BASE[..start], &BASE[end..]);
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Parse { .. }), "{e:?}");
    assert!(e.to_string().contains("vehicles"), "{e}");
}

#[test]
fn empty_vehicle_list() {
    // The key present but empty: a validation error, not a parse error.
    let text = "name = \"empty\"\nvehicles = []\n".to_string();
    let e = load_err(&text);
    let ConfigError::Invalid { field, line, .. } = &e else {
        panic!("expected Invalid, got {e:?}")
    };
    assert_eq!(field, "vehicles", "{e}");
    assert_eq!(*line, line_of(&text, "vehicles = []"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Non-finite numbers

#[test]
fn nan_time_step() {
    invalid_at("dt = 0.01", "dt = nan", "simulation.dt", &["NaN", "finite"]);
}

#[test]
fn infinite_radius() {
    invalid_at(
        "radius = 0.4",
        "radius = inf",
        "obstacles[0].radius",
        &["inf", "finite"],
    );
}

#[test]
fn infinite_initial_position() {
    invalid_at(
        "initial = [0.0, -1.0, 0.0]",
        "initial = [0.0, -inf, 0.0]",
        "vehicles[2].initial[1]",
        &["finite"],
    );
}

#[test]
fn nan_target() {
    invalid_at(
        "target = [15.0, 0.0]",
        "target = [nan, 0.0]",
        "mission.target[0]",
        &["finite"],
    );
}

#[test]
fn nan_formation_position() {
    let text = with("[1.0, 3.0], [1.0, -3.0]]", "[1.0, nan], [1.0, -3.0]]");
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e:?}");
    assert!(e.to_string().contains("positions[1] is not finite"), "{e}");
    let table = block(&text, line_of(&text, "[formation]"));
    assert!(table.contains(&e.line().expect("line")), "{e}");
}

#[test]
fn nan_formation_position_points_at_positions() {
    let text = with("[1.0, 3.0], [1.0, -3.0]]", "[1.0, nan], [1.0, -3.0]]");
    invalid(
        &text,
        "formation.positions[1]",
        line_of(&text, "positions"),
        &["not finite"],
    );
}

#[test]
fn nan_vehicle_parameter() {
    invalid_at(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nparams = { d11 = nan }",
        "vehicles[0].params.d11",
        &["towfish", "finite"],
    );
}

// ---------------------------------------------------------------------------------------------
// Physically impossible numbers

#[test]
fn negative_radius() {
    invalid_at(
        "radius = 0.4",
        "radius = -0.4",
        "obstacles[0].radius",
        &["-0.4", "≥ 0"],
    );
}

#[test]
fn zero_time_step() {
    invalid_at("dt = 0.01", "dt = 0.0", "simulation.dt", &["> 0"]);
}

#[test]
fn negative_time_step() {
    invalid_at(
        "dt = 0.01",
        "dt = -0.01",
        "simulation.dt",
        &["-0.01", "> 0"],
    );
}

#[test]
fn zero_duration() {
    invalid_at(
        "duration = 10.0",
        "duration = 0.0",
        "simulation.duration",
        &["> 0"],
    );
}

#[test]
fn zero_record_every() {
    invalid_at(
        "integrator = \"rk4\"",
        "integrator = \"rk4\"\nrecord_every = 0",
        "simulation.record_every",
        &["≥ 1"],
    );
}

#[test]
fn a_step_count_too_large_to_run_is_rejected() {
    let text = with("dt = 0.01", "dt = 1e-300");
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e:?}");
    assert_eq!(e.line(), Some(line_of(&text, "dt = 1e-300")), "{e}");
}

#[test]
fn negative_mission_speed() {
    invalid_at("speed = 1.0", "speed = -1.0", "mission.speed", &["> 0"]);
}

#[test]
fn zero_formation_gain() {
    invalid_at("gain = 1.0", "gain = 0.0", "formation.gain", &["> 0"]);
}

#[test]
fn negative_activation_band() {
    invalid_at(
        "activation_band = 0.3",
        "activation_band = -0.3",
        "avoidance.activation_band",
        &["≥ 0"],
    );
}

#[test]
fn crowd_turn_beyond_a_right_angle() {
    invalid_at(
        "activation_band = 0.3",
        "activation_band = 0.3\ncrowd_turn = 2.0",
        "avoidance.crowd_turn",
        &["π/2"],
    );
    invalid_at(
        "activation_band = 0.3",
        "activation_band = 0.3\ncrowd_turn = -0.1",
        "avoidance.crowd_turn",
        &["≥ 0"],
    );
}

#[test]
fn reciprocal_must_be_a_boolean() {
    parse_at(
        "activation_band = 0.3",
        "activation_band = 0.3\nreciprocal = \"yes\"",
        &["reciprocal"],
    );
}

#[test]
fn zero_mass() {
    let e = invalid_at(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nparams = { m11 = 0.0 }",
        "vehicles[0].params.m11",
        &["towfish", "m11", "positive"],
    );
    assert!(matches!(e, SimError::Vehicle { .. }), "{e:?}");
}

#[test]
fn zero_mass_in_a_multi_line_params_table() {
    // A `[vehicles.params]` sub-table: the line is that of m33 itself.
    let text = with(
        "initial = [3.0, 0.0, 0.0]\n",
        "initial = [3.0, 0.0, 0.0]\n[vehicles.params]\nm11 = 120.0\nm33 = 0.0\n",
    );
    invalid(
        &text,
        "vehicles[0].params.m33",
        line_of(&text, "m33"),
        &["m33", "positive"],
    );
}

#[test]
fn negative_damping() {
    invalid_at(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nparams = { d22 = -1.0 }",
        "vehicles[0].params.d22",
        &["d22", "non-negative"],
    );
}

#[test]
fn negative_quadratic_damping_names_the_config_key() {
    invalid_at(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nparams = { d_vv = -1.0 }",
        "vehicles[0].params.d_vv",
        &["non-negative"],
    );
}

#[test]
fn negative_quadratic_damping_is_rejected_at_its_line() {
    let text = with(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nparams = { d_vv = -1.0 }",
    );
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e:?}");
    assert_eq!(e.line(), Some(line_of(&text, "d_vv")), "{e}");
    assert!(e.to_string().contains("non-negative"), "{e}");
}

#[test]
fn zero_surge_force_limit() {
    invalid_at(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nparams = { tau_u_max = 0.0 }",
        "vehicles[0].params.tau_u_max",
        &["positive"],
    );
}

#[test]
fn zero_kinematic_speed() {
    let text = with(
        "name = \"auv1\"\nmodel = \"kinematic\"\nspeed_max = 1.0",
        "name = \"auv1\"\nmodel = \"kinematic\"\nspeed_max = 0.0",
    );
    invalid(
        &text,
        "vehicles[1].speed_max",
        line_of(&text, "speed_max = 0.0"),
        &["auv1", "positive"],
    );
}

#[test]
fn zero_kinematic_speed_is_rejected() {
    let text = with(
        "name = \"auv1\"\nmodel = \"kinematic\"\nspeed_max = 1.0",
        "name = \"auv1\"\nmodel = \"kinematic\"\nspeed_max = 0.0",
    );
    let e = load_err(&text);
    let ConfigError::Invalid { source, .. } = &e else {
        panic!("expected Invalid, got {e:?}")
    };
    assert!(
        matches!(source.as_ref(), SimError::Vehicle { vehicle, .. } if vehicle == "auv1"),
        "{e:?}"
    );
    assert!(e.to_string().contains("speed_max"), "{e}");
}

#[test]
fn speed_max_on_a_marine_vehicle() {
    invalid_at(
        "preset = \"towfish\"",
        "preset = \"towfish\"\nspeed_max = 2.0",
        "vehicles[0].speed_max",
        &["kinematic", "u_max"],
    );
}

#[test]
fn marine_only_fields_on_a_kinematic_vehicle() {
    let text = with(
        "name = \"auv1\"\nmodel = \"kinematic\"",
        "name = \"auv1\"\nmodel = \"kinematic\"\npreset = \"titanic\"",
    );
    let e = load_err(&text);
    assert_eq!(e.line(), Some(line_of(&text, "titanic")), "{e}");
    let text = with(
        "name = \"auv1\"\nmodel = \"kinematic\"",
        "name = \"auv1\"\nmodel = \"kinematic\"\nparams = { m11 = 0.0 }",
    );
    let e = load_err(&text);
    assert_eq!(e.line(), Some(line_of(&text, "params")), "{e}");
}

#[test]
fn safety_distance_below_radius() {
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.3",
        "obstacles[0].safety_distance",
        &["radius"],
    );
}

#[test]
fn negative_margin() {
    invalid_at(
        "safety_distance = 0.5",
        "margin = -0.1",
        "obstacles[0].margin",
        &["≥ 0"],
    );
}

#[test]
fn both_safety_distance_and_margin() {
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nmargin = 0.1",
        "obstacles[0].margin",
        &["not both"],
    );
}

#[test]
fn moving_obstacle_with_both_velocity_and_path() {
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nvelocity = [0.1, 0.0]\npath = [[9.0, 0.0]]",
        "obstacles[0].path",
        &["either velocity or path"],
    );
}

#[test]
fn moving_obstacle_path_without_speed() {
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.5\npath = [[9.0, 0.0]]",
        "obstacles[0].path",
        &["needs a speed"],
    );
}

#[test]
fn moving_obstacle_speed_without_path() {
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nspeed = 0.3",
        "obstacles[0].speed",
        &["belong to a path"],
    );
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nvelocity = [0.2, 0.0]\nloop = true",
        "obstacles[0].loop",
        &["not to a constant velocity"],
    );
}

#[test]
fn moving_obstacle_path_repeating_a_point() {
    // The second point repeats the first: a segment of length 0.
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nspeed = 0.3\npath = [[9.0, 0.0], [9.0, 0.0]]",
        "obstacles[0].path[1]",
        &["length 0"],
    );
    // Looping back onto the centre from a last point equal to it.
    invalid_at(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nspeed = 0.3\nloop = true\npath = [[9.0, 0.0], [6.0, 0.0]]",
        "obstacles[0].path[1]",
        &["length 0"],
    );
}

#[test]
fn moving_obstacle_values_out_of_range() {
    let e = load_err(&with(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nvelocity = [80.0, 0.0]",
    ));
    assert!(e.to_string().contains("obstacles[0].velocity[0]"), "{e}");
    let e = load_err(&with(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nspeed = 0.0\npath = [[9.0, 0.0]]",
    ));
    assert!(e.to_string().contains("obstacles[0].speed"), "{e}");
    let e = load_err(&with(
        "safety_distance = 0.5",
        "safety_distance = 0.5\nspeed = 0.3\npath = [[9.0, 0.0, 1.0]]",
    ));
    assert!(e.to_string().contains("obstacles[0].path[0]"), "{e}");
}

#[test]
fn moving_obstacles_load_with_their_motion() {
    let s = load_str(
        &with(
            "safety_distance = 0.5",
            "safety_distance = 0.5\nspeed = 0.5\nloop = true\npath = [[9.0, 0.0], [9.0, 4.0]]",
        ),
        FILE,
    )
    .expect("loads");
    let o = &s.obstacles[0];
    assert!(o.is_moving());
    // Along (6, 0) → (9, 0) → (9, 4) → back, at 0.5 m/s: at t = 8 s, 4 m along: (9, 1).
    let (c, v) = o.state_at(8.0);
    assert!((c - nalgebra::Vector2::new(9.0, 1.0)).norm() < 1e-12, "{c}");
    assert!((v - nalgebra::Vector2::new(0.0, 0.5)).norm() < 1e-12, "{v}");
    // The closed loop is 3 + 4 + 5 = 12 m long: at t = 24 + 2 s it is 1 m along again.
    let (c, _) = o.state_at(26.0);
    assert!((c - nalgebra::Vector2::new(7.0, 0.0)).norm() < 1e-9, "{c}");
}

#[test]
fn negative_current_sigma() {
    let text = format!("{BASE}\n[current]\nkind = \"gauss-markov\"\nsigma = -0.1\n");
    invalid(
        &text,
        "current.sigma",
        line_of(&text, "sigma"),
        &["non-negative"],
    );
}

#[test]
fn current_mean_above_its_bound() {
    let text = format!(
        "{BASE}\n[current]\nkind = \"gauss-markov\"\nvelocity = [0.3, 0.0]\nspeed_max = 0.2\n"
    );
    invalid(
        &text,
        "current.speed_max",
        line_of(&text, "speed_max = 0.2"),
        &["mean"],
    );
}

#[test]
fn nan_constant_current() {
    let text = format!("{BASE}\n[current]\nkind = \"constant\"\nvelocity = [0.1, nan]\n");
    invalid(
        &text,
        "current.velocity[1]",
        line_of(&text, "velocity = [0.1, nan]"),
        &["finite"],
    );
}

#[test]
fn nan_gauss_markov_mean_names_the_config_key() {
    let text = format!("{BASE}\n[current]\nkind = \"gauss-markov\"\nvelocity = [0.1, nan]\n");
    invalid(
        &text,
        "current.velocity[1]",
        line_of(&text, "velocity = [0.1, nan]"),
        &["finite"],
    );
}

// ---------------------------------------------------------------------------------------------
// Initial positions

#[test]
fn vehicle_inside_an_obstacle_safety_distance() {
    let e = invalid_at(
        "initial = [0.0, -1.0, 0.0]",
        "initial = [6.1, 0.2, 0.0]",
        "vehicles[2].initial",
        &["auv2", "obstacle 0", "inside its safety distance"],
    );
    assert!(matches!(e, SimError::StartsInsideObstacle { .. }), "{e:?}");
}

#[test]
fn vehicle_between_radius_and_safety_distance() {
    // 0.45 m from the centre: outside the 0.4 m disc, inside the 0.5 m safety distance.
    invalid_at(
        "initial = [0.0, -1.0, 0.0]",
        "initial = [6.0, -0.45, 0.0]",
        "vehicles[2].initial",
        &["auv2", "0.450 m", "0.500 m"],
    );
}

#[test]
fn two_vehicles_at_the_same_point() {
    let e = invalid_at(
        "initial = [0.0, -1.0, 0.0]",
        "initial = [0.0, 1.0, 1.5]",
        "vehicles[2].initial",
        &["auv1", "auv2", "same point"],
    );
    assert!(matches!(e, SimError::SamePosition { .. }), "{e:?}");
}

// ---------------------------------------------------------------------------------------------
// Formation and graph

#[test]
fn link_naming_a_missing_vehicle() {
    let e = invalid_at(
        "  [\"towfish\", \"auv2\"],",
        "  [\"towfish\", \"auv9\"],",
        "formation.links[1][1]",
        &["auv9", "does not exist"],
    );
    assert!(matches!(e, SimError::UnknownVehicle { .. }), "{e:?}");
}

#[test]
fn self_loop_link() {
    let text = with("  [\"auv1\", \"auv2\"],", "  [\"auv1\", \"auv1\"],");
    let e = load_err(&text);
    let ConfigError::Invalid { source, .. } = &e else {
        panic!("expected Invalid, got {e:?}")
    };
    assert!(matches!(source.as_ref(), SimError::Graph(_)), "{e:?}");
    assert!(e.to_string().contains("self-loop"), "{e}");
    let table = block(&text, line_of(&text, "[formation]"));
    assert!(table.contains(&e.line().expect("line")), "{e}");
}

/// A disconnected formation graph is no error since formations may hold several teams (each
/// connected part is a team of its own, with its own leader and phases): it is accepted with a
/// warning, and a vehicle in no link holds its start point.
#[test]
fn disconnected_formation_graph_is_a_warning() {
    // auv2 is in no link: two components.
    let text = with("  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n", "");
    let s = load_str(&text, FILE).expect("a formation in two parts loads");
    let warnings = s.warnings();
    assert!(
        warnings.iter().any(|w| w.contains("2 connected parts")),
        "{warnings:?}"
    );
    let mission = towfleet_sim::MissionState::new(&s);
    assert_eq!(mission.teams().len(), 2);
    assert_eq!(mission.leader_of(2), None);
}

#[test]
fn incidence_matrix_with_a_bad_column() {
    // Column 1 holds two +1: not a link.
    let text = with(
        "links = [\n  [\"towfish\", \"auv1\"],\n  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n]",
        "incidence = [[1, 1], [-1, 1], [0, -1]]",
    );
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e:?}");
    assert!(e.to_string().contains("incidence column 1"), "{e}");
    let table = block(&text, line_of(&text, "[formation]"));
    assert!(table.contains(&e.line().expect("line")), "{e}");
}

#[test]
fn incidence_matrix_with_an_entry_other_than_plus_minus_one() {
    let text = with(
        "links = [\n  [\"towfish\", \"auv1\"],\n  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n]",
        "incidence = [[1, 0], [-1, 2], [0, -1]]",
    );
    let e = load_err(&text);
    assert!(e.to_string().contains("incidence column 1"), "{e}");
    assert!(e.to_string().contains("1 entries other than"), "{e}");
}

#[test]
fn incidence_errors_point_at_the_incidence_line() {
    let text = with(
        "links = [\n  [\"towfish\", \"auv1\"],\n  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n]",
        "incidence = [[1, 1], [-1, 1], [0, -1]]",
    );
    invalid(
        &text,
        "formation.incidence",
        line_of(&text, "incidence"),
        &["incidence column 1"],
    );
}

#[test]
fn incidence_matrix_with_a_row_missing() {
    let text = with(
        "links = [\n  [\"towfish\", \"auv1\"],\n  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n]",
        "incidence = [[1, 0], [-1, 1]]",
    );
    invalid(
        &text,
        "formation.incidence",
        line_of(&text, "incidence"),
        &["one row per vehicle"],
    );
}

#[test]
fn ragged_incidence_matrix() {
    let text = with(
        "links = [\n  [\"towfish\", \"auv1\"],\n  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n]",
        "incidence = [[1, 0], [-1, 1, 0], [0, -1]]",
    );
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("incidence row 1 has 3 entries, expected 2"),
        "{e}"
    );
}

#[test]
fn no_graph_given() {
    let text = with(
        "links = [\n  [\"towfish\", \"auv1\"],\n  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n]\n",
        "",
    );
    invalid(
        &text,
        "formation",
        line_of(&text, "[formation]"),
        &["exactly one of"],
    );
}

#[test]
fn two_graphs_given() {
    let text = with(
        "kind = \"displacement\"",
        "kind = \"displacement\"\ngraph = \"ring\"",
    );
    invalid(
        &text,
        "formation",
        line_of(&text, "[formation]"),
        &["exactly one of"],
    );
}

#[test]
fn wrong_number_of_formation_positions() {
    let e = invalid_at(
        "positions = [[4.0, 0.0], [1.0, 3.0], [1.0, -3.0]]",
        "positions = [[4.0, 0.0], [1.0, 3.0]]",
        "formation.positions",
        &["2 entries for 3 vehicles"],
    );
    assert!(
        matches!(
            e,
            SimError::FormationSize {
                expected: 3,
                found: 2
            }
        ),
        "{e:?}"
    );
}

#[test]
fn too_many_formation_positions_with_a_generated_graph() {
    let text = with(
        "links = [\n  [\"towfish\", \"auv1\"],\n  [\"towfish\", \"auv2\"],\n  [\"auv1\", \"auv2\"],\n]",
        "graph = \"minimally-rigid\"",
    )
    .replace("[1.0, -3.0]]", "[1.0, -3.0], [2.0, 2.0]]");
    invalid(
        &text,
        "formation.positions",
        line_of(&text, "positions"),
        &["4 entries for 3 vehicles"],
    );
}

// ---------------------------------------------------------------------------------------------
// Vehicles: roles and names

#[test]
fn two_leaders() {
    let text = with("name = \"auv1\"\n", "name = \"auv1\"\nrole = \"leader\"\n");
    let e = load_err(&text);
    let ConfigError::Invalid { source, line, .. } = &e else {
        panic!("expected Invalid, got {e:?}")
    };
    assert!(
        matches!(source.as_ref(), SimError::TooManyLeaders { count: 2, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("towfish, auv1"), "{e}");
    // At least inside the vehicles (not line 1 or elsewhere).
    assert!(*line >= nth_header(&text, "[[vehicles]]", 0), "{e}");
}

#[test]
fn two_leaders_point_at_the_second_leader() {
    let text = with("name = \"auv1\"\n", "name = \"auv1\"\nrole = \"leader\"\n");
    let lines: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains("role = \"leader\""))
        .map(|(i, _)| i + 1)
        .collect();
    invalid(&text, "vehicles[1].role", lines[1], &["towfish, auv1"]);
}

#[test]
fn duplicate_vehicle_names() {
    // The formation references names, so drop it: the duplicate is the only fault.
    let start = BASE.find("[formation]").expect("formation");
    let end = BASE.find("[avoidance]").expect("avoidance");
    let text = format!("{}{}", &BASE[..start], &BASE[end..]);
    let text = replace_in(&text, "name = \"auv2\"", "name = \"auv1\"");
    let lines: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains("name = \"auv1\""))
        .map(|(i, _)| i + 1)
        .collect();
    let e = invalid(
        &text,
        "vehicles[2].name",
        lines[1],
        &["two vehicles are named 'auv1'"],
    );
    assert!(matches!(e, SimError::DuplicateVehicle { .. }), "{e:?}");
}

#[test]
fn triplicate_vehicle_names_point_at_the_first_repeat() {
    let start = BASE.find("[formation]").expect("formation");
    let end = BASE.find("[avoidance]").expect("avoidance");
    let text = format!("{}{}", &BASE[..start], &BASE[end..])
        .replace("name = \"auv1\"", "name = \"x\"")
        .replace("name = \"auv2\"", "name = \"x\"")
        .replace("name = \"towfish\"", "name = \"x\"");
    let second = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains("name = \"x\""))
        .map(|(i, _)| i + 1)
        .nth(1)
        .expect("two");
    invalid(&text, "vehicles[1].name", second, &["'x'"]);
}

#[test]
fn duplicate_names_with_a_formation_still_report_the_duplicate() {
    // The usual mistake: a [[vehicles]] block copied and not renamed, the links unchanged.
    let text = with("name = \"auv2\"", "name = \"auv1\"");
    let e = load_err(&text);
    assert!(
        e.to_string().contains("two vehicles are named 'auv1'"),
        "{e}"
    );
}

#[test]
fn duplicate_names_with_a_formation_are_rejected() {
    let text = with("name = \"auv2\"", "name = \"auv1\"");
    let e = load_err(&text);
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e:?}");
}

// ---------------------------------------------------------------------------------------------
// Unknown enum values

#[test]
fn unknown_method() {
    let msg = parse_at("method = \"nsb\"", "method = \"magic\"", &["magic"]);
    for v in ["nsb", "nsb-nested", "weighted-sum", "layered"] {
        assert!(msg.contains(v), "{v} not listed in {msg}");
    }
}

#[test]
fn unknown_model() {
    let msg = parse_at(
        "name = \"auv1\"\nmodel = \"kinematic\"",
        "name = \"auv1\"\nmodel = \"boat\"",
        &["boat"],
    );
    assert!(msg.contains("kinematic") && msg.contains("marine"), "{msg}");
}

#[test]
fn unknown_preset() {
    let e = invalid_at(
        "preset = \"towfish\"",
        "preset = \"titanic\"",
        "vehicles[0].preset",
        &[
            "titanic",
            "cybership2",
            "small_auv",
            "towfish",
            "paper_default",
        ],
    );
    assert!(matches!(e, SimError::Vehicle { .. }), "{e:?}");
}

#[test]
fn unknown_integrator() {
    parse_at(
        "integrator = \"rk4\"",
        "integrator = \"leapfrog\"",
        &["leapfrog", "rk4", "euler"],
    );
}

#[test]
fn unknown_role() {
    parse_at(
        "role = \"leader\"",
        "role = \"captain\"",
        &["captain", "leader", "follower"],
    );
}

#[test]
fn unknown_formation_kind() {
    parse_at(
        "kind = \"displacement\"",
        "kind = \"bearing\"",
        &["bearing", "displacement", "distance"],
    );
}

#[test]
fn unknown_current_kind() {
    let text = format!("{BASE}\n[current]\nkind = \"tidal\"\n");
    parse_err(&text, line_of(&text, "tidal"), &["tidal", "gauss-markov"]);
}

// ---------------------------------------------------------------------------------------------
// Nothing panics

/// Every prefix of the base (cut at a line or inside one) and every single-line deletion gives
/// `Ok` or an error with a line inside the text; never a panic.
#[test]
fn truncations_and_deletions_never_panic() {
    let n = BASE.lines().count();
    let mut cuts: Vec<String> = BASE
        .char_indices()
        .map(|(i, _)| BASE[..i].to_string())
        .collect();
    for k in 0..n {
        let kept: Vec<&str> = BASE
            .lines()
            .enumerate()
            .filter(|&(i, _)| i != k)
            .map(|(_, l)| l)
            .collect();
        cuts.push(kept.join("\n"));
    }
    for text in &cuts {
        let result = std::panic::catch_unwind(|| load_str(text, FILE));
        let result = result.unwrap_or_else(|_| panic!("panicked on:\n{text}"));
        if let Err(e) = result {
            let line = e.line().expect("line");
            assert!(
                line >= 1 && line <= text.lines().count().max(1),
                "{e}: line out of range for\n{text}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Polygons and polylines (issue 14)

/// A polygon (the breakwater, a C open towards −x round (20, 5)) and a pier, clear of every
/// start and target, each point of the polygon on its own line.
const SHAPES: &str = r#"
[[polygons]]
name = "breakwater"
margin = 0.2
points = [
  [20.0, 4.0],
  [24.0, 4.0],
  [24.0, 8.0],
  [20.0, 8.0],
  [20.0, 7.0],
  [23.0, 7.0],
  [23.0, 5.0],
  [20.0, 5.0],
]

[[polylines]]
name = "pier"
points = [[10.0, -6.0], [10.0, -3.0], [11.0, -2.5]]
"#;

fn with_shapes(old: &str, new: &str) -> String {
    let text = format!("{BASE}{SHAPES}");
    replace_in(&text, old, new)
}

/// `invalid` for a mutation of BASE + SHAPES, at the line holding the last line of `new`.
fn shape_invalid_at(old: &str, new: &str, field: &str, words: &[&str]) -> SimError {
    let text = with_shapes(old, new);
    let line = line_of(&text, last_line(new));
    invalid(&text, field, line, words)
}

#[test]
fn base_with_shapes_is_valid() {
    let s = load_str(&format!("{BASE}{SHAPES}"), FILE).expect("loads");
    assert_eq!(s.shapes.len(), 2);
    assert_eq!(s.shapes[0].name.as_deref(), Some("breakwater"));
    assert_eq!(s.shapes[0].margin, 0.2);
    // The default margin is the discs' default.
    assert_eq!(
        s.shapes[1].margin,
        towfleet_sim::scenario::DEFAULT_OBSTACLE_MARGIN
    );
    assert_eq!(s.shape_field(1), "polylines[0]");
}

#[test]
fn too_few_points_name_the_points() {
    let e = shape_invalid_at(
        "points = [[10.0, -6.0], [10.0, -3.0], [11.0, -2.5]]",
        "points = [[10.0, -6.0]]",
        "polylines[0].points",
        &["polyline 'pier'", "1 points: a polyline needs at least 2"],
    );
    assert!(matches!(e, SimError::Shape { .. }), "{e:?}");
}

#[test]
fn a_repeated_point_names_the_second() {
    let e = shape_invalid_at(
        "  [24.0, 8.0],\n",
        "  [24.0, 8.0],\n  [24, 8],\n",
        "polygons[0].points[3]",
        &["points 2 and 3 coincide"],
    );
    assert!(matches!(e, SimError::Shape { .. }), "{e:?}");
}

/// A polygon is closed implicitly: repeating its first point at the end is a zero-length edge,
/// reported at that last point.
#[test]
fn a_polygon_that_repeats_its_first_point_is_refused_there() {
    shape_invalid_at(
        "  [20.0, 5.0],\n]",
        "  [20.0, 5.0],\n  [20, 4]]",
        "polygons[0].points[8]",
        &["points 8 and 0 coincide"],
    );
}

#[test]
fn a_non_finite_point_is_named() {
    shape_invalid_at(
        "  [23.0, 7.0],\n",
        "  [23.0, nan],\n",
        "polygons[0].points[5]",
        &["point 5 is not finite"],
    );
}

#[test]
fn a_point_of_three_numbers_is_a_length_error() {
    let e = shape_invalid_at(
        "  [23.0, 7.0],\n",
        "  [23.0, 7.0, 1.0],\n",
        "polygons[0].points[5]",
        &["invalid length 3, expected exactly 2 numbers"],
    );
    assert!(matches!(e, SimError::ArrayLength { .. }), "{e:?}");
}

/// A self-intersecting polygon is refused: its inside would be ambiguous.
#[test]
fn a_self_intersecting_polygon_is_refused() {
    let text = with_shapes(
        "  [20.0, 8.0],\n  [20.0, 7.0],\n",
        "  [20.0, 8.0],\n  [25.0, 6.0],\n",
    );
    let line = 1 + text
        .lines()
        .position(|l| l == "points = [")
        .expect("the polygon's points");
    let e = invalid(
        &text,
        "polygons[0].points",
        line,
        &["polygon 'breakwater'", "cross or touch", "not simple"],
    );
    assert!(
        matches!(
            e,
            SimError::Shape {
                source: towfleet_task::geometry::ShapeError::SelfIntersecting { .. },
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn points_and_points_file_are_exclusive_and_one_is_needed() {
    shape_invalid_at(
        "name = \"pier\"\n",
        "name = \"pier\"\npoints_file = \"pier.csv\"\n",
        "polylines[0].points_file",
        &["either points or points_file"],
    );
    let text = with_shapes(
        "points = [[10.0, -6.0], [10.0, -3.0], [11.0, -2.5]]\n",
        "margin = 0.1\n",
    );
    let header = nth_header(&text, "[[polylines]]", 0);
    let e = load_err(&text);
    let ConfigError::Invalid { field, line, .. } = &e else {
        panic!("{e:?}");
    };
    assert_eq!(field, "polylines[0]");
    assert!(block(&text, header).contains(line), "{e}");
    assert!(e.to_string().contains("points_file"), "{e}");
}

#[test]
fn a_negative_shape_margin_is_refused() {
    shape_invalid_at(
        "margin = 0.2\n",
        "margin = -0.2\n",
        "polygons[0].margin",
        &["must be a finite number ≥ 0"],
    );
}

#[test]
fn an_unknown_shape_field_lists_the_fields() {
    let text = with_shapes("margin = 0.2\n", "margin = 0.2\nradius = 1.0\n");
    parse_err(
        &text,
        line_of(&text, "radius = 1.0"),
        &["radius", "points", "points_file", "margin", "name"],
    );
}

#[test]
fn a_start_inside_a_polygon_or_its_margin_is_refused() {
    // auv1 inside the breakwater's solid part (x 23..24, y 5..7).
    let e = shape_invalid_at(
        "initial = [0.0, 1.0, 0.0]",
        "initial = [23.5, 6.0, 0.0]",
        "vehicles[1].initial",
        &[
            "vehicle 'auv1' starts inside, 0.500 m from the boundary of polygon 'breakwater' (polygons[0])",
        ],
    );
    assert!(matches!(e, SimError::StartsInsideShape { .. }), "{e:?}");
    // Outside, but 0.15 m from its inner wall y = 7 (margin 0.2).
    shape_invalid_at(
        "initial = [0.0, 1.0, 0.0]",
        "initial = [21.0, 6.85, 0.0]",
        "vehicles[1].initial",
        &[
            "starts 0.150 m from the boundary of polygon 'breakwater'",
            "0.200 m",
        ],
    );
    // Inside the bay, clear of the margin: fine.
    load_str(
        &with_shapes("initial = [0.0, 1.0, 0.0]", "initial = [21.0, 6.0, 0.0]"),
        FILE,
    )
    .expect("a start in the bay is valid");
}

#[test]
fn a_start_within_a_polyline_margin_is_refused() {
    shape_invalid_at(
        "initial = [0.0, -1.0, 0.0]",
        "initial = [10.05, -4.0, 0.0]",
        "vehicles[2].initial",
        &["vehicle 'auv2' starts 0.050 m from the boundary of polyline 'pier' (polylines[0])"],
    );
}

#[test]
fn a_target_inside_a_polygon_is_refused() {
    let e = shape_invalid_at(
        "target = [15.0, 0.0]",
        "target = [21.0, 4.5]",
        "mission.target",
        &[
            "target (21, 4.5) lies inside, 0.500 m from the boundary of polygon 'breakwater' (polygons[0])",
            "cannot be reached",
        ],
    );
    assert!(matches!(e, SimError::TargetInsideShape { .. }), "{e:?}");
}

/// The scratch folder of one test, with `files` written into it.
fn folder(name: &str, files: &[(&str, &str)]) -> towfleet_testkit::Scratch {
    let dir = towfleet_testkit::Scratch::new("config-errors", name);
    for (file, text) in files {
        std::fs::write(dir.join(file), text).expect("write");
    }
    dir
}

/// `points_file` is read relative to the scenario file: a header, blank lines and rows `x,y`.
#[test]
fn points_files_are_read_beside_the_scenario() {
    let text = with_shapes(
        "points = [[10.0, -6.0], [10.0, -3.0], [11.0, -2.5]]",
        "points_file = \"piers/pier.csv\"",
    );
    let dir = folder("points-file", &[("case.toml", &text)]);
    std::fs::create_dir_all(dir.join("piers")).expect("mkdir");
    std::fs::write(
        dir.join("piers/pier.csv"),
        "x,y\n10,-6\n\n10.0, -3.0\n11,-2.5\n",
    )
    .expect("write");
    let s = towfleet_sim::config::load_file(&dir.join("case.toml")).expect("loads");
    assert_eq!(s.shapes[1].shape.points().len(), 3);
    assert_eq!(
        s.shapes[1].shape.points()[2],
        nalgebra::Vector2::new(11.0, -2.5)
    );
}

/// Errors in a `points_file` name the scenario's field and line, and the CSV file and line.
#[test]
fn points_file_errors_name_both_files() {
    let text = with_shapes(
        "points = [[10.0, -6.0], [10.0, -3.0], [11.0, -2.5]]",
        "points_file = \"pier.csv\"",
    );
    let line = line_of(&text, "points_file = \"pier.csv\"");
    let check = |csv: Option<&str>, words: &[&str]| -> SimError {
        let files: Vec<(&str, &str)> = csv.iter().map(|c| ("pier.csv", *c)).collect();
        let dir = folder("points-file-errors", &files);
        let path = dir.join("case.toml");
        std::fs::write(&path, &text).expect("write");
        let e = towfleet_sim::config::load_file(&path).expect_err("refused");
        let shown = e.to_string();
        let ConfigError::Invalid {
            field,
            line: got,
            source,
            ..
        } = e
        else {
            panic!("{shown}");
        };
        assert_eq!(
            (field.as_str(), got),
            ("polylines[0].points_file", line),
            "{shown}"
        );
        assert!(shown.contains("pier.csv"), "{shown}");
        for w in words {
            assert!(shown.contains(w), "{w:?} not in {shown:?}");
        }
        *source
    };
    let e = check(None, &["cannot read"]);
    assert!(
        matches!(e, SimError::PointsFile { line: None, .. }),
        "{e:?}"
    );
    let e = check(
        Some("x,y\n10,-6\n10,oops\n"),
        &["pier.csv:3", "`10,oops` is not a point"],
    );
    assert!(
        matches!(e, SimError::PointsFile { line: Some(3), .. }),
        "{e:?}"
    );
    check(Some("10,-6\n10,-3,0\n"), &["pier.csv:2", "two numbers"]);
    check(Some("10,-6\n2e6,-3\n"), &["pier.csv:2", "out of range"]);
    let e = check(
        Some("x,y\n10,-6\n\n10,-6\n"),
        &["points 0 and 1 coincide", "point 1 is line 4"],
    );
    assert!(matches!(e, SimError::Shape { .. }), "{e:?}");
    check(
        Some("x,y\n10,-6\n"),
        &["1 points: a polyline needs at least 2"],
    );
}

/// Syntax and type errors name the key path their span falls on (`ConfigError::field`, the
/// Python package's `ConfigError.field`): a value of the wrong type, an unknown key, an array
/// (its key: fixed-length arrays are read whole), a key of an array of tables, a syntax error
/// inside a value.
#[test]
fn parse_errors_name_their_key_path() {
    let cases: [(&str, &str, &str); 6] = [
        (
            "activation_band = 0.3",
            "activation_band = \"x\"",
            "avoidance.activation_band",
        ),
        (
            "activation_band = 0.3",
            "activation_bandz = 0.3",
            "avoidance.activation_bandz",
        ),
        ("speed = 1.0", "speed = 1.0.0", "mission.speed"),
        (
            "target = [15.0, 0.0]",
            "target = [15.0, \"y\"]",
            "mission.target",
        ),
        ("dt = 0.01", "dt = [0.01]", "simulation.dt"),
        (
            "integrator = \"rk4\"",
            "integrator = 4",
            "simulation.integrator",
        ),
    ];
    for (from, to, field) in cases {
        let text = BASE.replace(from, to);
        assert_ne!(text, BASE, "{from}");
        let e = load_err(&text);
        assert!(matches!(e, ConfigError::Parse { .. }), "{to}: {e:?}");
        assert_eq!(e.field(), Some(field), "{to}: {e}");
    }
    // In an array of tables: the table's index.
    let text = BASE.replace("name = \"auv1\"", "name = \"auv1\"\nradius = \"big\"");
    let e = load_err(&text);
    assert_eq!(e.field(), Some("vehicles[1].radius"), "{e}");
    // Between keys, a syntax error names none.
    let e = load_err(&format!("{BASE}\n= 3\n"));
    assert!(matches!(e, ConfigError::Parse { .. }), "{e:?}");
    // Semantic errors keep their field.
    let e = load_err(&BASE.replace("dt = 0.01", "dt = -0.01"));
    assert_eq!(e.field(), Some("simulation.dt"), "{e}");
}

/// Gains too large for the time step, and a current as fast as a kinematic vehicle, are
/// accepted with warnings that give the numbers and the bound (dt ≤ 1/Λ, or 1/(2Λ) with
/// separation); the bundled scenes raise none of them.
#[test]
fn step_and_current_warnings() {
    let scene = |extra: &str| {
        format!(
            "name = \"w\"\n{extra}\n\
             [[vehicles]]\nname = \"v\"\nmodel = \"kinematic\"\ninitial = [0.0, 0.0, 0.0]\n\
             target = [20.0, 0.0]\n\
             [[obstacles]]\ncentre = [10.0, 0.3]\nradius = 1.0\nsafety_distance = 1.5\n"
        )
    };
    let warnings = |extra: &str| load_str(&scene(extra), "w.toml").expect("valid").warnings();
    assert!(warnings("[simulation]\ndt = 1.0").is_empty());
    let w = warnings("[simulation]\ndt = 2.0");
    assert!(
        w.iter()
            .any(|w| w.contains("avoidance.gain = 1 1/s") && w.contains("dt ≤ 1 s")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|w| w.contains("mission.target_gain") && w.contains("does not settle")),
        "{w:?}"
    );
    let w = warnings("[simulation]\ndt = 0.5\n[avoidance]\ngain = 5.0");
    assert!(w.iter().any(|w| w.contains("dt ≤ 0.2 s")), "{w:?}");
    let w = warnings("[current]\nkind = \"constant\"\nvelocity = [0.6, 0.8]");
    assert!(
        w.iter()
            .any(|w| w.contains("current reaches 1 m/s") && w.contains("vehicle(s) v")),
        "{w:?}"
    );
    assert!(warnings("[current]\nkind = \"constant\"\nvelocity = [0.6, 0.7]").is_empty());
}

/// Two vehicles with bodies (radius 0.5 m) and no `avoidance.separation` still keep a barrier
/// between them, so dt > 1/(2Λ) is warned about (regression: the warning looked at the
/// separation alone, and at dt = 1 s the two bodies overlapped by 0.996 m without a word);
/// likewise a displacement formation whose feedback step cannot converge, K·dt·λ_max(L) ≥ 2
/// (regression: Case 3 at dt ≥ 0.4 s, λ_max = 5, never formed, unwarned).
#[test]
fn bodies_and_formation_gains_are_warned_about_at_long_steps() {
    let two = |dt: f64| {
        format!(
            "name = \"two\"\n[simulation]\ndt = {dt:?}\n\
             [[vehicles]]\nname = \"a\"\nmodel = \"kinematic\"\nradius = 0.5\n\
             initial = [0.0, 0.0, 0.0]\ntarget = [10.0, 0.0]\n\
             [[vehicles]]\nname = \"b\"\nmodel = \"kinematic\"\nradius = 0.5\n\
             initial = [0.0, 3.0, 0.0]\ntarget = [10.0, 0.0]\n"
        )
    };
    let warnings = |text: &str| load_str(text, "w.toml").expect("valid").warnings();
    assert!(warnings(&two(0.5)).is_empty(), "{:?}", warnings(&two(0.5)));
    let w = warnings(&two(1.0));
    assert!(
        w.iter()
            .any(|w| w.contains("between vehicles") && w.contains("dt ≤ 0.5 s")),
        "{w:?}"
    );
    let case3 = std::fs::read_to_string(format!(
        "{}/../../configs/paper/case3.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("case3.toml reads");
    let at = |dt: &str| warnings(&case3.replace("dt = 0.01 ", &format!("dt = {dt} ")));
    assert!(
        !at("0.35").iter().any(|w| w.contains("formation.gain")),
        "{:?}",
        at("0.35")
    );
    let w = at("0.4");
    assert!(
        w.iter().any(|w| w.contains("formation.gain = 1 1/s")
            && w.contains("λ_max(L) = 5.000")
            && w.contains("dt < 0.4000 s")),
        "{w:?}"
    );
}

/// Two formation slots at the same point: a warning in the files' convention, the link counted
/// from 1 (as the doubled-link warning counts it) and its two vehicles named.
#[test]
fn coincident_slots_are_a_warning_naming_the_link_and_its_vehicles() {
    let text = with(
        "positions = [[4.0, 0.0], [1.0, 3.0], [1.0, -3.0]]",
        "positions = [[4.0, 0.0], [1.0, 3.0], [1.0, 3.0]]",
    );
    let w = load_str(&text, FILE)
        .expect("a warning, not an error")
        .warnings();
    assert!(
        w.iter()
            .any(|w| w.contains("formation link 3 (counted from 1")
                && w.contains("joins auv1 and auv2")
                && w.contains("coincide")),
        "{w:?}"
    );
    assert!(!w.iter().any(|w| w.contains("link 2 has")), "{w:?}");
}

/// Marine-only settings on a kinematic vehicle name the setting and say why, without a
/// made-up number (regression: "vehicles[1].params = NaN: applies to marine vehicles", found
/// black-box).
#[test]
fn marine_settings_on_a_kinematic_vehicle_show_no_value() {
    for (setting, field) in [
        ("params = { m11 = 30.0 }", "vehicles[1].params"),
        ("preset = \"towfish\"", "vehicles[1].preset"),
        ("guidance = { heading_gain = 2.0 }", "vehicles[1].guidance"),
    ] {
        let e = load_err(&with(
            "name = \"auv1\"\nmodel = \"kinematic\"",
            &format!("name = \"auv1\"\nmodel = \"kinematic\"\n{setting}"),
        ));
        assert_eq!(e.field(), Some(field), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("applies to marine vehicles") && !msg.contains("NaN"),
            "{msg}"
        );
    }
}

/// A blank vehicle name is refused (messages and trajectory.csv name vehicles by it), and a
/// team whose formed spacing is under the separation barrier's distance is warned about: the
/// barrier holds the pair apart and the team cannot form (both found black-box: accepted
/// silently; the second never formed, 274 infeasible steps).
#[test]
fn blank_names_are_refused_and_unformable_spacing_is_warned_about() {
    for blank in ["", "  "] {
        let e = load_err(&with("name = \"auv1\"", &format!("name = \"{blank}\"")));
        assert_eq!(e.field(), Some("vehicles[1].name"), "{e}");
    }
    // Names that would print alike as another's (found black-box: "v" and "v " both
    // accepted, as two vehicles).
    for odd in ["auv1 ", " auv1", "auv\\t1", "auv\\n1"] {
        let e = load_err(&with("name = \"auv1\"", &format!("name = \"{odd}\"")));
        assert_eq!(e.field(), Some("vehicles[1].name"), "{odd:?}: {e}");
        assert!(e.to_string().contains("start or end with a space"), "{e}");
    }
    // Spaces inside a name are fine.
    load_str(&BASE.replace("auv1", "auv one"), FILE).expect("a space inside a name");
    let warnings = |text: &str| load_str(text, FILE).expect("valid").warnings();
    assert!(
        !warnings(BASE)
            .iter()
            .any(|w| w.contains("apart in the formation")),
        "{:?}",
        warnings(BASE)
    );
    let w = warnings(&with("[avoidance]", "[avoidance]\nseparation = 5.0"));
    assert!(
        w.iter().any(|w| w.contains("apart in the formation")
            && w.contains("avoidance.separation 5 m")
            && w.contains("cannot form")),
        "{w:?}"
    );
}

/// A step too long for a marine vehicle's guidance loops is warned about, naming the loop
/// and the vehicle (regression: `paper_default` went non-finite at dt = 0.8 s with Euler and
/// `small_auv` cut 0.32 m into a safety distance at dt = 1 s, unwarned; found black-box).
#[test]
fn a_step_too_long_for_the_marine_guidance_is_warned_about() {
    let warnings = |dt: &str| {
        load_str(&with("dt = 0.01", &format!("dt = {dt}")), FILE)
            .expect("valid")
            .warnings()
    };
    assert!(
        !warnings("0.25")
            .iter()
            .any(|w| w.contains("long for the guidance")),
        "{:?}",
        warnings("0.25")
    );
    let w = warnings("0.3");
    assert!(
        w.iter()
            .any(|w| w.contains("long for the guidance of towfish")
                && w.contains("guidance.yaw_rate_gain = 4 1/s")
                && w.contains("dt ≤ 0.250 s")),
        "{w:?}"
    );
}
