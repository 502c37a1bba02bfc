//! The world scenarios of issue 14 (`configs/world/` and `configs/shapes/harbour.toml`), end to
//! end: after every step, every vehicle's distance to every obstacle — a disc where it is at
//! that time, a polygon or polyline from its nearest edge or vertex — stays at or above its
//! safety distance or margin plus the vehicle's radius (tolerance 5 mm); the leader reaches
//! the target or the stall is reported; the formation forms again after what broke it.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use towfleet_sim::scenario::Shape;
use towfleet_sim::{Scenario, Simulation, config};

/// How far a vehicle may come inside a safety distance or margin (m).
const SAFETY_TOLERANCE_M: f64 = 5e-3;

fn load(path: &str) -> Scenario {
    let path = format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"));
    config::load_file(std::path::Path::new(&path)).unwrap()
}

struct Outcome {
    disc_margin: f64,
    shape_margin: f64,
    summary: towfleet_sim::Summary,
}

fn run(sc: &Scenario) -> Outcome {
    let mut sim = Simulation::new(sc).unwrap();
    let (mut disc_margin, mut shape_margin) = (f64::INFINITY, f64::INFINITY);
    while !sim.finished() {
        sim.step().unwrap();
        for (v, spec) in sim.vehicles().iter().zip(&sc.vehicles) {
            let p = v.position();
            for o in &sc.obstacles {
                let (c, _) = o.state_at(sim.time());
                disc_margin = disc_margin.min((p - c).norm() - o.safety_distance - spec.radius);
            }
            for s in &sc.shapes {
                let d = match &s.shape {
                    Shape::Polygon(g) => g.nearest(p).distance,
                    Shape::Polyline(g) => g.nearest(p).distance,
                };
                shape_margin = shape_margin.min(d - s.margin - spec.radius);
            }
        }
    }
    Outcome {
        disc_margin,
        shape_margin,
        summary: sim.finish(0.0).summary,
    }
}

/// Safe, arrived (or the stall reported), formed again; returns the outcome.
fn check(path: &str) -> Outcome {
    let sc = load(path);
    let o = run(&sc);
    let s = &o.summary;
    assert!(
        o.disc_margin >= -SAFETY_TOLERANCE_M && o.shape_margin >= -SAFETY_TOLERANCE_M,
        "{path}: margins {} (discs) and {} (shapes)",
        o.disc_margin,
        o.shape_margin
    );
    assert!(
        s.reached_target || !s.stalled.is_empty(),
        "{path}: neither arrived nor reported a stall"
    );
    assert!(s.formation_time_s.is_some(), "{path}: formed");
    assert!(
        !s.reformed_times_s.is_empty(),
        "{path}: formed again after it broke"
    );
    let reported = s.min_safety_margin_m.unwrap();
    assert!(
        reported <= o.disc_margin.min(o.shape_margin) + 1e-9,
        "{path}: the summary's margin {reported} is above the one measured here"
    );
    o
}

#[test]
fn a_channel_narrower_than_the_formation_squeezes_it_and_it_forms_again() {
    let o = check("configs/world/channel.toml");
    assert!(o.summary.reached_target);
    // The banks bind: the AUVs come to their margin.
    assert!(o.shape_margin < 0.05, "{}", o.shape_margin);
}

#[test]
fn the_formation_rounds_a_headland() {
    let o = check("configs/world/headland.toml");
    assert!(o.summary.reached_target);
    assert!(o.shape_margin < 0.05, "{}", o.shape_margin);
}

#[test]
fn the_formation_leaves_through_a_harbour_entrance() {
    let o = check("configs/world/harbour-entrance.toml");
    assert!(o.summary.reached_target);
}

#[test]
fn the_harbour_example_with_every_obstacle_kind() {
    let o = check("configs/shapes/harbour.toml");
    assert!(o.summary.reached_target);
}

#[test]
fn the_crossing_vessel_is_kept_clear_of() {
    let o = check("configs/world/crossing-vessel.toml");
    assert!(
        o.disc_margin < 0.5,
        "the vessel passes close: {}",
        o.disc_margin
    );
}

