//! Steps of several vehicles at once, one vehicle per SIMD lane: marine (guidance and RK4) and
//! kinematic.
//!
//! A marine [`crate::Vehicle::step`] is the guidance ([`crate::GuidanceController`]: the
//! current observer, the references, the surge and heading controllers) and then an RK4 step
//! of eq. 1-2 ([`MarineParams::rk4_step`](crate::MarineParams::rk4_step)): straight-line
//! arithmetic with data-dependent branches. [`LANES`] vehicles, each with its own parameters,
//! gains, state and controller memory, go through the same operations side by side, one per
//! lane of an AVX register:
//!
//! - every lane performs exactly the scalar code's IEEE operations in the same order
//!   (additions, multiplications, divisions, square roots, `abs`; no fused multiply-add), so
//!   its result is the scalar result bit for bit;
//! - a branch becomes both sides computed and a per-lane selection, which copies a lane;
//! - where a lane needs a path the batch does not take (the guidance's station keeping or slow
//!   reversing, a non-finite value, a stage rotation beyond [`crate::SMALL_ANGLE`]), that lane, or
//!   that part of it, is computed by the scalar code instead.
//!
//! A kinematic step (`kinematic.rs`: the speed cap, the heading along the command by
//! [`crate::atan2`], the pose and body velocity) goes through its lanes the same way; a vehicle
//! at rest keeping its heading runs the scalar step.
//!
//! Property tests hold the batch to the scalar step bit for bit (`tests/batch.rs` over random
//! fleets, and the unit tests here). The kernels need AVX, detected at run time
//! (`is_x86_feature_detected!`); without it, or off x86-64, every lane runs the scalar code.
//! The results do not depend on which.

use nalgebra::{Vector2, Vector3};

use crate::model::{MarineParams, VehicleState, rotate_small};

#[cfg(target_arch = "x86_64")]
mod guidance;
#[cfg(target_arch = "x86_64")]
mod kinematic;
#[cfg(target_arch = "x86_64")]
mod lanes;
#[cfg(target_arch = "x86_64")]
mod rk4;

#[cfg(target_arch = "x86_64")]
pub(crate) use guidance::{GuidanceBatch, guidance_batch};
#[cfg(target_arch = "x86_64")]
pub(crate) use kinematic::kinematic_batch;

/// Whether this CPU runs the batched kernels (AVX on x86-64): without them
/// [`Vehicle::step_all_over_ground`](crate::Vehicle::step_all_over_ground) steps every vehicle
/// one by one, with the same results, so that a caller can keep its plain loop.
pub fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        has_avx()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Vehicles per batch: the lanes of an AVX register of f64.
pub const LANES: usize = 4;
const _: () = assert!(LANES == 4, "the lane operations are written for four lanes");

/// Whether the CPU has AVX (the standard library caches the answer).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx() -> bool {
    std::arch::is_x86_feature_detected!("avx")
}

/// What the scalar controller would do in each `ok` lane: the saturated force τ and the
/// controller's new memory.
pub(crate) struct GuidanceLanes {
    pub ok: [bool; LANES],
    pub tau: [Vector3<f64>; LANES],
    pub current: [Vector2<f64>; LANES],
    pub held: [f64; LANES],
    pub predicted: [Option<Vector3<f64>>; LANES],
    pub surge_integral: [f64; LANES],
    pub heading_integral: [f64; LANES],
}

/// The inputs of one batch: per lane the model, the state, (sin ψ, cos ψ) of its heading and
/// the force τ held over the step (N, N, N·m). Lanes with fewer vehicles than [`LANES`] repeat
/// a vehicle; their results are discarded by the caller.
pub(crate) struct Batch<'a> {
    pub params: [&'a MarineParams; LANES],
    pub states: [&'a VehicleState; LANES],
    pub trig: [(f64, f64); LANES],
    pub tau: [Vector3<f64>; LANES],
}

/// What a batch returns per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stepped {
    /// The state after the step, ψ not yet wrapped.
    pub state: VehicleState,
    /// (sin, cos) of the new heading: [`rotate_small`] of the old by the step's increment.
    pub trig: (f64, f64),
    /// The velocity over ground R(ψ)ν of the new state with that `trig` (m/s).
    pub ground: Vector2<f64>,
}

