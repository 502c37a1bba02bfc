//! `Vehicle::step_all_over_ground` (marine RK4 and kinematic steps batched across SIMD lanes) against
//! `Vehicle::step_over_ground` one vehicle at a time: the same states, controller memory,
//! cached trigonometry and ground velocities, bit for bit, over random fleets of every kind.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use std::f64::consts::PI;

use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use towfleet_dynamics::*;

/// One vehicle of a random fleet: kind (0 kinematic, else a preset), start, command, force.
#[derive(Clone, Debug)]
struct Spec {
    kind: usize,
    eta: [f64; 3],
    nu: [f64; 3],
    command: [f64; 2],
    external: [f64; 2],
    gains: GuidanceParams,
}

/// Guidance gains off the default in every way the batched guidance distinguishes: the
/// observer off, another slowdown exponent, no sideslip compensation or coupling
/// cancellation, a heading integral, reversing disabled.
fn gains() -> impl Strategy<Value = GuidanceParams> {
    (
        prop_oneof![Just(0.5), Just(0.0), 0.1..2.0f64],
        prop_oneof![3 => Just(3.0), 1 => 1.0..4.0f64],
        prop::bool::weighted(0.8),
        prop::bool::weighted(0.8),
        prop_oneof![Just(0.0), 0.0..0.5f64],
        prop_oneof![Just(0.3), Just(0.0)],
    )
        .prop_map(
            |(observer, n, sideslip, cancel, ki, reverse)| GuidanceParams {
                current_observer: observer,
                heading_slowdown: n,
                sideslip_compensation: sideslip,
                cancel_coupling: cancel,
                heading_integral_gain: ki,
                reverse_below: reverse,
                ..GuidanceParams::default()
            },
        )
}

fn spec() -> impl Strategy<Value = Spec> {
    (
        0..=Preset::ALL.len(),
        (-50.0..50.0f64, -50.0..50.0f64, -PI..PI),
        // Yaw rates up to 8 rad/s: h·r beyond rotate_small's series bounds in some lanes.
        (-2.0..2.0f64, -1.0..1.0f64, -8.0..8.0f64),
        // Commands from station keeping (below the hover speed) to beyond u_max.
        prop_oneof![
            (-2.0..2.0f64, -2.0..2.0f64),
            (-0.01..0.01f64, -0.01..0.01f64),
            Just((0.0, 0.0)),
        ],
        prop_oneof![
            Just([0.0, 0.0]),
            (-20.0..20.0f64, -20.0..20.0f64).prop_map(|(x, y)| [x, y])
        ],
        prop_oneof![3 => Just(GuidanceParams::default()), 2 => gains()],
    )
        .prop_map(|(kind, eta, nu, command, external, gains)| Spec {
            kind,
            eta: [eta.0, eta.1, eta.2],
            nu: [nu.0, nu.1, nu.2],
            command: [command.0, command.1],
            external,
            gains,
        })
}

fn build(s: &Spec) -> Vehicle {
    let model = match s.kind.checked_sub(1) {
        None => VehicleModel::Kinematic(KinematicParams { speed_max: 1.5 }),
        Some(p) => VehicleModel::Marine {
            params: MarineParams::preset(Preset::ALL[p]),
            guidance: s.gains,
        },
    };
    let state = VehicleState {
        eta: Vector3::from(s.eta),
        nu: Vector3::from(s.nu),
    };
    let mut v = Vehicle::new(model, state).unwrap();
    v.set_external_force(Vector2::from(s.external));
    v
}

/// Every bit a step can change, for comparison.
fn bits(v: &Vehicle) -> Vec<u64> {
    let (sn, cs) = v.heading_sin_cos();
    let c = v.controller().current_estimate();
    v.state
        .eta
        .iter()
        .chain(v.state.nu.iter())
        .chain(v.last_force().iter())
        .chain([sn, cs, c.x, c.y].iter())
        .map(|x| x.to_bits())
        .collect()
}

/// A kinematic command: ordinary, beyond the speed cap, below the heading threshold, zero,
/// along −x with a signed zero (atan2 at ±π), non-finite, or too large for atan2's reduction.
fn kinematic_command() -> impl Strategy<Value = [f64; 2]> {
    prop_oneof![
        6 => (-3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y)| [x, y]),
        1 => (-1e-6..1e-6f64, -1e-6..1e-6f64).prop_map(|(x, y)| [x, y]),
        1 => Just([0.0, 0.0]),
        1 => (-3.0..-0.1f64, prop::bool::ANY).prop_map(|(x, neg)| [x, if neg { -0.0 } else { 0.0 }]),
        1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(1e301), Just(-1e-301)]
            .prop_map(|x| [x, 0.5]),
    ]
}

