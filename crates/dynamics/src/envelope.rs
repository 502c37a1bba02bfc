//! The reaction envelope of a vehicle: how far it still travels along its direction of motion
//! after the commanded velocity turns away from it. A velocity-level barrier (the obstacle and
//! separation tasks) assumes the commanded velocity is the velocity; an underactuated marine
//! vehicle follows it with a lag (it must brake with a bounded surge force and turn with a
//! bounded yaw rate, and drifts in sway while it turns), so it can overshoot the boundary by up
//! to this distance. Keeping the envelope on top of every safety distance
//! ([`reaction_distance`]) turns that lag into a margin instead of a violation.
//!
//! The envelope is measured on the vehicle itself: its model, preset and guidance gains,
//! stepped with the scenario's time step and integrator (so the discrete step is part of
//! it). From straight motion at the given speed, and from turns at ±r_max, the command turns
//! to every direction from 90° to 180° away from the motion (every 15°), at a small and at the
//! full speed, and to zero; the result is the largest forward excursion over all of them.

use nalgebra::{Vector2, Vector3};

use crate::guidance::GuidanceParams;
use crate::integrate::Integrator;
use crate::model::{MarineParams, Preset, VehicleState};
use crate::vehicle::{Vehicle, VehicleModel};

/// Speeds at which a [`ReactionEnvelope`] is sampled: k/8 of u_max, k = 1..8.
pub const ENVELOPE_SAMPLES: usize = 8;

/// Time step (s) and integrator the envelopes are measured with (default 0.01 s, RK4); a
/// scenario's own step adds one step of travel at full speed ([`ReactionEnvelope::at`]).
pub const ENVELOPE_DT: f64 = 0.01;

/// A vehicle's reaction distance as a function of its speed: [`reaction_distance`] sampled at
/// k/8 of u_max (k = 1..8) with [`ENVELOPE_DT`], made non-decreasing (each sample is the
/// largest of itself and those below it), so that [`at`](Self::at) is an upper bound at every
/// sampled speed and monotone between them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReactionEnvelope {
    /// u_max (m/s); 0 for a vehicle with no lag (kinematic).
    pub u_max: f64,
    /// Reaction distance (m) at (k + 1)/8 of u_max.
    pub samples: [f64; ENVELOPE_SAMPLES],
    /// The largest yaw rate r_max the guidance requests (rad/s; 0 without a lag): how fast the
    /// vehicle can turn to face a current ([`hold_time`](Self::hold_time)).
    pub turn_rate: f64,
    /// The surge acceleration of its saturated force, τ_u,max / m₁₁ (m/s²; 0 without a lag).
    pub surge_accel: f64,
}

impl ReactionEnvelope {
    /// No lag: 0 at every speed (a kinematic vehicle).
    pub const NONE: ReactionEnvelope = ReactionEnvelope {
        u_max: 0.0,
        samples: [0.0; ENVELOPE_SAMPLES],
        turn_rate: 0.0,
        surge_accel: 0.0,
    };

    /// The envelope of `model`: for the built-in presets with the default guidance, the table
    /// [`PRESET_ENVELOPES`] (checked against a fresh measurement by this module's tests);
    /// otherwise measured (about 10 ms).
    pub fn of(model: &VehicleModel) -> ReactionEnvelope {
        let VehicleModel::Marine { params, guidance } = model else {
            return Self::NONE;
        };
        if *guidance == GuidanceParams::default()
            && let Some(k) = Preset::ALL
                .iter()
                .position(|p| MarineParams::preset(*p) == *params)
        {
            return ReactionEnvelope {
                samples: PRESET_ENVELOPES[k],
                ..Self::limits_of(params)
            };
        }
        Self::measure(model)
    }

