//! The two-part tow (issue 15) end to end: `configs/tow/ship-turn.toml` with each secondary
//! cable model keeps the safety distance at every step, reaches the target and re-forms; the
//! towfish never goes farther from the depressor than its cable allows; the primary cable
//! carries the depressor's and its own wet weight; the run is deterministic; bad `[tow]`
//! input is a typed error naming the field.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use towfleet_sim::config::{self, ConfigError};
use towfleet_sim::{Scenario, SimError, Simulation};

/// How far a vehicle may come inside a safety distance (m).
const SAFETY_TOLERANCE_M: f64 = 5e-3;

fn text() -> String {
    let path = format!(
        "{}/../../configs/tow/ship-turn.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(path).unwrap()
}

fn load(text: &str) -> Scenario {
    config::load_str(text, "ship-turn.toml").expect("the config loads")
}

/// `[tow.secondary]` replaced by `table` (the rest of the file unchanged).
fn with_secondary(table: &str) -> String {
    let t = text();
    let start = t.find("[tow.secondary]").unwrap();
    let end = t[start..].find("\n[").map_or(t.len(), |e| start + e + 1);
    format!("{}{table}\n{}", &t[..start], &t[end..])
}

struct Outcome {
    margin: f64,
    /// Largest distance towfish–depressor over the secondary's length (3-D).
    stretch: f64,
    summary: towfleet_sim::Summary,
    tow: towfleet_sim::tow::TowRecording,
}

fn run(sc: &Scenario) -> Outcome {
    let mut sim = Simulation::new(sc).unwrap();
    let mut margin = f64::INFINITY;
    while !sim.finished() {
        sim.step().unwrap();
        for (v, spec) in sim.vehicles().iter().zip(&sc.vehicles) {
            for o in &sc.obstacles {
                margin =
                    margin.min((v.position() - o.centre).norm() - o.safety_distance - spec.radius);
            }
        }
    }
    let out = sim.finish(0.0);
    let spec = sc.tow.as_ref().unwrap();
    let length = spec.secondary.length();
    let tow = out.tow.unwrap();
    let mut stretch: f64 = 0.0;
    let fish = spec.towfish;
    for (k, d) in tow.depressor.iter().enumerate() {
        let s = out.recording.at(k)[fish];
        let p = nalgebra::Vector3::new(s.x, s.y, spec.depth);
        stretch = stretch.max((p - d).norm() / length);
    }
    Outcome {
        margin,
        stretch,
        summary: out.summary,
        tow,
    }
}

fn check_formation(what: &str, o: &Outcome) {
    let s = &o.summary;
    assert!(
        o.margin >= -SAFETY_TOLERANCE_M,
        "{what}: margin {}",
        o.margin
    );
    assert!(s.reached_target, "{what}: the towfish arrives");
    assert!(s.formation_time_s.is_some(), "{what}: formed");
    assert!(
        !s.reformed_times_s.is_empty(),
        "{what}: re-formed after the buoys"
    );
    assert!(
        s.stalled.iter().all(|st| st.recovered_s.is_some()),
        "{what}: {:?}",
        s.stalled
    );
}

#[test]
fn the_ship_turn_keeps_the_formation_safe_and_the_towfish_on_its_cable() {
    let sc = load(&text());
    assert_eq!(
        sc.stack.describe(),
        "(obstacles + separation + tether) / mission"
    );
    let o = run(&sc);
    check_formation("lumped", &o);
    // The towfish stays within the (slightly stretched) secondary cable of the depressor.
    assert!(
        o.stretch < 1.01,
        "towfish at {} of the cable's length",
        o.stretch
    );
    let tow = o.summary.tow.as_ref().unwrap();
    assert!(
        tow.tether_reached_steps > 0,
        "the tether binds in this scene"
    );
    // Statics: the primary cable at the ship carries the depressor's wet weight (3000 N) and
    // its own (30 m at (0.6 − 1025·π·0.017²/4)·g = 3.60 N/m: 108 N), give or take the drag.
    let sc_tow = sc.tow.as_ref().unwrap();
    let w = sc_tow.primary.wet_weight_per_length() * sc_tow.primary.length;
    let expected = sc_tow.depressor.wet_weight + w;
    assert!(
        (tow.ship_tension_mean_n / expected - 1.0).abs() < 0.02,
        "mean ship tension {} N against {expected} N",
        tow.ship_tension_mean_n
    );
    assert!(tow.towfish_tension_max_n > 0.0 && tow.towfish_tension_max_n < 100.0);
    // The recording: one row per record, nodes of both cables.
    assert_eq!(o.tow.times.len(), o.tow.tensions.len());
    assert_eq!(
        o.tow.nodes.len(),
        o.tow.times.len() * o.tow.nodes_per_record
    );
    assert_eq!(o.tow.nodes_per_record, 21 + 16);
    // The secondary hangs slack: its horizontal length stays well above the taut threshold.
    assert_eq!(tow.secondary_length_m, 15.0);
    assert!(
        tow.min_secondary_horizontal_m
            > 2.0 * towfleet_sim::tow::TAUT_HORIZONTAL_FRACTION * tow.secondary_length_m,
        "{}",
        tow.min_secondary_horizontal_m
    );
}

/// The towfish held 14.8 m above a depressor at about 30 m on a 15 m secondary: the cable hangs
/// taut and vertical, its tension that of a cable stretched between two held depths (1.2 kN,
/// against 19 N at 28 m), and the summary says so (`min_secondary_horizontal_m` below
/// `TAUT_HORIZONTAL_FRACTION` of its length; the CLI warns). Found black-box: unwarned.
#[test]
fn a_taut_vertical_secondary_is_reported() {
    let t = text();
    assert!(t.contains("depth = 28.0 "));
    let sc = load(&t.replace("depth = 28.0 ", "depth = 15.2 "));
    let o = run(&sc);
    let tow = o.summary.tow.as_ref().unwrap();
    assert!(
        tow.min_secondary_horizontal_m
            < towfleet_sim::tow::TAUT_HORIZONTAL_FRACTION * tow.secondary_length_m,
        "{}",
        tow.min_secondary_horizontal_m
    );
    assert!(
        tow.towfish_tension_max_n > 500.0,
        "{}",
        tow.towfish_tension_max_n
    );
}

#[test]
fn a_spring_secondary_cable_pulls_only_when_taut_and_the_formation_copes() {
    let sc = load(&with_secondary(
        "[tow.secondary]\nmodel = \"spring\"\nlength = 15.0\nstiffness = 2000.0\ndamping = 200.0\n",
    ));
    let o = run(&sc);
    check_formation("spring", &o);
    // Stiff enough that the towfish hardly stretches it: at most a few percent.
    assert!(
        o.stretch < 1.05,
        "towfish at {} of the spring's length",
        o.stretch
    );
    assert_eq!(o.summary.tow.as_ref().unwrap().secondary_model, "spring");
}

#[test]
fn an_inextensible_secondary_cable_holds_the_towfish_within_its_length() {
    let sc = load(&with_secondary(
        "[tow.secondary]\nmodel = \"inextensible\"\nlength = 15.0\ndiameter = 0.017\n",
    ));
    let o = run(&sc);
    check_formation("inextensible", &o);
    assert!(
        o.stretch <= 1.0 + 1e-9,
        "towfish at {} of the cable's length",
        o.stretch
    );
}

#[test]
fn the_tow_is_deterministic() {
    let sc = load(&text());
    let a = run(&sc);
    let b = run(&sc);
    assert_eq!(a.tow, b.tow);
    assert_eq!(a.summary.tow, b.summary.tow);
}

fn tow_error(old: &str, new: &str) -> ConfigError {
    let t = text();
    assert_eq!(t.matches(old).count(), 1, "{old}");
    match config::load_str(&t.replace(old, new), "ship-turn.toml") {
        Ok(_) => panic!("accepted {new}"),
        Err(e) => e,
    }
}

fn field_of(e: &ConfigError) -> String {
    match e {
        ConfigError::Invalid { field, .. } => field.clone(),
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn bad_tow_input_names_its_field() {
    let e = tow_error("towfish = \"towfish\"", "towfish = \"trawler\"");
    assert_eq!(field_of(&e), "tow.towfish", "{e}");
    assert!(e.to_string().contains("trawler"), "{e}");
    let e = tow_error("depth = 28.0 ", "depth = -1.0 ");
    assert_eq!(field_of(&e), "tow.depth", "{e}");
    let e = tow_error("speed = 0.35", "speed = 0.0");
    assert_eq!(field_of(&e), "tow.ship.speed", "{e}");
    let e = tow_error(
        "route = [[-20.0, 0.0], [40.0, 0.0], [40.0, 60.0]]",
        "route = [[-20.0, 0.0], [-20.0, 0.0], [40.0, 60.0]]",
    );
    assert_eq!(field_of(&e), "tow.ship.route[1]", "{e}");
    let e = tow_error("model = \"lumped\"", "model = \"spring\"");
    // A spring has no segments (the lumped fields are refused by name).
    assert!(field_of(&e).starts_with("tow.secondary."), "{e}");
    let e = tow_error("model = \"lumped\"", "model = \"rope\"");
    assert!(e.to_string().contains("lumped"), "lists the models: {e}");
    let e = tow_error("segments = 20", "segments = 0");
    assert_eq!(field_of(&e), "tow.primary.segments", "{e}");
    let e = tow_error("mass = 500.0 ", "mass = -5.0 ");
    assert_eq!(field_of(&e), "tow.depressor.mass", "{e}");
    let e = tow_error("axial_stiffness = 2.0e7", "axial_stiffness = -2.0e7");
    assert!(e.to_string().contains("axial_stiffness"), "{e}");
}

#[test]
fn a_kinematic_towfish_is_refused() {
    let t = text().replacen(
        "name = \"towfish\"\nrole = \"leader\"\nmodel = \"marine\"\npreset = \"paper_default\"",
        "name = \"towfish\"\nrole = \"leader\"\nmodel = \"kinematic\"\nspeed_max = 1.0",
        1,
    );
    assert_ne!(t, text());
    let e = config::load_str(&t, "ship-turn.toml").expect_err("a kinematic towfish");
    assert_eq!(field_of(&e), "tow.towfish", "{e}");
    assert!(e.to_string().contains("marine"), "{e}");
    // The vehicle by its name, not only its index.
    assert!(e.to_string().contains("'towfish' is kinematic"), "{e}");
}

#[test]
fn the_tether_goes_where_the_stack_puts_it() {
    // A level of its own above the obstacles: the towfish's reach first, then safety.
    let t = format!(
        "{}\n[[stack]]\nname = \"tether\"\ntasks = [{{ type = \"tether\", margin = 0.5 }}]\n\n[[stack]]\nname = \"safety\"\ntasks = [\"obstacles\", \"separation\"]\n\n[[stack]]\nname = \"mission\"\ntasks = [\"mission\"]\n",
        text()
    );
    let sc = load(&t);
    assert_eq!(
        sc.stack.describe(),
        "tether / (obstacles + separation) / mission"
    );
    let o = run(&sc);
    check_formation("tether on top", &o);
    // The margin keeps the towfish 0.5 m further inside than the default stack does.
    let spec = sc.tow.as_ref().unwrap();
    let default = run(&load(&text()));
    assert!(
        o.stretch < default.stretch,
        "{} against {}",
        o.stretch,
        default.stretch
    );
    assert!(spec.reach_fraction > 0.0);
}

/// A towfish deeper (or shallower) than the secondary cable reaches from where the depressor
/// settles is refused before the run, with a typed input error naming `tow.depth` and the
/// numbers (regression: it ran, the cable hauling the towfish at 32 m/s and the summary
/// reporting a reach ratio of 0 with the tether at its reach at every step).
#[test]
fn a_towfish_beyond_the_secondary_cables_reach_is_refused() {
    for depth in [50.0, 5.0] {
        let text = text().replace("depth = 28.0 ", &format!("depth = {depth:?} "));
        let sc = load(&text);
        let e = Simulation::new(&sc).err().expect("refused");
        assert!(
            matches!(e, SimError::TowOutOfReach { .. }) && e.is_input_error(),
            "{e:?}"
        );
        assert_eq!(e.field(), Some("tow.depth"));
        assert!(e.to_string().contains("15 m long"), "{e}");
    }
    // The shipped depth runs.
    assert!(Simulation::new(&load(&text())).is_ok());
}

/// A secondary cable cut finely is sub-stepped, and its tow agrees with the shipped 15
/// segments (regression: with 80 to 200 segments at the shipped 0.02 s step the settle turned
/// segments through up to π in a step and the cable diverged: the depressor settled above the
/// surface, or a non-finite towfish state at 0.12-0.28 s).
#[test]
fn a_finely_cut_secondary_cable_is_sub_stepped_and_agrees_with_the_coarse_one() {
    let shipped = run(&load(&text()));
    let coarse = shipped.summary.tow.as_ref().unwrap();
    let fine = with_secondary(
        "[tow.secondary]\nmodel = \"lumped\"\nlength = 15.0\nsegments = 120\naxial_stiffness = \
         1.0e6\nmass_per_length = 0.25\ndiameter = 0.017\nnormal_drag = 1.2\ntangential_drag = \
         0.008\n",
    );
    let o = run(&load(&fine));
    check_formation("120 segments", &o);
    let tow = o.summary.tow.as_ref().unwrap();
    assert!(
        tow.max_cable_substeps > 1
            && tow.max_cable_substeps <= towfleet_sim::tow::MAX_CABLE_SUBSTEPS,
        "{}",
        tow.max_cable_substeps
    );
    assert!(
        o.stretch < 1.01,
        "towfish at {} of the cable's length",
        o.stretch
    );
    // The same tow, to the discretisation: the depressor's path and the mean tensions. The
    // paths differ by what the vehicles' own paths do with a cable's slightly other pull over
    // 300 s of manoeuvring (measured against 200 segments: 0.20, 0.15, 0.12, 0.11 m for 15,
    // 40, 80, 120 segments; without sub-steps the 120-segment cable diverges in its settle).
    let depressor_gap = shipped
        .tow
        .depressor
        .iter()
        .zip(&o.tow.depressor)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(
        depressor_gap < 0.25,
        "depressor paths {depressor_gap} m apart"
    );
    for (what, a, b) in [
        ("ship", coarse.ship_tension_mean_n, tow.ship_tension_mean_n),
        (
            "towfish",
            coarse.towfish_tension_mean_n,
            tow.towfish_tension_mean_n,
        ),
    ] {
        assert!(
            (a / b - 1.0).abs() < 0.1,
            "{what} mean tension {a} N and {b} N"
        );
    }
}
