//! The lumped-mass cable against physics with known answers (issue 15): the static shape of a
//! hanging cable converges to the analytic catenary as the node count grows (second order);
//! a towed cable with a free end settles at the critical angle of the normal drag balance; a
//! heavy end body swings at the pendulum's period; the semi-implicit step stays stable at the
//! simulation's step however stiff the cable is.

use nalgebra::Vector3;
use towfleet_dynamics::{CableParams, EndBody, EndState, GRAVITY, LowerEnd, LumpedCable};

fn held(p: Vector3<f64>) -> EndState {
    EndState {
        position: p,
        velocity: Vector3::zeros(),
    }
}

/// The catenary parameter a of a cable of length L hung between two points at one height a
/// span S apart: L = 2a·sinh(S/2a), by bisection (m).
fn catenary_parameter(length: f64, span: f64) -> f64 {
    let f = |a: f64| 2.0 * a * (span / (2.0 * a)).sinh() - length;
    let (mut lo, mut hi): (f64, f64) = (1e-3, 1e6);
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        // f decreases in a: large a is a taut straight line (f → S − L < 0).
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo * hi).sqrt()
}

/// A 10 m cable hung between (±4, 0, 0) m, settled in still water: the largest distance of a
/// node from the analytic catenary's point at the same arc length (m).
fn catenary_error(segments: usize) -> f64 {
    let (length, span) = (10.0, 8.0);
    let params = CableParams {
        length,
        axial_stiffness: 1.0e8,
        mass_per_length: 1.0,
        diameter: 0.01,
        axial_damping: 1.0e4,
        ..CableParams::default()
    };
    let (a_end, b_end) = (Vector3::new(-4.0, 0.0, 0.0), Vector3::new(4.0, 0.0, 0.0));
    let mut cable =
        LumpedCable::new(params, segments, a_end, b_end, LowerEnd::Held).expect("a valid cable");
    let h = 0.02;
    for step in 0..40_000 {
        cable.step(
            h,
            held(a_end),
            held(b_end),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        let fastest = cable
            .velocities()
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        if step > 500 && fastest < 1e-9 {
            break;
        }
    }
    assert!(cable.is_finite());
    let a = catenary_parameter(length, span);
    let cosh_end = (span / (2.0 * a)).cosh();
    cable
        .nodes()
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let s = i as f64 * length / segments as f64 - 0.5 * length;
            let x = a * (s / a).asinh();
            let z = a * (cosh_end - (1.0 + (s / a).powi(2)).sqrt());
            (p - Vector3::new(x, 0.0, z)).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_hanging_cable_converges_to_the_catenary_at_second_order() {
    let e10 = catenary_error(10);
    let e50 = catenary_error(50);
    let e200 = catenary_error(200);
    println!("catenary error: 10 nodes {e10:.3e} m, 50 nodes {e50:.3e} m, 200 nodes {e200:.3e} m");
    // Second order: 5× the nodes, 25× smaller (up to the elastic stretch, ~1e-6 m here).
    assert!(e10 / e50 > 15.0, "10 → 50 nodes: {e10:e} → {e50:e}");
    assert!(e50 / e200 > 8.0, "50 → 200 nodes: {e50:e} → {e200:e}");
    assert!(e200 < 1e-3, "200 nodes: {e200:e} m");
}

#[test]
fn a_towed_cable_with_a_free_end_settles_at_the_critical_angle() {
    // The upper end held in a 1 m/s current (a tow at 1 m/s): a straight cable at angle φ to
    // the flow balances its wet weight's normal part w·cos φ against the normal drag
    // ½ρ C_n d U² sin²φ (the tangential drag only changes the tension along it).
    let params = CableParams {
        length: 50.0,
        ..CableParams::default()
    };
    let u = 1.0;
    let w = params.wet_weight_per_length();
    let ratio = 0.5 * params.water_density * params.normal_drag * params.diameter * u * u / w;
    // cos φ / sin²φ = ratio: ratio·c² + c − ratio = 0.
    let c = (-1.0 + (1.0 + 4.0 * ratio * ratio).sqrt()) / (2.0 * ratio);
    let critical = c.acos();
    let top = Vector3::zeros();
    let mut cable = LumpedCable::new(
        params,
        50,
        top,
        Vector3::new(0.0, 0.0, 50.0),
        LowerEnd::Free(EndBody::default()),
    )
    .expect("a valid cable");
    let current = Vector3::new(u, 0.0, 0.0);
    for _ in 0..30_000 {
        cable.step(0.02, held(top), held(top), current, Vector3::zeros());
    }
    assert!(cable.is_finite());
    let nodes = cable.nodes();
    // The middle half of the cable.
    for j in 12..38 {
        let d = nodes[j + 1] - nodes[j];
        let angle = d.z.atan2(d.x.hypot(d.y));
        assert!(
            (angle - critical).abs() < 0.5f64.to_radians(),
            "segment {j}: {:.2}° against the critical angle {:.2}°",
            angle.to_degrees(),
            critical.to_degrees()
        );
    }
    // The tension at the top carries the whole cable's wet weight and tangential drag.
    let t = cable.top_tension();
    let weight = w * params.length;
    assert!(t > weight * critical.sin() * 0.99, "{t} N");
}

#[test]
fn a_heavy_end_body_swings_at_the_pendulum_period() {
    // A light 5 m cable with a 100 kg body that weighs 100·g in water and no drag: a pendulum
    // of period 2π√(L/g) for small swings.
    let length: f64 = 5.0;
    let params = CableParams {
        length,
        axial_stiffness: 1.0e9,
        mass_per_length: 1e-3,
        diameter: 1e-3,
        normal_drag: 0.0,
        tangential_drag: 0.0,
        added_mass: 0.0,
        ..CableParams::default()
    };
    let body = EndBody {
        mass: 100.0,
        wet_weight: 100.0 * GRAVITY,
        drag_area: 0.0,
    };
    let top = Vector3::zeros();
    // Start 0.05 rad from the vertical, at rest.
    let theta: f64 = 0.05;
    let start = Vector3::new(length * theta.sin(), 0.0, length * theta.cos());
    let mut cable =
        LumpedCable::new(params, 1, top, start, LowerEnd::Free(body)).expect("a valid cable");
    let h = 1e-3;
    let mut crossings = Vec::new();
    let mut prev = cable.nodes()[1].x;
    for k in 1..20_000 {
        cable.step(h, held(top), held(top), Vector3::zeros(), Vector3::zeros());
        let x = cable.nodes()[1].x;
        if prev > 0.0 && x <= 0.0 {
            // Linear interpolation of the downward crossing time.
            crossings.push((k as f64 - x / (x - prev)) * h);
        }
        prev = x;
    }
    assert!(crossings.len() >= 3, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let expected = 2.0 * std::f64::consts::PI * (length / GRAVITY).sqrt();
    assert!(
        (period / expected - 1.0).abs() < 2e-3,
        "period {period} s against {expected} s"
    );
}

#[test]
fn the_step_is_stable_at_the_simulation_step_for_a_stiff_cable() {
    // A steel cable (EA = 2e7 N) in 1 m segments: explicit integration would need h < 1e-4 s.
    // At h = 0.02 s, jerked sideways by its upper end, it stays finite and its energy bounded.
    let params = CableParams {
        length: 40.0,
        ..CableParams::default()
    };
    let mut cable = LumpedCable::new(
        params,
        40,
        Vector3::zeros(),
        Vector3::new(0.0, 0.0, 40.0),
        LowerEnd::Free(EndBody {
            mass: 200.0,
            wet_weight: 1500.0,
            drag_area: 0.5,
        }),
    )
    .expect("a valid cable");
    let h = 0.02;
    let mut fastest = 0.0f64;
    let mut passes = 0;
    for k in 0..5_000 {
        // The upper end where it is at the end of the step.
        let t = (k + 1) as f64 * h;
        // The ship tows at 1.5 m/s and swerves by ±5 m every 20 s.
        let y = 5.0 * (t * std::f64::consts::TAU / 20.0).sin();
        let vy = 5.0 * std::f64::consts::TAU / 20.0 * (t * std::f64::consts::TAU / 20.0).cos();
        let top = EndState {
            position: Vector3::new(1.5 * t, y, 0.0),
            velocity: Vector3::new(1.5, vy, 0.0),
        };
        passes += cable.step(h, top, top, Vector3::zeros(), Vector3::zeros());
        fastest = cable
            .velocities()
            .iter()
            .map(|v| v.norm())
            .fold(fastest, f64::max);
    }
    assert!(cable.is_finite());
    assert!(fastest < 10.0, "a node reached {fastest} m/s");
    // Segments engaging within a step cost extra passes at the start, hardly any under way.
    let mean = passes as f64 / 5_000.0;
    assert!(mean < 1.2, "{mean} active-set passes per step");
    // The depressor trails behind and below the ship.
    let end = cable.nodes()[40];
    assert!(end.z > 10.0 && end.x < 1.5 * 5_000.0 * h, "{end}");
}

/// The flexible jumper of Lowe and Langley (OMAE 2006), as MoorDyn's test suite sets it up
/// (tests/Mooring/lowe_and_langley_2006/line.txt: 170 m in 68 segments, d = 0.396 m,
/// 165 kg/m, EA = 500 MN, C_n = 1.0, C_t = 0, C_a = 1.0, internal damping ratio 0.5, water
/// 1000 kg/m³, g = 9.807 m/s²; bending stiffness, which this model leaves out, 120.8 kN·m²),
/// hung from (0, 0, 5) m to (−100, 0, 55) m (z down) and settled.
fn lowe_langley_jumper() -> (LumpedCable, Vector3<f64>, Vector3<f64>) {
    let (length, segments, mu, ea) = (170.0, 68, 165.0, 500.0e6);
    let l = length / segments as f64;
    let params = CableParams {
        length,
        axial_stiffness: ea,
        mass_per_length: mu,
        diameter: 0.396,
        normal_drag: 1.0,
        tangential_drag: 0.0,
        added_mass: 1.0,
        // MoorDyn's damping ratio ζ: c = ζ·l·√(EA·μ).
        axial_damping: 0.5 * l * (ea * mu).sqrt(),
        water_density: 1000.0,
        gravity: 9.807,
    };
    let top = Vector3::new(0.0, 0.0, 5.0);
    let bottom = Vector3::new(-100.0, 0.0, 55.0);
    let mut cable =
        LumpedCable::new(params, segments, top, bottom, LowerEnd::Held).expect("a valid cable");
    // Start from the chord sagged by a parabola of 60 m, and relax with large steps (the
    // implicit step damps what it cannot resolve).
    let mut nodes = cable.nodes().to_vec();
    for (i, p) in nodes.iter_mut().enumerate() {
        let s = i as f64 / segments as f64;
        p.z += 240.0 * s * (1.0 - s);
    }
    assert!(cable.set_state(&nodes, &vec![Vector3::zeros(); segments + 1]));
    for _ in 0..20_000 {
        cable.step(
            0.1,
            held(top),
            held(bottom),
            Vector3::zeros(),
            Vector3::zeros(),
        );
    }
    (cable, top, bottom)
}

#[test]
fn the_lowe_and_langley_jumper_hangs_with_the_published_end_forces() {
    // MoorDyn's reference (its test "Stationary", tolerance 0.2 kN): top (11.40, 0, 45.71) kN,
    // bottom (−11.40, 0, 24.04) kN, z up; the forces on the ends here are their negatives,
    // with z down.
    let (cable, _, _) = lowe_langley_jumper();
    let top = cable.top_force() / 1e3;
    let bottom = cable.bottom_force() / 1e3;
    println!("jumper: top force {top:.3?} kN, bottom force {bottom:.3?} kN");
    let close = |a: f64, b: f64| (a - b).abs() < 0.2;
    assert!(
        close(top.x, -11.40) && close(top.y, 0.0) && close(top.z, 45.71),
        "{top}"
    );
    assert!(
        close(bottom.x, 11.40) && close(bottom.y, 0.0) && close(bottom.z, 24.04),
        "{bottom}"
    );
}

#[test]
fn the_lowe_and_langley_jumper_follows_the_published_tension_when_its_top_moves() {
    // Case 1: the top end moves along x, x = f(t)·A·sin(2πt/T), A = 10 m, T = 27 s, f a
    // smoothstep ramp over the first period; the top tension against the digitised published
    // curve over the next 80 s (MoorDyn's own test allows 1 kN).
    let reference: Vec<(f64, f64)> = include_str!("data/lowe_langley_2006_case1.csv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut it = l
                .split(',')
                .map(|x| x.trim().parse::<f64>().expect("a number"));
            (it.next().expect("t"), it.next().expect("tension"))
        })
        .collect();
    assert!(reference.len() > 700);
    let (mut cable, _, bottom) = lowe_langley_jumper();
    let (a, period, h) = (10.0, 27.0, 0.005);
    let steps = ((80.0 + period) / h) as usize;
    let mut worst: f64 = 0.0;
    let mut sum2 = 0.0;
    let mut k = 0;
    for step in 1..=steps {
        let t = step as f64 * h;
        let ramp = (t / period).min(1.0);
        let f = ramp * ramp * ramp * (6.0 * ramp * ramp - 15.0 * ramp + 10.0);
        let x = f * a * (std::f64::consts::TAU / period * t).sin();
        let top = EndState {
            position: Vector3::new(x, 0.0, 5.0),
            velocity: Vector3::new((x - cable.nodes()[0].x) / h, 0.0, 0.0),
        };
        cable.step(h, top, held(bottom), Vector3::zeros(), Vector3::zeros());
        // Compare at the reference's times (0.1 s apart; the step is 0.005 s).
        let since = t - period;
        if k < reference.len() && since >= reference[k].0 - 1e-9 {
            let tension = cable.top_force().norm() / 1e3;
            let err = tension - reference[k].1;
            worst = worst.max(err.abs());
            sum2 += err * err;
            k += 1;
        }
    }
    assert_eq!(k, reference.len());
    let rms = (sum2 / k as f64).sqrt();
    println!("Lowe & Langley Case 1: largest difference {worst:.3} kN, rms {rms:.3} kN");
    assert!(worst < 1.0, "largest difference {worst} kN");
    assert!(rms < 0.4, "rms difference {rms} kN");
}

/// `restore_from` undoes steps exactly (what `Tow`'s sub-stepping relies on: a step taken
/// again is the same step), and `last_turn` reports how far the engaged segments turned.
#[test]
fn a_restored_cable_steps_again_bit_for_bit_and_reports_its_turn() {
    // A 20 m steel cable in 20 segments hung from the origin to a held end `depth` m below.
    let hung = |depth: f64| {
        LumpedCable::new(
            CableParams {
                length: 20.0,
                ..CableParams::default()
            },
            20,
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, depth),
            LowerEnd::Held,
        )
        .expect("a valid cable")
    };
    let mut cable = hung(20.5);
    assert_eq!(cable.last_turn(), 0.0, "before the first step");
    let saved = cable.clone();
    // The lower end swung 1 m sideways in one 0.02 s step: a taut cable, every segment turns.
    let top = held(Vector3::zeros());
    let bottom = EndState {
        position: Vector3::new(1.0, 0.0, 20.5),
        velocity: Vector3::new(50.0, 0.0, 0.0),
    };
    cable.step(0.02, top, bottom, Vector3::zeros(), Vector3::zeros());
    let (nodes, turn) = (cable.nodes().to_vec(), cable.last_turn());
    // The lowest segment turns by about atan(1 / 1.025) at most; the chain spreads it.
    assert!(turn > 0.01 && turn < 0.8, "{turn} rad");
    cable.step(0.02, top, bottom, Vector3::zeros(), Vector3::zeros());
    cable.restore_from(&saved);
    assert_eq!(cable.nodes(), saved.nodes());
    cable.step(0.02, top, bottom, Vector3::zeros(), Vector3::zeros());
    assert_eq!(cable.nodes(), &nodes[..]);
    assert_eq!(cable.last_turn(), turn);
    // A slack cable's segments carry nothing: their folding is not a turn of the step.
    let mut slack = hung(10.0);
    let end = held(Vector3::new(0.0, 0.0, 10.0));
    slack.step(0.02, top, end, Vector3::zeros(), Vector3::zeros());
    assert_eq!(slack.last_turn(), 0.0);
}