    /// Measures the envelope of `model` ([`reaction_distance`] at the eight speeds).
    pub fn measure(model: &VehicleModel) -> ReactionEnvelope {
        let VehicleModel::Marine { params, .. } = model else {
            return Self::NONE;
        };
        let u_max = params.limits.u_max;
        let mut samples = [0.0; ENVELOPE_SAMPLES];
        let mut highest = 0.0f64;
        for (k, x) in samples.iter_mut().enumerate() {
            let speed = u_max * (k + 1) as f64 / ENVELOPE_SAMPLES as f64;
            highest = highest.max(reaction_distance(
                model,
                speed,
                ENVELOPE_DT,
                Integrator::Rk4,
            ));
            *x = highest;
        }
        ReactionEnvelope {
            samples,
            ..Self::limits_of(params)
        }
    }

    /// The limits' part of the envelope of a vehicle of `params`, its samples 0.
    fn limits_of(params: &MarineParams) -> ReactionEnvelope {
        let l = &params.limits;
        let accel = l.tau_u_max / params.m11;
        ReactionEnvelope {
            u_max: l.u_max,
            samples: [0.0; ENVELOPE_SAMPLES],
            turn_rate: if l.r_max.is_finite() {
                l.r_max.max(0.0)
            } else {
                0.0
            },
            surge_accel: if accel.is_finite() {
                accel.max(0.0)
            } else {
                0.0
            },
        }
    }

    /// The longest [`hold_time`](Self::hold_time) in a flow of speed at most `speed` (m/s),
    /// whatever the heading: the whole turn about, π / r_max, and `speed` / a_max (s). 0 where
    /// `hold_time` is.
    pub fn longest_hold_time(&self, speed: f64) -> f64 {
        if self.u_max <= 0.0
            || !(speed > 0.0 && speed < f64::INFINITY)
            || !(self.turn_rate > 0.0 && self.surge_accel > 0.0)
        {
            return 0.0;
        }
        core::f64::consts::PI / self.turn_rate + speed / self.surge_accel
    }

    /// How long a vehicle heading `psi` (rad) may be carried by a current `current` (m/s)
    /// before it holds its ground against it (s): it has to turn to face the current,
    /// |wrap(ψ − ∠(−V_c))| / r_max, and then make |V_c| through the water, |V_c| / a_max
    /// (a_max = [`surge_accel`](Self::surge_accel)). Braking from its own speed, which the
    /// still-water samples measure, overlaps the turn; so the drift over a reaction lasts
    /// the longer of this and [`drift_time`](Self::drift_time). A following current takes the
    /// longest: the whole turn about (π / r_max, 3.9 s for `towfish`). A heading that is not a
    /// number counts as the whole turn. 0 in still water, for [`Self::NONE`], and for limits
    /// that allow no turn or no thrust (which [`drift_time`](Self::drift_time) then bounds
    /// alone).
    pub fn hold_time(&self, psi: f64, current: Vector2<f64>) -> f64 {
        let c = current.norm();
        if self.u_max <= 0.0
            || !(c > 0.0 && c < f64::INFINITY)
            || !(self.turn_rate > 0.0 && self.surge_accel > 0.0)
        {
            return 0.0;
        }
        let upstream = (-current.y).atan2(-current.x);
        let turn = crate::wrap_angle(psi - upstream).abs();
        let turn = if turn.is_nan() {
            core::f64::consts::PI
        } else {
            turn
        };
        turn / self.turn_rate + c / self.surge_accel
    }

    /// The reaction distance (m) at `speed` (m/s) for a scenario stepped with `dt` (s): the
    /// sample at or above `speed` (the last one beyond u_max), plus the `speed·dt` a vehicle
    /// travels in the step before its command reacts. 0 for [`Self::NONE`].
    #[inline]
    pub fn at(&self, speed: f64, dt: f64) -> f64 {
        if self.u_max <= 0.0 {
            return 0.0;
        }
        // |speed|, or u_max when it is not finite (NaN fails the comparison).
        let speed = speed.abs();
        let speed = if speed < f64::INFINITY {
            speed
        } else {
            self.u_max
        };
        // The sample ⌈x⌉ (clamped to 1..=8) without `ceil`, a libm call on the x86-64
        // baseline (no SSE4.1 round): x ≥ 0 here, so below 8 a truncation (one instruction)
        // and one more when a fraction is left is the ceiling; at or above 8 it is the last.
        let x = (speed / self.u_max) * ENVELOPE_SAMPLES as f64;
        let k = if x >= ENVELOPE_SAMPLES as f64 {
            ENVELOPE_SAMPLES
        } else {
            let t = x as i32 as usize;
            if (t as f64) < x { t + 1 } else { t.max(1) }
        };
        let sample = self.samples[k - 1];
        sample + speed * dt.max(0.0)
    }