/// A leader that arrives and a follower held 0.9 m off its slot at the target by an obstacle.
const FOLLOWER_STUCK: &str = r#"
name = "follower-stuck"
[simulation]
dt = 0.05
duration = 60.0
[mission]
target = [10.0, 0.0]
stop_at_target = false
[formation]
kind = "displacement"
anchoring = "shape"
gain = 1.0
positions = [[0.0, 0.0], [-2.0, 0.0]]
links = [["leader", "follower"]]
[[obstacles]]
centre = [8.0, 0.0]
radius = 0.5
safety_distance = 0.8
[[vehicles]]
name = "leader"
role = "leader"
model = "kinematic"
speed_max = 1.0
initial = [0.0, 0.0, 0.0]
[[vehicles]]
name = "follower"
model = "kinematic"
speed_max = 1.0
initial = [-2.0, 0.0, 0.0]
"#;

/// A follower still has its slot to reach after its leader arrives: one held away from it (an
/// obstacle on its slot at the target) is reported stalled, not left out because its team's
/// mission counts as done (regression: the summary said "stalled none" with the follower
/// 0.9 m from its slot for the rest of the run).
#[test]
fn a_follower_stuck_after_its_leader_arrived_is_reported_stalled() {
    let sc = towfleet_sim::config::load_str(FOLLOWER_STUCK, "follower-stuck").expect("valid");
    let s = towfleet_sim::run(&sc, &mut |_, _, _| {})
        .expect("runs")
        .summary;
    let arrived = s.time_to_target_s.expect("the leader arrives");
    assert!(
        s.min_safety_margin_m.expect("an obstacle") >= -5e-3,
        "{s:?}"
    );
    let report = s
        .stalled
        .iter()
        .find(|r| r.vehicle == "follower")
        .unwrap_or_else(|| panic!("the follower is not reported: {:?}", s.stalled));
    assert!(report.time_s > arrived, "{report:?} before {arrived}");
    assert!(report.recovered_s.is_none(), "{report:?}");
    assert!(s.final_formation_error_m > 0.5, "{s:?}");
}

/// Without the per-vehicle tracks (`set_track_metrics(false)`) the run is the same to the bit
/// (trajectory, clearances, every other summary field), and its summary says the tracks were
/// not measured instead of reporting no stall and zero paths.
#[test]
fn skipping_the_tracks_changes_nothing_else_and_says_so() {
    let sc = towfleet_sim::config::load_str(FOLLOWER_STUCK, "follower-stuck").expect("valid");
    let run = |tracks: bool| {
        let mut sim = Simulation::new(&sc).unwrap();
        sim.set_track_metrics(tracks);
        while !sim.finished() {
            sim.step().unwrap();
        }
        let closest = sim.closest();
        (closest, sim.finish(0.0))
    };
    let (c_on, on) = run(true);
    let (c_off, off) = run(false);
    assert_eq!(format!("{c_on:?}"), format!("{c_off:?}"));
    assert_eq!(on.recording, off.recording);
    assert_eq!(on.scene, off.scene);
    // Measured with the tracks: the follower's stall, the paths, the follower-leader range.
    assert!(!on.summary.tracks_skipped);
    assert!(!on.summary.stalled.is_empty());
    assert!(on.summary.path_length_m.iter().all(|p| *p > 1.0));
    assert!(on.summary.max_comm_range_m.is_some());
    // Not measured without them, and said so.
    let s = &off.summary;
    assert!(s.tracks_skipped);
    assert!(s.stalled.is_empty() && s.max_comm_range_m.is_none());
    assert!(s.path_length_m.iter().all(|p| p.is_nan()));
    assert!(s.vehicles.iter().all(|v| v.path_length_m.is_nan()));
    let json = serde_json::to_value(s).unwrap();
    assert_eq!(json["tracks_skipped"], serde_json::Value::Bool(true));
    assert!(json["path_length_m"][0].is_null());
    assert!(
        serde_json::to_value(&on.summary)
            .unwrap()
            .get("tracks_skipped")
            .is_none(),
        "absent when measured"
    );
    // Everything else is the same, field by field.
    let same = towfleet_sim::Summary {
        stalled: on.summary.stalled.clone(),
        max_comm_range_m: on.summary.max_comm_range_m,
        path_length_m: on.summary.path_length_m.clone(),
        vehicles: on.summary.vehicles.clone(),
        tracks_skipped: false,
        ..s.clone()
    };
    assert_eq!(same, on.summary);
}
