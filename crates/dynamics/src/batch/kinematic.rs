//! The batched kinematic step: [`crate::Vehicle::step_over_ground`] of four kinematic vehicles
//! on [`L`] lanes, operation for operation, on its common path: a speed through the water above
//! [`KinematicParams::HEADING_SPEED_THRESHOLD`](crate::KinematicParams::HEADING_SPEED_THRESHOLD)
//! (the heading follows the command) with an arctangent inside [`crate::atan2`]'s reduced
//! range and already in (−π, π]. A lane off that path (a vehicle at rest keeping its heading, an
//! extreme command) is reported not `ok`; the caller steps it with the scalar code (nothing
//! here writes any state).

use core::f64::consts::PI;

use nalgebra::{Vector2, Vector3};

use super::LANES;
use super::lanes::{L, atan2, wrap};
use crate::{KinematicParams, Vehicle, VehicleModel};

/// The kinematic steps of `vehicles` (exactly [`LANES`] kinematic vehicles, else nothing is
/// done), vehicle i following `commands[i]` (m/s through the water) in the common current
/// (m/s, finite) over `dt` (s, positive and finite), each lane's velocity over ground written
/// to `ground[i]`. Returns the lanes stepped (bit i for vehicle i): the caller steps the
/// others itself. `None`, with nothing done, without AVX or for any other slice.
pub(crate) fn kinematic_batch(
    vehicles: &mut [Vehicle],
    commands: &[Vector2<f64>],
    current: Vector2<f64>,
    dt: f64,
    ground: &mut [Vector2<f64>],
) -> Option<u32> {
    if !super::has_avx() {
        return None;
    }
    let (Ok(vehicles), Ok(commands), Ok(ground)) = (
        <&mut [Vehicle; LANES]>::try_from(vehicles),
        <&[Vector2<f64>; LANES]>::try_from(commands),
        <&mut [Vector2<f64>; LANES]>::try_from(ground),
    ) else {
        return None;
    };
    let cap = |v: &Vehicle| match &v.model {
        VehicleModel::Kinematic(k) => Some(k.speed_max),
        VehicleModel::Marine { .. } => None,
    };
    let [Some(a), Some(b), Some(c), Some(d)] = [
        cap(&vehicles[0]),
        cap(&vehicles[1]),
        cap(&vehicles[2]),
        cap(&vehicles[3]),
    ] else {
        return None;
    };
    #[allow(
        unsafe_code,
        reason = "calling an AVX-compiled function, which needs the CPU check made just above"
    )]
    // SAFETY: `kinematic_avx` only requires AVX, which the CPU has (checked above).
    Some(unsafe { kinematic_avx(vehicles, commands, [a, b, c, d], current, dt, ground) })
}

/// [`kinematic_batch`]'s body, compiled with AVX: `Vehicle::step_kinematic` after
/// `finite_or_zero` of the command, lane by lane the same IEEE operations; writes the lanes on
/// the common path and returns their bits.
#[target_feature(enable = "avx")]
fn kinematic_avx(
    vehicles: &mut [Vehicle; LANES],
    commands: &[Vector2<f64>; LANES],
    speed_max: [f64; LANES],
    current: Vector2<f64>,
    dt: f64,
    ground: &mut [Vector2<f64>; LANES],
) -> u32 {
    let (zero, k) = (L::splat(0.0), L::splat);
    // `finite_or_zero`: a command with a non-finite component counts as zero.
    let (vx, vy) = (L::from_fn(|i| commands[i].x), L::from_fn(|i| commands[i].y));
    let finite = vx.finite() & vy.finite();
    let (vx, vy) = (finite.select(vx, zero), finite.select(vy, zero));
    // The speed cap: v scaled by speed_max / |v| above it.
    let speed_max = L::from_fn(|i| speed_max[i]);
    let speed = (vx * vx + vy * vy).sqrt();
    let over = speed.gt(speed_max);
    let ratio = speed_max / speed;
    let (vx, vy) = (over.select(vx * ratio, vx), over.select(vy * ratio, vy));
    let (gx, gy) = (vx + k(current.x), vy + k(current.y));
    // The heading along v: cos ψ = vₓ/|v|, sin ψ = v_y/|v|.
    let vn = (vx * vx + vy * vy).sqrt();
    let moving = vn.gt(k(KinematicParams::HEADING_SPEED_THRESHOLD));
    let (psi, reduced) = atan2(vy, vx);
    // `wrap_angle` leaves ψ unchanged inside (−π, π]; elsewhere the lane goes scalar.
    let inside = psi.gt(k(-PI)) & psi.le(k(PI));
    let ok = (moving & reduced & inside).bits() as u32;
    if ok == 0 {
        return 0;
    }
    let (s, c) = (vy / vn, vx / vn);
    let bx = c * gx + s * gy;
    let by = -s * gx + c * gy;
    let (x0, y0, psi0) = (
        L::from_fn(|i| vehicles[i].state.eta.x),
        L::from_fn(|i| vehicles[i].state.eta.y),
        L::from_fn(|i| vehicles[i].state.eta.z),
    );
    let dtl = k(dt);
    let (x, y) = (x0 + dtl * gx, y0 + dtl * gy);
    let r = wrap(psi - psi0) / dtl;
    let (x, y, psi, r) = (x.to_array(), y.to_array(), psi.to_array(), r.to_array());
    let (bx, by, s, c) = (bx.to_array(), by.to_array(), s.to_array(), c.to_array());
    let (gx, gy) = (gx.to_array(), gy.to_array());
    for (i, (v, w)) in vehicles.iter_mut().zip(ground.iter_mut()).enumerate() {
        if ok & (1 << i) == 0 {
            continue;
        }
        v.state.eta = Vector3::new(x[i], y[i], psi[i]);
        v.state.nu = Vector3::new(bx[i], by[i], r[i]);
        v.trig = (s[i], c[i]);
        v.trig_psi = psi[i];
        v.last_force = Vector3::zeros();
        *w = Vector2::new(gx[i], gy[i]);
    }
    ok
}
