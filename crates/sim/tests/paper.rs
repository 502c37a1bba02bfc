//! The paper's three simulations (Section 4) run end to end from `configs/paper/`, with the
//! outcomes docs/paper-reproduction.md reports asserted, plus determinism.

use towfleet_sim::{RunOutput, Scenario, config, run};

fn load(name: &str) -> Scenario {
    let path = format!(
        "{}/../../configs/paper/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    config::load_file(std::path::Path::new(&path)).expect("paper config loads")
}

fn go(name: &str) -> RunOutput {
    run(&load(name), &mut |_, _, _| {}).expect("paper case runs")
}

/// Distance between vehicles a and b at recorded time index k.
fn distance(out: &RunOutput, k: usize, a: usize, b: usize) -> f64 {
    let s = out.recording.at(k);
    ((s[a].x - s[b].x).powi(2) + (s[a].y - s[b].y).powi(2)).sqrt()
}

#[test]
fn case1_forms_the_triangle() {
    let out = go("case1");
    let s = &out.summary;
    // The paper: "The towfish and AUVs move to the set positions during the first 5.5 s".
    let t = s.formation_time_s.expect("formation forms");
    assert!(t < 7.0, "formed at {t} s");
    // Fig. 10: the distances settle at |X^f_i − X^f_j|: 3√2 (leader–AUV) and 6 (AUV–AUV).
    let last = out.recording.len() - 1;
    assert!((distance(&out, last, 0, 1) - 18f64.sqrt()).abs() < 1e-3);
    assert!((distance(&out, last, 0, 2) - 18f64.sqrt()).abs() < 1e-3);
    assert!((distance(&out, last, 1, 2) - 6.0).abs() < 1e-3);
    assert!(s.final_formation_error_m < 1e-3);
    assert!(s.stalled.is_empty());
}

#[test]
fn case2_nsb_passes_head_on_and_holds_the_safety_distance() {
    let s = go("case2-nsb").summary;
    assert!(s.reached_target);
    let margin = s.min_safety_margin_m.expect("one obstacle");
    assert!(margin >= -1e-3, "safety distance violated by {}", -margin);
    assert!(s.stalled.is_empty());
}

#[test]
fn case2_methods_differ_as_reported() {
    let nsb = go("case2-nsb").summary;
    let ws = go("case2-weighted-sum").summary;
    let layered = go("case2-layered").summary;
    // The motor schema only repels inside the safety distance: it cuts into it.
    assert!(ws.min_safety_margin_m.expect("obstacle") < -1.0);
    // Layered (wall following) keeps out but takes the longest path.
    assert!(layered.min_safety_margin_m.expect("obstacle") >= -1e-3);
    assert!(layered.path_length_m[0] > nsb.path_length_m[0]);
    for s in [&nsb, &ws, &layered] {
        assert!(s.reached_target, "{} did not reach the target", s.method);
    }
}

fn check_case3(out: &RunOutput) {
    let s = &out.summary;
    // Formed before moving, with the leader at its X^f slot x = 4 m (Fig. 13c).
    let formed = s.formation_time_s.expect("formation forms");
    let leader = s.leader_position_when_formed_m.expect("leader recorded");
    assert!(
        (leader[0] - 4.0).abs() < 0.05 && leader[1].abs() < 0.05,
        "leader at {leader:?}"
    );
    // Both obstacles passed with the 0.5 m safety distance held by every vehicle.
    let margin = s.min_safety_margin_m.expect("obstacles");
    assert!(margin >= 0.0, "safety distance violated by {}", -margin);
    // Target reached, formation formed again.
    let t = s.time_to_target_s.expect("target reached");
    assert!(t > formed);
    assert!(!s.reformed_times_s.is_empty(), "formation not formed again");
    assert!(s.final_formation_error_m < 0.05);
    let last = out.recording.at(out.recording.len() - 1);
    assert!(((last[0].x - 15.0).powi(2) + last[0].y.powi(2)).sqrt() < 0.2);
    // No vehicle left stalled (a follower held back while the formation passes the obstacles
    // may be reported for a while, with the time it went on).
    assert!(
        s.stalled.iter().all(|r| r.recovered_s.is_some()),
        "stalled: {:?}",
        s.stalled
    );
}

#[test]
fn case3_kinematic_reproduces_the_paper() {
    let out = go("case3");
    check_case3(&out);
    // Fig. 13f: formed again between the obstacles and the target, i.e. before the leader
    // arrives, thanks to the followers' speed headroom (mission.follower_headroom, default 0.25:
    // the towfish travels at 0.8 m/s).
    let s = &out.summary;
    let arrived = s.time_to_target_s.expect("target reached");
    assert!(
        s.reformed_times_s.iter().any(|&t| t < arrived),
        "formed again at {:?}, target at {arrived} s",
        s.reformed_times_s
    );
    // And without the headroom it does not: the followers cannot catch up with a leader at
    // their own top speed (the reading the headroom corrects).
    let text = std::fs::read_to_string(format!(
        "{}/../../configs/paper/case3.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("config")
    .replace("[mission]", "[mission]\nfollower_headroom = 0.0");
    let sc = towfleet_sim::config::load_str(&text, "case3, no headroom").expect("valid");
    let s = towfleet_sim::run(&sc, &mut |_, _, _| {})
        .expect("runs")
        .summary;
    let arrived = s.time_to_target_s.expect("target reached");
    assert!(s.reformed_times_s.iter().all(|&t| t >= arrived));
}

#[test]
fn case3_with_dynamics_reproduces_the_paper() {
    let out = go("case3-dynamics");
    check_case3(&out);
    // Fig. 13f with dynamics (issue 12): formed again before the towfish reaches the target,
    // with a peak formation error after forming at most twice the kinematic run's.
    let s = &out.summary;
    let arrived = s.time_to_target_s.expect("target reached");
    assert!(
        s.reformed_times_s.iter().any(|&t| t < arrived),
        "formed again at {:?}, target at {arrived} s",
        s.reformed_times_s
    );
    let kinematic = go("case3")
        .summary
        .max_formation_error_after_formed_m
        .expect("kinematic run formed");
    let peak = s.max_formation_error_after_formed_m.expect("formed");
    assert!(
        peak <= 2.0 * kinematic,
        "peak error {peak} m against the kinematic {kinematic} m"
    );
    // Underactuated: the yaw rate stays within the preset's r_max = 1 rad/s.
    assert!(
        out.recording
            .samples
            .iter()
            .all(|s| s.r.abs() <= 1.0 + 1e-6)
    );
}

#[test]
fn same_scenario_bit_identical_results() {
    for name in ["case3", "case3-dynamics"] {
        let a = go(name);
        let b = go(name);
        assert_eq!(a.recording.times.len(), b.recording.times.len());
        for (x, y) in a.recording.samples.iter().zip(&b.recording.samples) {
            for (p, q) in [
                (x.x, y.x),
                (x.y, y.y),
                (x.psi, y.psi),
                (x.u, y.u),
                (x.v, y.v),
                (x.r, y.r),
            ] {
                assert_eq!(p.to_bits(), q.to_bits());
            }
        }
        let (mut sa, mut sb) = (a.summary.clone(), b.summary.clone());
        sa.wall_time_s = 0.0;
        sb.wall_time_s = 0.0;
        assert_eq!(sa, sb);
    }
}

/// `anchoring = "shape"` without a target (Case 1's triangle, its speed caps raised so that
/// no vehicle's feedback is cut): pure feedback for every vehicle, so the centroid stays where
/// the vehicles start for the whole run, after the team has formed too (regression: once
/// formed, the followers took the leader's feedback velocity as the team's feed-forward on
/// top of their own: 0.12 m of drift after forming with a loose `formed_threshold`, on top of
/// 0.62 m while forming at the paper's 1 m/s caps, which cut the feedback unevenly).
#[test]
fn a_shape_only_formation_without_a_target_keeps_its_centroid() {
    let path = format!(
        "{}/../../configs/paper/case1.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path)
        .expect("case1.toml reads")
        .replace("anchoring = \"anchored\"", "anchoring = \"shape\"")
        .replace("formed_threshold = 0.05 ", "formed_threshold = 0.5 ")
        .replace("speed_max = 1.0", "speed_max = 50.0");
    let sc = config::load_str(&text, "case1-shape.toml").expect("the variant loads");
    let out = run(&sc, &mut |_, _, _| {}).expect("it runs");
    assert!(out.summary.formation_time_s.is_some(), "it forms");
    let centroid = |k: usize| {
        let s = out.recording.at(k);
        s.iter().fold(nalgebra::Vector2::zeros(), |c, p| {
            c + nalgebra::Vector2::new(p.x, p.y)
        }) / s.len() as f64
    };
    let start = centroid(0);
    let drift = (0..out.recording.len())
        .map(|k| (centroid(k) - start).norm())
        .fold(0.0, f64::max);
    assert!(drift < 1e-9, "the centroid moved {drift} m");
    assert!(out.summary.final_formation_error_m < 1e-3);
}