/// One step of `batched` (all at once) and of `alone` (one by one) with the same commands:
/// every vehicle's bits and ground velocity the same, and everything else (controller memory,
/// model) by the exact `Debug` text: `==` would fail on the NaNs of a diverged vehicle, which
/// must diverge identically too.
#[allow(
    clippy::too_many_arguments,
    reason = "a test helper: the step's arguments and its index"
)]
fn one_step_compared(
    batched: &mut [Vehicle],
    alone: &mut [Vehicle],
    commands: &[Vector2<f64>],
    current: Vector2<f64>,
    dt: f64,
    integrator: Integrator,
    ground: &mut [Vector2<f64>],
    step: usize,
) -> Result<(), TestCaseError> {
    Vehicle::step_all_over_ground(batched, commands, current, dt, integrator, ground);
    for (i, v) in alone.iter_mut().enumerate() {
        let w = v.step_over_ground(commands[i], current, dt, integrator);
        prop_assert_eq!(bits(v), bits(&batched[i]), "vehicle {} at step {}", i, step);
        prop_assert_eq!(
            (w.x.to_bits(), w.y.to_bits()),
            (ground[i].x.to_bits(), ground[i].y.to_bits()),
            "ground velocity of vehicle {} at step {}",
            i,
            step
        );
    }
    prop_assert_eq!(format!("{alone:?}"), format!("{batched:?}"));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// Fleets of 0 to 11 vehicles (full and partial batches, kinematic vehicles between the
    /// marine ones), still water or a current, RK4 or Euler, 30 steps: the batched steps are
    /// the one-by-one steps bit for bit.
    #[test]
    fn batched_steps_are_the_scalar_steps_bit_for_bit(
        fleet in prop::collection::vec(spec(), 0..12),
        current in prop_oneof![Just([0.0, 0.0]), (-0.4..0.4f64, -0.4..0.4f64).prop_map(|(x, y)| [x, y])],
        dt in prop_oneof![Just(0.01), 0.001..0.1f64],
        euler in prop::bool::weighted(0.2),
    ) {
        let integrator = if euler { Integrator::Euler } else { Integrator::Rk4 };
        let current = Vector2::from(current);
        let mut batched: Vec<Vehicle> = fleet.iter().map(build).collect();
        let mut alone = batched.clone();
        let commands: Vec<Vector2<f64>> = fleet.iter().map(|s| Vector2::from(s.command)).collect();
        let mut ground = vec![Vector2::new(f64::NAN, f64::NAN); fleet.len()];
        for step in 0..30 {
            one_step_compared(&mut batched, &mut alone, &commands, current, dt, integrator, &mut ground, step)?;
        }
    }

    /// Kinematic fleets (full batches of four and a partial one, each vehicle with its own
    /// speed cap and command, headings near ±π, so that the heading's step wraps), still water or
    /// a current, 20 steps with commands that change every step: the batched kinematic steps are
    /// the one-by-one steps bit for bit.
    #[test]
    fn batched_kinematic_steps_are_the_scalar_steps_bit_for_bit(
        fleet in prop::collection::vec(
            (0.1..3.0f64, (-50.0..50.0f64, -50.0..50.0f64, prop_oneof![-PI..PI, Just(PI), 3.0..PI]),
             prop::collection::vec(kinematic_command(), 20)),
            0..11,
        ),
        current in prop_oneof![Just([0.0, 0.0]), (-0.4..0.4f64, -0.4..0.4f64).prop_map(|(x, y)| [x, y])],
        dt in prop_oneof![Just(0.05), 0.001..0.1f64],
    ) {
        let current = Vector2::from(current);
        let mut batched: Vec<Vehicle> = fleet
            .iter()
            .map(|(cap, (x, y, psi), _)| {
                let model = VehicleModel::Kinematic(KinematicParams { speed_max: *cap });
                Vehicle::new(model, VehicleState::at_rest(*x, *y, *psi)).unwrap()
            })
            .collect();
        let mut alone = batched.clone();
        let mut ground = vec![Vector2::new(f64::NAN, f64::NAN); fleet.len()];
        for step in 0..20 {
            let commands: Vec<Vector2<f64>> =
                fleet.iter().map(|(_, _, c)| Vector2::from(c[step])).collect();
            one_step_compared(&mut batched, &mut alone, &commands, current, dt, Integrator::Rk4, &mut ground, step)?;
        }
    }
}

/// A non-positive or non-finite step changes nothing and reports zero ground velocities, as
/// the one-vehicle step; short `commands` and `ground` slices neither panic nor differ from
/// zero commands.
#[test]
fn degenerate_arguments_behave_as_the_scalar_step() {
    let spec = Spec {
        kind: 1,
        eta: [1.0, 2.0, 0.3],
        nu: [0.5, 0.1, 0.2],
        command: [0.0, 0.0],
        external: [0.0, 0.0],
        gains: GuidanceParams::default(),
    };
    let start: Vec<Vehicle> = (0..6).map(|_| build(&spec)).collect();
    for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let mut fleet = start.clone();
        let mut ground = [Vector2::new(1.0, 1.0); 6];
        Vehicle::step_all_over_ground(
            &mut fleet,
            &[],
            Vector2::zeros(),
            dt,
            Integrator::Rk4,
            &mut ground,
        );
        assert_eq!(fleet, start, "dt = {dt}");
        assert!(ground.iter().all(|w| *w == Vector2::zeros()), "dt = {dt}");
    }
    // Two commands for six vehicles and room for three ground velocities.
    let mut fleet = start.clone();
    let mut ground = [Vector2::zeros(); 3];
    let commands = [Vector2::zeros(); 2];
    Vehicle::step_all_over_ground(
        &mut fleet,
        &commands,
        Vector2::new(f64::NAN, 0.0),
        0.05,
        Integrator::Rk4,
        &mut ground,
    );
    let mut alone = start.clone();
    for v in &mut alone {
        v.step_over_ground(Vector2::zeros(), Vector2::zeros(), 0.05, Integrator::Rk4);
    }
    assert_eq!(fleet, alone);
    assert_eq!(BATCH_LANES, 4);
}