    /// The longest reaction time per unit speed (s): the largest sample over its speed. A
    /// vehicle reacting at any sampled speed travels at most this long times its speed (to
    /// the sampling); a current of speed c carries it at most c times this meanwhile. 0 for
    /// [`Self::NONE`].
    pub fn drift_time(&self) -> f64 {
        if self.u_max <= 0.0 {
            return 0.0;
        }
        self.samples
            .iter()
            .enumerate()
            .map(|(k, d)| d / (self.u_max * (k + 1) as f64 / ENVELOPE_SAMPLES as f64))
            .fold(0.0, f64::max)
    }

    /// The largest reaction distance (m): at u_max, for a scenario step `dt` (s); what
    /// [`at`](Self::at) gives at u_max, bit for bit, without its look-up.
    #[inline]
    pub fn max(&self, dt: f64) -> f64 {
        if self.u_max <= 0.0 {
            return 0.0;
        }
        self.samples[ENVELOPE_SAMPLES - 1] + self.u_max * dt.max(0.0)
    }
}

/// Relative amount (default 1e-9, i.e. a nanometre per metre) by which [`PRESET_ENVELOPES`]
/// exceed the measurement they were made from: the tables stay at or above a fresh
/// measurement whose last bits differ (another libm's `sin_cos`, a reordered sum), as a
/// margin must.
pub const PRESET_ENVELOPE_ROUNDING: f64 = 1e-9;

/// [`ReactionEnvelope::measure`] of each [`Preset`] (in [`Preset::ALL`] order) with the default
/// guidance, in metres at k/8 of its u_max: measured once and rounded up by a relative
/// [`PRESET_ENVELOPE_ROUNDING`], kept here so that a simulation of preset vehicles does not
/// repeat the measurement; the test `preset_envelopes_are_current` fails if the model or the
/// guidance changes them.
#[rustfmt::skip]
pub const PRESET_ENVELOPES: [[f64; ENVELOPE_SAMPLES]; 4] = [
    // CyberShip2
    [0.6537791720336108, 1.511502895862472, 1.8748937331136937, 1.883012334867143, 2.682721422613347, 3.5441371783359243, 4.447730762622809, 5.381553961146939],
    // SmallAuv
    [0.49295081012666137, 0.9885858275575656, 1.3718889105599728, 1.584039352724615, 1.8104905058799206, 2.049398058322106, 2.3460215988575954, 2.829085047090809],
    // Towfish
    [0.11979813679162193, 0.24299398126461766, 0.37185903863456504, 0.4934422206261484, 0.6131987260947431, 0.7333835948156466, 0.872246754741504, 1.0057666132035257],
    // PaperDefault
    [0.24395909352058637, 0.49295081012666137, 0.6627476332842397, 0.7517548206750347, 0.8514445107367702, 0.960220825138675, 1.0699396939570551, 1.2551401362282344],
];

/// Longest a single reaction is followed (s, default 120): every preset stops advancing well
/// within it; a vehicle that still advances is reported by the largest excursion so far.
pub const REACTION_HORIZON: f64 = 120.0;

/// A reaction ends when the vehicle's speed along its first direction of motion falls below
/// this fraction of the starting speed (default 1e-3, dimensionless).
pub const REACTION_CREEP: f64 = 1e-3;

