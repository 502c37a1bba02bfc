//! Temporary probe.
use towfleet_dynamics::*;
#[test]
fn probe() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper/case3.toml")).unwrap();
    let mut sc = towfleet_sim::config::load_str(&text, "case3.toml").unwrap();
    let mode = std::env::var("PROBE").unwrap_or_default();
    for v in sc.vehicles.iter_mut() {
        if mode == "kin" { v.model = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 }); }
        if let VehicleModel::Marine { guidance, .. } = &mut v.model {
            if let Ok(x) = std::env::var("HG") { guidance.heading_gain = x.parse().unwrap(); }
            if let Ok(x) = std::env::var("SL") { guidance.heading_slowdown = x.parse().unwrap(); }
            if let Ok(x) = std::env::var("SG") { guidance.surge_gain = x.parse().unwrap(); }
            if let Ok(x) = std::env::var("RB") { guidance.reverse_below = x.parse().unwrap(); }
        }
    }
    if let Ok(x) = std::env::var("BAND") { sc.avoidance.barrier.activation_band = x.parse().unwrap(); }
    if let Ok(x) = std::env::var("G") { sc.avoidance.barrier.gain = x.parse().unwrap(); }
    if let Ok(x) = std::env::var("K") { sc.formation.as_mut().unwrap().gain = x.parse().unwrap(); }
    let out = towfleet_sim::run(&sc, &mut |_, _, _| {}).unwrap();
    let s = &out.summary;
    println!("formed {:?} at {:?} target {:?} margin {:?} sep {:?} stalled {:?} err_after {:?} reformed {:?} comm {:?}", s.formation_time_s, s.leader_position_when_formed_m, s.time_to_target_s, s.min_safety_margin_m, s.min_vehicle_separation_m, s.stalled, s.max_formation_error_after_formed_m, s.reformed_times_s, s.max_comm_range_m);
    let r = &out.recording;
    for k in (0..r.len()).step_by(300) { let s = r.at(k); println!("t={:.1} {:?}", r.times[k], s.iter().map(|s| (format!("{:.2}", s.x), format!("{:.2}", s.y))).collect::<Vec<_>>()); }
}
#[test]
fn probe_margin() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper/case3.toml")).unwrap();
    let mut sc = towfleet_sim::config::load_str(&text, "case3.toml").unwrap();
    if let Ok(x) = std::env::var("G") { sc.avoidance.barrier.gain = x.parse().unwrap(); }
    if let Ok(x) = std::env::var("K") { sc.formation.as_mut().unwrap().gain = x.parse().unwrap(); }
    if let Ok(x) = std::env::var("BAND") { sc.avoidance.barrier.activation_band = x.parse().unwrap(); }
    let out = towfleet_sim::run(&sc, &mut |_, _, _| {}).unwrap();
    let r = &out.recording;
    for i in 0..3 { let mut best = (f64::INFINITY, 0.0, 0usize, 0.0,0.0, 0.0);
      for k in 0..r.len() { let s = r.at(k)[i]; for (j,o) in sc.obstacles.iter().enumerate() { let m = ((s.x-o.centre.x).powi(2)+(s.y-o.centre.y).powi(2)).sqrt() - o.safety_distance; if m < best.0 { best = (m, r.times[k], j, s.x, s.y, s.psi); } } }
      println!("vehicle {i}: min margin {:.3} at t={:.2} obstacle {} pos ({:.2},{:.2}) psi {:.2}", best.0, best.1, best.2, best.3, best.4, best.5);
      let k0 = r.times.iter().position(|&t| t >= best.1 - 1.5).unwrap();
      for k in (k0..(k0+300).min(r.len())).step_by(25) { let s = r.at(k)[i]; println!("   t={:.2} ({:.2},{:.2}) psi={:.2} u={:.2} v={:.2} r={:.2}", r.times[k], s.x, s.y, s.psi, s.u, s.v, s.r); }
    }
}
