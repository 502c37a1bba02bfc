//! `Simulation::set_target` between steps (issue 16, the stepping API of the Python package):
//! a lone kinematic vehicle sent to (3, 0) and, after a few steps, to (0, 4) reaches the new
//! target, not the old one; bad indices and non-finite targets are refused; a simulation that
//! is given its own target again steps bit-identically to one that is not.

use towfleet_dynamics::nalgebra::Vector2;
use towfleet_dynamics::{KinematicParams, VehicleModel, VehicleState};
use towfleet_sim::{Role, Scenario, SimError, Simulation, VehicleSpec};

fn lone() -> Scenario {
    let model = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 });
    let mut a = VehicleSpec::new(
        "a",
        Role::Leader,
        model,
        VehicleState::at_rest(0.0, 0.0, 0.0),
    );
    a.target = Some(Vector2::new(3.0, 0.0));
    let mut sc = Scenario::new("one", vec![a]);
    sc.numerics.duration = 20.0;
    sc.mission.stop_at_target = false;
    sc
}

#[test]
fn a_new_target_is_where_the_vehicle_goes() -> Result<(), SimError> {
    let mut sim = Simulation::new(&lone())?;
    sim.step_n(20)?;
    let target = Vector2::new(0.0, 4.0);
    sim.set_target(0, target)?;
    assert_eq!(sim.mission().target(0), Some(target));
    assert_eq!(sim.mission().arrival(0), None);
    while !sim.finished() {
        sim.step()?;
    }
    let p = sim.vehicles()[0].position();
    assert!((p - target).norm() < 0.2, "ended at {p}, not at {target}");
    assert!(sim.mission().arrival(0).is_some());
    Ok(())
}

#[test]
fn the_same_target_again_changes_nothing() -> Result<(), SimError> {
    let mut a = Simulation::new(&lone())?;
    let mut b = Simulation::new(&lone())?;
    a.step_n(10)?;
    b.step_n(10)?;
    b.set_target(0, Vector2::new(3.0, 0.0))?;
    a.step_n(50)?;
    b.step_n(50)?;
    assert_eq!(a.vehicles()[0].state, b.vehicles()[0].state);
    Ok(())
}

#[test]
fn bad_targets_are_refused() -> Result<(), SimError> {
    let mut sim = Simulation::new(&lone())?;
    let e = sim.set_target(1, Vector2::new(1.0, 1.0));
    assert!(matches!(e, Err(SimError::InvalidValue { .. })), "{e:?}");
    let e = sim.set_target(0, Vector2::new(f64::NAN, 1.0));
    assert!(matches!(e, Err(SimError::InvalidValue { .. })), "{e:?}");
    assert_eq!(sim.mission().target(0), Some(Vector2::new(3.0, 0.0)));
    Ok(())
}
