//! Kinematic agents in an ocean current: the simulation commands v_d − V_c through the water,
//! so the formation still forms, passes the obstacles and reaches the target (regression: with
//! the command taken as a water velocity, a 0.11 m/s current held every slot error above the
//! 0.05 m formed threshold and the mission never started).

use towfleet_sim::{config, run};

#[test]
fn kinematic_case3_in_a_constant_current() {
    let base = std::fs::read_to_string(format!(
        "{}/../../configs/paper/case3.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("case3 config");
    let text = format!("{base}\n[current]\nkind = \"constant\"\nvelocity = [0.1, 0.05]\n");
    let sc = config::load_str(&text, "case3 + current").expect("valid");
    let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
    assert!(s.formation_time_s.is_some(), "never formed");
    assert!(s.reached_target, "target not reached");
    assert!(s.min_safety_margin_m.expect("obstacles") >= 0.0);
    assert!(s.stalled.is_empty(), "stalled: {:?}", s.stalled);
}
