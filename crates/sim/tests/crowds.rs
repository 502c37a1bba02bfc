//! Crowds (issue 11): the antipodal rings of `configs/crowds/` (10, 40 and 100 vehicles of
//! body radius 0.5 m swapping across a ring of radius 48 m) and two formations of 5 crossing at
//! right angles. Every vehicle must arrive and no two bodies may overlap at any step; the
//! bodies are checked here from the vehicles' states after every step, independently of the
//! summary's own clearance metric (which is compared with it).

use nalgebra::Vector2;
use towfleet_sim::{RunOutput, Scenario, Simulation, config};

/// Overlap allowed between two bodies (m): the issue's tolerance of 1 mm.
const OVERLAP_TOLERANCE_M: f64 = 1e-3;

fn load(name: &str) -> Scenario {
    let path = format!(
        "{}/../../configs/crowds/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    config::load_file(std::path::Path::new(&path)).expect("crowd config loads")
}

/// Runs `sc` to its end, returning the output and the smallest body gap over all pairs and
/// all steps (m), measured from the vehicles' states.
fn run_checking_gaps(sc: &Scenario) -> (RunOutput, f64) {
    let mut sim = Simulation::new(sc).expect("valid scenario");
    let radii: Vec<f64> = sc.vehicles.iter().map(|v| v.radius).collect();
    let mut min_gap = f64::INFINITY;
    let mut positions: Vec<Vector2<f64>> = Vec::with_capacity(radii.len());
    while !sim.finished() {
        sim.step().expect("step");
        positions.clear();
        positions.extend(sim.vehicles().iter().map(|v| v.position()));
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                let gap = (positions[i] - positions[j]).norm() - radii[i] - radii[j];
                min_gap = min_gap.min(gap);
            }
        }
    }
    (sim.finish(0.0), min_gap)
}

fn ring(n: usize) {
    let sc = load(&format!("ring-{n}"));
    assert_eq!(sc.vehicles.len(), n);
    let (out, min_gap) = run_checking_gaps(&sc);
    let s = &out.summary;
    assert_eq!(s.with_target, n);
    assert_eq!(s.arrived, n, "only {} of {n} vehicles arrived", s.arrived);
    for v in &s.vehicles {
        let t = v.arrival_time_s.expect("every vehicle arrives");
        assert!(t < sc.numerics.duration, "{} arrived at {t} s", v.name);
    }
    assert!(
        min_gap >= -OVERLAP_TOLERANCE_M,
        "bodies overlapped by {:.4} m",
        -min_gap
    );
    // The summary measures the same quantity (every pair, every step, at this size).
    let reported = s.min_vehicle_gap_m.expect("gap reported");
    assert!(
        (reported - min_gap).abs() < 1e-9,
        "summary gap {reported} vs {min_gap}"
    );
    // Nobody is left stalled (a stall that resolved is reported with its recovery time).
    assert!(
        s.stalled.iter().all(|r| r.recovered_s.is_some()),
        "{:?}",
        s.stalled
    );
}

#[test]
fn ring_of_10_swaps_without_overlap() {
    ring(10);
}

#[test]
fn ring_of_40_swaps_without_overlap() {
    ring(40);
}

#[test]
fn ring_of_100_swaps_without_overlap() {
    ring(100);
}

#[test]
fn two_formations_cross_at_right_angles() {
    let sc = load("crossing");
    let (out, min_gap) = run_checking_gaps(&sc);
    let s = &out.summary;
    assert_eq!(s.teams.len(), 2);
    for t in &s.teams {
        assert!(
            t.time_to_target_s.is_some(),
            "team of {:?} did not arrive",
            t.leader
        );
    }
    assert!(min_gap >= -OVERLAP_TOLERANCE_M, "overlap {:.4} m", -min_gap);
    // Both wedges are whole again at the end (largest link error within 2 × the formed
    // threshold, 0.05 m by default).
    assert!(
        s.final_formation_error_m < 0.1,
        "final formation error {} m",
        s.final_formation_error_m
    );
    assert!(s.stalled.iter().all(|r| r.recovered_s.is_some()));
}

/// Two vehicles exactly head-on, in perfect symmetry: the blocked turn takes both to the same
/// side (each keeps the other on its left), so they pass instead of stopping nose to nose.
#[test]
fn head_on_pair_passes_deterministically() {
    let text = r#"
name = "head-on"
[simulation]
dt = 0.05
duration = 60.0
[avoidance]
separation = 0.5
[[vehicles]]
name = "west"
model = "kinematic"
radius = 0.5
initial = [-10.0, 0.0, 0.0]
target = [10.0, 0.0]
[[vehicles]]
name = "east"
model = "kinematic"
radius = 0.5
initial = [10.0, 0.0, 3.141592653589793]
target = [-10.0, 0.0]
"#;
    let sc = config::load_str(text, "head-on.toml").expect("loads");
    let (out, min_gap) = run_checking_gaps(&sc);
    assert_eq!(out.summary.arrived, 2, "{:?}", out.summary.stalled);
    // The barriers keep separation 0.5 m between the bodies, up to the discrete step.
    assert!(min_gap > 0.45, "gap {min_gap}");
    // Same input, same passing: a second run is bit-identical.
    let (again, _) = run_checking_gaps(&sc);
    assert_eq!(out.recording, again.recording);
    // Each passed the other keeping it on its left: west went to the right (y < 0).
    let k = (0..out.recording.len())
        .min_by(|&a, &b| {
            let d = |k: usize| {
                let s = out.recording.at(k);
                (s[0].x - s[1].x).abs()
            };
            d(a).total_cmp(&d(b))
        })
        .expect("recorded");
    let s = out.recording.at(k);
    assert!(
        s[0].y < -0.1 && s[1].y > 0.1,
        "west {} east {}",
        s[0].y,
        s[1].y
    );
}

/// Without the blocked turn, a ring jams on a polygon and the stall report names every
/// vehicle: the rule is what frees it (and the report is what shows a jam).
#[test]
fn without_the_blocked_turn_the_ring_jams_and_is_reported() {
    let mut sc = load("ring-10");
    sc.avoidance.crowd_turn = 0.0;
    sc.numerics.duration = 120.0;
    let (out, min_gap) = run_checking_gaps(&sc);
    let s = &out.summary;
    assert_eq!(s.arrived, 0);
    assert!(min_gap >= -OVERLAP_TOLERANCE_M);
    let open = s.stalled.iter().filter(|r| r.recovered_s.is_none()).count();
    assert_eq!(open, 10, "{:?}", s.stalled);
}
