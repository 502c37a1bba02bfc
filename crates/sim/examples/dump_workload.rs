//! Dumps a benchmark workload's scene as one JSON object, and optionally the state after K
//! steps: the reference the numpy baseline (xtask/baselines/large_numpy.py) is checked against
//! (xtask/baselines/test_large_numpy.py).
//!
//! ```text
//! cargo run --release -p towfleet-sim --example dump_workload -- large [--vehicles N] [--steps K]
//! ```
//!
//! Every f64 is written in its shortest round-trip form (serde_json with `float_roundtrip`), so
//! Python's `json` reads back the same bits. The scene: `starts` (m), `slots` (the formation's
//! X^f, m), `links` (tail, head; graph order), `obstacles` (centre x, y, radius, safety distance,
//! m), `leader`, `target` (m), `dt` (s), `steps`. With `--steps K` (K ≥ 1) the simulation is run
//! K steps on one thread and `final` holds `positions` (m), `velocities` (m/s over ground),
//! `steps` and the `mix` of those steps.

use std::process::ExitCode;

use serde_json::{Value, json};
use towfleet_sim::{Simulation, bench, record::Role};

fn main() -> ExitCode {
    match run() {
        Ok(v) => {
            println!("{v}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("dump_workload: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<Value, String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args
        .first()
        .ok_or("usage: dump_workload NAME [--vehicles N] [--steps K]")?;
    let flag = |f: &str| -> Result<Option<usize>, String> {
        match args.iter().position(|a| a == f) {
            None => Ok(None),
            Some(i) => args
                .get(i + 1)
                .and_then(|v| v.parse().ok())
                .map(Some)
                .ok_or_else(|| format!("{f} needs a non-negative integer")),
        }
    };
    let vehicles = flag("--vehicles")?;
    let steps = flag("--steps")?.unwrap_or(0);
    let sc = bench::workload(name, vehicles).map_err(|e| e.to_string())?;
    let xy = |p: &towfleet_sim::nalgebra::Vector2<f64>| json!([p.x, p.y]);
    let formation = sc.formation.as_ref();
    let mut out = json!({
        "workload": name,
        "vehicles": sc.vehicles.len(),
        "leader": sc.vehicles.iter().position(|v| v.role == Role::Leader),
        "starts": sc.vehicles.iter().map(|v| json!([v.initial.eta.x, v.initial.eta.y])).collect::<Vec<_>>(),
        "slots": formation.map_or(Vec::new(), |f| f.positions.iter().map(xy).collect()),
        "links": formation.map_or(Vec::new(), |f| f.graph.links().map(|(t, h)| json!([t, h])).collect()),
        "obstacles": sc.obstacles.iter().map(|o| json!([o.centre.x, o.centre.y, o.radius, o.safety_distance])).collect::<Vec<_>>(),
        "target": sc.mission.target.map(|t| json!([t.x, t.y])),
        "dt": sc.numerics.dt,
        "steps": (sc.numerics.duration / sc.numerics.dt).round() as u64,
    });
    if steps > 0 {
        let mut sim = Simulation::with_exact_threads(&sc, 1).map_err(|e| e.to_string())?;
        sim.set_mix_tracking(true);
        sim.step_n(steps as u64).map_err(|e| e.to_string())?;
        let positions: Vec<Value> = sim.vehicles().iter().map(|v| xy(&v.position())).collect();
        let velocities: Vec<Value> = sim
            .vehicles()
            .iter()
            .map(|v| xy(&v.ground_velocity()))
            .collect();
        out["final"] = json!({
            "steps": sim.steps(),
            "positions": positions,
            "velocities": velocities,
            "mix": serde_json::to_value(sim.mix()).map_err(|e| e.to_string())?,
        });
    }
    Ok(out)
}
