//! The planner's own task reaches a TOML-configured run through the library: registered,
//! named in `[[stack]]`, it keeps every vehicle in the box, which the same scenario without it
//! does not; its parameters are checked like any configuration field.

use towfleet::sim::config::{ConfigError, load_str_with};
use towfleet::sim::{RunOutput, run};
use towfleet_example_planner::{SCENARIO, registry};

fn go(text: &str) -> RunOutput {
    let sc = load_str_with(&registry(), text, "keep-in-box.toml").expect("scenario loads");
    run(&sc, &mut |_, _, _| {}).expect("runs")
}

fn max_x(out: &RunOutput) -> f64 {
    out.recording
        .samples
        .iter()
        .map(|s| s.x)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn the_box_holds_every_vehicle() {
    let out = go(SCENARIO);
    assert_eq!(
        out.summary.stack,
        "(obstacles + separation + keep-in-box) / mission"
    );
    let x = max_x(&out);
    assert!(x <= 10.0 + 1e-9, "a vehicle reached x = {x}");
    // The leader pressed on to the wall (it wants to go to x = 20).
    assert!(x > 9.0, "x = {x}");
    assert!(!out.summary.reached_target);
    // The obstacle's safety distance held too (same level).
    assert!(out.summary.min_safety_margin_m.expect("an obstacle") >= -1e-9);
}

#[test]
fn without_the_box_the_leader_leaves_it() {
    let text = SCENARIO.replace(
        "  { type = \"keep-in-box\", x_min = -10.0, x_max = 10.0, y_min = -10.0, y_max = 10.0, gain = 1.0 },\n",
        "",
    );
    assert_ne!(text, SCENARIO);
    assert!(max_x(&go(&text)) > 15.0);
}

fn error(text: &str) -> (String, usize, String) {
    match load_str_with(&registry(), text, "keep-in-box.toml") {
        Err(ConfigError::Invalid { field, line, .. })
        | Err(ConfigError::Parse {
            line,
            message: field,
            ..
        }) => {
            let shown = load_str_with(&registry(), text, "keep-in-box.toml")
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            (field, line, shown)
        }
        Err(e) => panic!("unexpected {e:?}"),
        Ok(_) => panic!("accepted"),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle present")
        + 1
}

#[test]
fn a_parameter_of_the_wrong_type_names_file_line_and_field() {
    let text = SCENARIO.replace("x_max = 10.0", "x_max = \"ten\"");
    let (field, line, shown) = error(&text);
    assert_eq!(field, "stack[0].tasks[2].x_max");
    assert_eq!(line, line_of(&text, "x_max"));
    assert!(
        shown.starts_with(&format!("keep-in-box.toml:{line}:")),
        "{shown}"
    );
    assert!(shown.contains("expected a number"), "{shown}");
}

#[test]
fn a_missing_or_unknown_parameter_is_an_error() {
    let (field, _, shown) = error(&SCENARIO.replace("y_min = -10.0, ", ""));
    assert_eq!(field, "stack[0].tasks[2].y_min");
    assert!(shown.contains("missing parameter"), "{shown}");
    let (field, _, shown) = error(&SCENARIO.replace("gain = 1.0 }", "gain = 1.0, colour = 3 }"));
    assert_eq!(field, "stack[0].tasks[2].colour");
    assert!(shown.contains("no parameter `colour`"), "{shown}");
}

#[test]
fn an_unregistered_task_is_an_error_listing_the_known_ones() {
    // Through the built-in registry only, `keep-in-box` is unknown.
    let e =
        towfleet::sim::config::load_str(SCENARIO, "keep-in-box.toml").expect_err("unknown task");
    let shown = e.to_string();
    assert!(shown.contains("unknown task `keep-in-box`"), "{shown}");
    assert!(shown.contains("obstacles"), "{shown}");
    assert_eq!(e.line(), Some(line_of(SCENARIO, "type = \"keep-in-box\"")));
}