/// A reaction ends when the course (direction of the velocity over ground) is within this
/// angle of the command's (default 5°, in rad).
pub const SETTLED_COURSE: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Directions of the turned command, from 90° to 180° away from the motion (default every
/// 15°, both sides).
const COMMAND_ANGLES_DEG: [f64; 7] = [90.0, 105.0, 120.0, 135.0, 150.0, 165.0, 180.0];

/// The farthest `model` travels along its direction of motion (m), starting at `speed` (m/s)
/// straight ahead or turning at ±r_max, after the commanded velocity turns 90°–180° away from
/// the motion (or to zero); stepped with `dt` (s) and `integrator`. 0 for a kinematic vehicle,
/// which follows its command within the step. Deterministic; allocates nothing.
///
/// # Example
/// ```
/// use towfleet_dynamics::*;
/// let model = VehicleModel::Marine {
///     params: MarineParams::preset(Preset::PaperDefault),
///     guidance: GuidanceParams::default(),
/// };
/// let d = reaction_distance(&model, 1.0, 0.01, Integrator::Rk4);
/// // Braking from 1 m/s with 200 N on 215 kg and 70 kg/s of drag takes at least 0.35 m.
/// assert!(d > 0.35 && d < 1.5, "{d}");
/// let kinematic = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 });
/// assert_eq!(reaction_distance(&kinematic, 1.0, 0.01, Integrator::Rk4), 0.0);
/// ```
pub fn reaction_distance(model: &VehicleModel, speed: f64, dt: f64, integrator: Integrator) -> f64 {
    let r_max = match model {
        VehicleModel::Kinematic(_) => return 0.0,
        VehicleModel::Marine { params, .. } => params.limits.r_max,
    };
    if !(speed > 0.0 && speed.is_finite() && dt > 0.0 && dt.is_finite()) {
        return 0.0;
    }
    let steps = (REACTION_HORIZON / dt).ceil().min(1e7) as usize;
    let mut worst = 0.0f64;
    for r0 in [0.0, r_max, -r_max] {
        let start = VehicleState {
            eta: Vector3::zeros(),
            nu: Vector3::new(speed, 0.0, r0),
        };
        let mut commands = [Vector2::zeros(); 1 + 2 * 2 * COMMAND_ANGLES_DEG.len()];
        let mut k = 1;
        for a in COMMAND_ANGLES_DEG {
            for side in [1.0, -1.0] {
                let (s, c) = (side * a.to_radians()).sin_cos();
                for magnitude in [0.05 * speed, speed] {
                    commands[k] = Vector2::new(c, s) * magnitude;
                    k += 1;
                }
            }
        }
        for command in commands {
            let Ok(mut v) = Vehicle::new(*model, start) else {
                return f64::INFINITY;
            };
            // The motion at the start is along +x (the vehicle has not yet turned): the
            // excursion is the largest x reached.
            let mut reached = 0.0f64;
            for _ in 0..steps {
                v.step(command, Vector2::zeros(), dt, integrator);
                let x = v.state.eta.x;
                if !x.is_finite() {
                    return f64::INFINITY;
                }
                reached = reached.max(x);
                // Done once it no longer advances (the command points away from +x, so the
                // guidance only turns it further away; REACTION_CREEP of the speed is left), or
                // once its course has settled on the command's direction: what it still gains
                // then is the steady tracking error of a straight course, not the reaction.
                let g = v.ground_velocity();
                let settled = command.norm_squared() > 0.0
                    && g.norm_squared() > 0.0
                    && g.angle(&command) < SETTLED_COURSE;
                if g.x <= REACTION_CREEP * speed || settled {
                    break;
                }
            }
            worst = worst.max(reached);
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GuidanceParams, KinematicParams, MarineParams, Preset};

    fn marine(p: Preset) -> VehicleModel {
        VehicleModel::Marine {
            params: MarineParams::preset(p),
            guidance: GuidanceParams::default(),
        }
    }

    #[test]
    fn at_least_the_braking_distance_of_eq_2() {
        // A lower bound with the surge force saturated from the start: m11 u̇ = −τ_max − d11 u
        // gives x = (m11/d11)(u₀ − (τ_max/d11) ln(1 + d11 u₀/τ_max)).
        for p in Preset::ALL {
            let m = MarineParams::preset(p);
            let u0 = m.limits.u_max;
            let (m11, d11, t) = (m.m11, m.d11, m.limits.tau_u_max);
            let braking = (m11 / d11) * (u0 - (t / d11) * (1.0 + d11 * u0 / t).ln());
            let d = reaction_distance(&marine(p), u0, 0.01, Integrator::Rk4);
            assert!(d >= braking * 0.99, "{p:?}: {d} < braking {braking}");
            assert!(d < 20.0 * braking + 1.0, "{p:?}: {d} vs braking {braking}");
        }
    }

    /// The drift time bounds every sample's distance per unit speed, and is one of them.
    #[test]
    fn drift_time_is_the_longest_reaction_per_unit_speed() {
        for p in Preset::ALL {
            let e = ReactionEnvelope::of(&marine(p));
            let t = e.drift_time();
            let per: Vec<f64> = (0..ENVELOPE_SAMPLES)
                .map(|k| e.samples[k] / (e.u_max * (k + 1) as f64 / ENVELOPE_SAMPLES as f64))
                .collect();
            assert!(per.iter().all(|x| *x <= t), "{p:?}");
            assert!(per.contains(&t), "{p:?}");
            assert!(t > 0.0 && t.is_finite(), "{p:?}: {t}");
        }
        // paper_default (u_max = 1 m/s): 0.493 m from 0.25 m/s reacts longest (1.97 s), to the
        // tables' rounding.
        let t = ReactionEnvelope::of(&marine(Preset::PaperDefault)).drift_time();
        assert!((t - 0.49295080963371063 / 0.25).abs() < 1e-8, "{t}");
        assert_eq!(ReactionEnvelope::NONE.drift_time(), 0.0);
    }

    /// The hold time against a current: the turn to face it at r_max plus making |V_c| at
    /// τ_u,max/m₁₁ (hand-computed for `towfish`: r_max = 0.8 rad/s, 80 N / 120 kg).
    #[test]
    fn hold_time_is_the_turn_into_the_current_and_the_way_against_it() {
        use core::f64::consts::{FRAC_PI_2, PI};
        let e = ReactionEnvelope::of(&marine(Preset::Towfish));
        assert_eq!((e.turn_rate, e.surge_accel), (0.8, 80.0 / 120.0));
        let c = Vector2::new(0.5, 0.0);
        let way = 0.5 / (80.0 / 120.0);
        // Heading with the current (ψ = 0): the whole turn about.
        assert!((e.hold_time(0.0, c) - (PI / 0.8 + way)).abs() < 1e-12);
        // Heading into it: no turn.
        assert!((e.hold_time(PI, c) - way).abs() < 1e-12);
        // Across it, either way: a quarter turn.
        assert!((e.hold_time(FRAC_PI_2, c) - (FRAC_PI_2 / 0.8 + way)).abs() < 1e-12);
        assert!((e.hold_time(-FRAC_PI_2, c) - (FRAC_PI_2 / 0.8 + way)).abs() < 1e-12);
        // Wrapped: 2π + π/2 is π/2.
        assert!((e.hold_time(2.0 * PI + FRAC_PI_2, c) - e.hold_time(FRAC_PI_2, c)).abs() < 1e-12);
        // An unknown heading counts as the whole turn; still water and no lag hold at once.
        assert_eq!(e.hold_time(f64::NAN, c), e.hold_time(0.0, c));
        assert_eq!(e.hold_time(0.0, Vector2::zeros()), 0.0);
        assert_eq!(ReactionEnvelope::NONE.hold_time(0.0, c), 0.0);
        // Every preset: finite, the following current the longest.
        for p in Preset::ALL {
            let e = ReactionEnvelope::of(&marine(p));
            let t = e.hold_time(0.0, c);
            assert!(t.is_finite() && t > 0.0, "{p:?}: {t}");
            assert!((0..16).all(|k| e.hold_time(k as f64 * PI / 8.0, c) <= t + 1e-12));
            // The bound the candidate lists' reach takes (`WorldView::max_reaction_margin`).
            assert_eq!(e.longest_hold_time(0.5), t, "{p:?}");
        }
    }

    #[test]
    fn preset_envelopes_are_current() {
        for (k, p) in Preset::ALL.iter().enumerate() {
            let fresh = ReactionEnvelope::measure(&marine(*p)).samples;
            // To rounding (libm's trigonometry may differ in the last bits between machines).
            let same = fresh
                .iter()
                .zip(&PRESET_ENVELOPES[k])
                .all(|(a, b)| b >= a && (a - b).abs() <= 2.0 * PRESET_ENVELOPE_ROUNDING * b.abs());
            assert!(same, "{p:?}: PRESET_ENVELOPES[{k}] must be {fresh:?}");
        }
    }

    /// `at` picks the sample ⌈8·speed/u_max⌉ (clamped to 1..8) without `ceil`: the same index
    /// as `ceil` for every speed, at and between the sample speeds, beyond u_max and at 0.
    #[test]
    fn max_is_the_reaction_at_full_speed_bit_for_bit() {
        for p in Preset::ALL {
            let e = ReactionEnvelope::of(&marine(p));
            for dt in [0.0, 0.01, 0.05, 0.3, -1.0] {
                assert_eq!(
                    e.max(dt).to_bits(),
                    e.at(e.u_max, dt).to_bits(),
                    "{p:?} dt {dt}"
                );
            }
        }
        assert_eq!(ReactionEnvelope::NONE.max(0.1), 0.0);
    }

    #[test]
    fn sample_index_is_the_ceiling() {
        let e = ReactionEnvelope::of(&marine(Preset::PaperDefault));
        for k in 0..=20_000 {
            let speed = e.u_max * 1.25 * k as f64 / 20_000.0;
            let x = (speed / e.u_max) * ENVELOPE_SAMPLES as f64;
            let i = (x.ceil() as usize).clamp(1, ENVELOPE_SAMPLES) - 1;
            assert_eq!(e.at(speed, 0.0), e.samples[i], "speed {speed}");
        }
        assert_eq!(e.at(f64::INFINITY, 0.0), e.samples[ENVELOPE_SAMPLES - 1]);
        assert_eq!(e.at(1e300, 0.0), e.samples[ENVELOPE_SAMPLES - 1]);
    }

    #[test]
    fn envelope_is_monotone_and_covers_the_samples() {
        let m = marine(Preset::PaperDefault);
        let e = ReactionEnvelope::of(&m);
        let mut last = 0.0;
        for k in 0..=40 {
            let s = e.u_max * k as f64 / 40.0;
            let a = e.at(s, 0.0);
            assert!(a >= last, "not monotone at {s}");
            last = a;
        }
        for k in 1..=ENVELOPE_SAMPLES {
            let s = e.u_max * k as f64 / ENVELOPE_SAMPLES as f64;
            assert!(e.at(s, 0.0) >= reaction_distance(&m, s, ENVELOPE_DT, Integrator::Rk4));
        }
        // One step of travel is added, and nothing for a kinematic vehicle.
        assert!((e.at(1.0, 0.05) - e.at(1.0, 0.0) - 0.05).abs() < 1e-15);
        assert_eq!(
            ReactionEnvelope::of(&VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 }))
                .at(1.0, 0.1),
            0.0
        );
    }

    #[test]
    fn grows_with_speed_and_is_zero_for_kinematic_points() {
        let m = marine(Preset::Towfish);
        let slow = reaction_distance(&m, 0.3, 0.01, Integrator::Rk4);
        let fast = reaction_distance(&m, 1.0, 0.01, Integrator::Rk4);
        assert!(slow < fast, "{slow} vs {fast}");
        let k = VehicleModel::Kinematic(KinematicParams { speed_max: 2.0 });
        assert_eq!(reaction_distance(&k, 2.0, 0.01, Integrator::Rk4), 0.0);
        assert_eq!(reaction_distance(&m, 0.0, 0.01, Integrator::Rk4), 0.0);
        assert_eq!(reaction_distance(&m, 1.0, f64::NAN, Integrator::Rk4), 0.0);
    }
}