/// [`MarineParams::rk4_step_trig`] for every lane of `b`, with the common earth-frame current
/// (m/s) and step `h` (s), and the step's finish of [`crate::Vehicle::step`] (the new heading's
/// trigonometry by rotation, the velocity over ground): bit for bit the scalar results.
pub(crate) fn rk4_batch(b: &Batch<'_>, current: Vector2<f64>, h: f64) -> [Stepped; LANES] {
    #[cfg(target_arch = "x86_64")]
    if has_avx() {
        #[allow(
            unsafe_code,
            reason = "calling an AVX-compiled function, which needs the CPU check made just above"
        )]
        // SAFETY: `rk4_batch_avx` only requires AVX, which the CPU has (checked above).
        return unsafe { rk4::rk4_batch_avx(b, current, h) };
    }
    rk4_scalar(b, current, h)
}

/// [`rk4_batch`] lane by lane with the scalar step (without AVX, or off x86-64).
fn rk4_scalar(b: &Batch<'_>, current: Vector2<f64>, h: f64) -> [Stepped; LANES] {
    core::array::from_fn(|i| {
        let (s, t) = (b.states[i], b.trig[i]);
        let state = b.params[i].rk4_step_trig(s, t, b.tau[i], current, h);
        let trig = rotate_small(t, s.eta.z, state.eta.z - s.eta.z);
        let (sn, cs) = trig;
        let nu = &state.nu;
        let ground = Vector2::new(cs * nu.x - sn * nu.y, sn * nu.x + cs * nu.y);
        Stepped {
            state,
            trig,
            ground,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Preset;

    /// The dispatched batch (the AVX kernel on a CPU with AVX) and the portable fallback both
    /// give the scalar step bit for bit, in still water and in a current, with stage increments in each of
    /// `rotate_small`'s three ranges (shorter series, longer series, `sin_cos`).
    #[test]
    fn every_path_is_the_scalar_step_bit_for_bit() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = |lo: f64, hi: f64| {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
        };
        let presets: Vec<MarineParams> = Preset::ALL
            .iter()
            .map(|&p| MarineParams::preset(p))
            .collect();
        for case in 0..400 {
            // Yaw rates scaled so that h·r falls in every range of rotate_small.
            let r_scale = [0.5, 3.0, 20.0][case % 3];
            let h = next(0.005, 0.05);
            let current = if case % 2 == 0 {
                Vector2::zeros()
            } else {
                Vector2::new(next(-0.5, 0.5), next(-0.5, 0.5))
            };
            let params: [&MarineParams; LANES] =
                core::array::from_fn(|i| &presets[(case + i) % presets.len()]);
            let mut states = [VehicleState::default(); LANES];
            let mut trig = [(0.0, 1.0); LANES];
            let mut tau = [Vector3::zeros(); LANES];
            for i in 0..LANES {
                states[i] = VehicleState {
                    eta: Vector3::new(next(-9.0, 9.0), next(-9.0, 9.0), next(-3.1, 3.1)),
                    nu: Vector3::new(next(-2.0, 2.0), next(-1.0, 1.0), r_scale * next(-1.0, 1.0)),
                };
                trig[i] = states[i].eta.z.sin_cos();
                tau[i] = Vector3::new(next(-50.0, 50.0), next(-5.0, 5.0), next(-10.0, 10.0));
            }
            let batch = Batch {
                params,
                states: core::array::from_fn(|i| &states[i]),
                trig,
                tau,
            };
            let portable = rk4_scalar(&batch, current, h);
            let dispatched = rk4_batch(&batch, current, h);
            let b = |s: &Stepped| {
                let e = &s.state;
                e.eta
                    .iter()
                    .chain(e.nu.iter())
                    .chain([s.trig.0, s.trig.1, s.ground.x, s.ground.y].iter())
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            };
            for i in 0..LANES {
                // The scalar step and finish, as `Vehicle::step` does them.
                let state = params[i].rk4_step_trig(&states[i], trig[i], tau[i], current, h);
                let t = rotate_small(trig[i], states[i].eta.z, state.eta.z - states[i].eta.z);
                let ground = Vector2::new(
                    t.1 * state.nu.x - t.0 * state.nu.y,
                    t.0 * state.nu.x + t.1 * state.nu.y,
                );
                let scalar = Stepped {
                    state,
                    trig: t,
                    ground,
                };
                assert_eq!(
                    b(&portable[i]),
                    b(&scalar),
                    "case {case} lane {i}: portable fallback"
                );
                assert_eq!(
                    b(&dispatched[i]),
                    b(&scalar),
                    "case {case} lane {i}: dispatched"
                );
            }
        }
    }
}
