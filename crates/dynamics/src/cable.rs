//! Towing cables in 3-D: a lumped-mass cable ([`LumpedCable`]) for the primary and secondary
//! cables of the paper's two-part tow (Fig. 3), integrated semi-implicitly so that it is stable
//! at the simulation's step however stiff the cable is.
//!
//! ## Model
//!
//! Earth frame x, y horizontal (the planar simulation's), z **down** (depth, m). A cable of
//! unstretched length L is cut into n segments of length l = L/n between n + 1 nodes; node 0
//! is the upper end (the ship or the depressor), node n the lower end (the depressor or the
//! towfish). Per segment j (nodes j, j + 1), with d = x_{j+1} − x_j, e = d/|d|, strain
//! ε = |d|/l − 1 and strain rate ε̇ = e·(v_{j+1} − v_j)/l:
//!
//! ```text
//! T_j = EA·ε + c·ε̇   while ε > 0 (taut), 0 when slack (a cable does not push)
//! force on node j: +T_j e,  on node j + 1: −T_j e
//! ```
//!
//! Per node i, over the length λᵢ it stands for (l/2 per adjacent segment), with the unit
//! tangent q (the mean of the adjacent segments' directions), the velocity relative to the
//! water v_r = V_c − vᵢ split into v_t = (v_r·q)q and v_n = v_r − v_t:
//!
//! ```text
//! mass          M_i = μ λ I + C_a ρ (π d²/4) λ (I − q qᵀ)            (added mass: normal only)
//! wet weight    w λ e_z,   w = (μ − ρ π d²/4) g                        (negative: buoyant)
//! drag          ½ρ C_n d λ |v_n| v_n + ½ρ C_t π d λ |v_t| v_t           (Morison, quadratic)
//! ```
//!
//! the lumped-mass form of MoorDyn (Hall & Goupee 2015, Ocean Engineering 104) without bending,
//! torsion or seabed contact. An optional body at the lower end ([`EndBody`]: the depressor)
//! adds its mass, wet weight and a quadratic drag ½ρ C_d A |v_r| v_r.
//!
//! ## Checked against
//!
//! `tests/cable.rs`: the static shape converges to the analytic catenary at second order in the
//! segment count (1.4·10⁻² m, 5.7·10⁻⁴ m and 3.8·10⁻⁵ m largest node error at 10, 50 and 200
//! segments for a 10 m cable over an 8 m span); a towed free cable settles at the critical angle
//! of the normal drag balance w·cos φ = ½ρC_n d U² sin²φ; a heavy end body swings at the
//! pendulum period; and the flexible jumper of Lowe and Langley (OMAE 2006), set up as in
//! MoorDyn's test suite, hangs with end forces within 0.1 kN of the published ones and, its top
//! moved 10 m to and fro over 27 s, follows the published tension curve to within 0.52 kN
//! (rms 0.14 kN, on about 47 kN), although bending stiffness is left out here.
//!
//! ## Integration
//!
//! The axial stiffness makes the cable stiff: a steel tow cable (EA ≈ 2·10⁷ N, μ ≈ 0.6 kg/m)
//! cut into 1 m segments has axial modes near 2√(EA/(μ l²)) ≈ 10⁴ rad/s, so an explicit scheme
//! would need steps below 10⁻⁴ s against the simulation's 10⁻² s, i.e. a hundred sub-steps per
//! step. [`LumpedCable::step`] is instead linearly implicit (semi-implicit) Euler:
//!
//! ```text
//! (M − h C − h² K) Δv = h F(xⁿ, vⁿ) + h² K vⁿ,   vⁿ⁺¹ = vⁿ + Δv,   xⁿ⁺¹ = xⁿ + h vⁿ⁺¹
//! ```
//!
//! with K = ∂F/∂x (per taut segment (EA/l) e eᵀ + (T/|d|)(I − e eᵀ), the axial and the
//! geometric stiffness) and C = ∂F/∂v (axial damping (c/l) e eᵀ and the linearised drag), one
//! block-tridiagonal solve per step (block Thomas, O(n), no allocation after construction).
//! The matrix is symmetric positive definite, so for the linearised cable the step is stable
//! for any h (the directions of the segments are held over the step: a step in which taut
//! segments swing through large angles is not, which [`LumpedCable::last_turn`] reports and
//! the tow's sub-stepping acts on); it damps the
//! axial waves (which a tow's horizontal dynamics do not need) and is first-order accurate in
//! time for the slow motion that matters (the cable's shape as the ship turns). Prescribed
//! nodes (the ends held by the ship or the towfish) move first; their motion enters the free
//! nodes' right-hand side through the same K and C.

use nalgebra::{Matrix3, Vector3};

use crate::DynamicsError;

/// Sea-water density (kg/m³, default of [`CableParams::water_density`]).
pub const SEA_WATER_DENSITY: f64 = 1025.0;
/// Standard gravity (m/s², default of [`CableParams::gravity`]).
pub const GRAVITY: f64 = 9.80665;

/// One cable's physical parameters. Units in each field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CableParams {
    /// Unstretched length L (m, > 0).
    pub length: f64,
    /// Axial stiffness EA (N, > 0).
    pub axial_stiffness: f64,
    /// Mass per unit length μ in air (kg/m, > 0).
    pub mass_per_length: f64,
    /// Hydrodynamic diameter d (m, > 0).
    pub diameter: f64,
    /// Normal drag coefficient C_n (dimensionless, ≥ 0; default 1.2, a smooth cylinder).
    pub normal_drag: f64,
    /// Tangential drag coefficient C_t on the surface π d (dimensionless, ≥ 0; default 0.008).
    pub tangential_drag: f64,
    /// Normal added-mass coefficient C_a (dimensionless, ≥ 0; default 1.0).
    pub added_mass: f64,
    /// Axial internal damping c: T = EA·ε + c·ε̇ (N·s, ≥ 0; default 0).
    pub axial_damping: f64,
    /// Water density ρ (kg/m³, > 0; default [`SEA_WATER_DENSITY`]).
    pub water_density: f64,
    /// Gravity g (m/s², ≥ 0; default [`GRAVITY`]).
    pub gravity: f64,
}

impl Default for CableParams {
    /// A 17 mm steel-armoured tow cable, 100 m long: EA = 2·10⁷ N, 0.6 kg/m in air.
    fn default() -> Self {
        Self {
            length: 100.0,
            axial_stiffness: 2.0e7,
            mass_per_length: 0.6,
            diameter: 0.017,
            normal_drag: 1.2,
            tangential_drag: 0.008,
            added_mass: 1.0,
            axial_damping: 0.0,
            water_density: SEA_WATER_DENSITY,
            gravity: GRAVITY,
        }
    }
}

impl CableParams {
    /// Wet weight per unit length w = (μ − ρπd²/4)·g (N/m; negative for a buoyant cable).
    pub fn wet_weight_per_length(&self) -> f64 {
        (self.mass_per_length - self.water_density * self.area()) * self.gravity
    }

    /// Cross-section area π d²/4 (m²).
    pub fn area(&self) -> f64 {
        std::f64::consts::FRAC_PI_4 * self.diameter * self.diameter
    }

    /// Rejects non-finite values and values outside each field's range.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        let positive = [
            ("cable.length", self.length),
            ("cable.axial_stiffness", self.axial_stiffness),
            ("cable.mass_per_length", self.mass_per_length),
            ("cable.diameter", self.diameter),
            ("cable.water_density", self.water_density),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(DynamicsError::InvalidParameter {
                    field,
                    value,
                    reason: "must be a finite number > 0",
                });
            }
        }
        let non_negative = [
            ("cable.normal_drag", self.normal_drag),
            ("cable.tangential_drag", self.tangential_drag),
            ("cable.added_mass", self.added_mass),
            ("cable.axial_damping", self.axial_damping),
            ("cable.gravity", self.gravity),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(DynamicsError::InvalidParameter {
                    field,
                    value,
                    reason: "must be a finite number ≥ 0",
                });
            }
        }
        Ok(())
    }
}

/// A body at the lower end of a cable, e.g. the depressor of a two-part tow.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EndBody {
    /// Mass in air plus added mass (kg, ≥ 0).
    pub mass: f64,
    /// Wet weight, weight minus buoyancy (N; positive pulls down).
    pub wet_weight: f64,
    /// Drag area C_d·A (m², ≥ 0): drag ½ρ C_d A |v_r| v_r.
    pub drag_area: f64,
}

/// Where a cable's lower end goes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LowerEnd {
    /// Held by a vehicle (the towfish): its position and velocity are given at every step.
    Held,
    /// Free, carrying an [`EndBody`] (a depressor, or nothing: a free end).
    Free(EndBody),
}

/// A prescribed end: position (m, z down) and velocity (m/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndState {
    /// Position (m).
    pub position: Vector3<f64>,
    /// Velocity (m/s).
    pub velocity: Vector3<f64>,
}

/// A lumped-mass cable; see the [module docs](self) for the model and the integration.
#[derive(Clone, Debug)]
pub struct LumpedCable {
    params: CableParams,
    lower: LowerEnd,
    seg_len: f64,
    pos: Vec<Vector3<f64>>,
    vel: Vec<Vector3<f64>>,
    tension: Vec<f64>,
    // Per-step scratch, sized at construction.
    force: Vec<Vector3<f64>>,
    damping: Vec<Matrix3<f64>>,
    mass: Vec<Matrix3<f64>>,
    seg_k: Vec<Matrix3<f64>>,
    seg_c: Vec<Matrix3<f64>>,
    upper: Vec<Matrix3<f64>>,
    rhs: Vec<Vector3<f64>>,
    node_force: Vec<Vector3<f64>>,
    dv: Vec<Vector3<f64>>,
    engaged: Vec<bool>,
    /// Each segment's vector at the start of the step (m), for [`LumpedCable::last_turn`].
    start_dir: Vec<Vector3<f64>>,
    /// The largest angle any segment turned through in the last step (rad).
    turn: f64,
    /// The water current of the last step (m/s).
    current: Vector3<f64>,
}

/// The prescribed ends' motion over a step.
struct Ends {
    top_dx: Vector3<f64>,
    top_dv: Vector3<f64>,
    bottom_dx: Vector3<f64>,
    bottom_dv: Vector3<f64>,
}

/// Most active-set passes of one step (8): a segment the solved step leaves taut is engaged
/// and the step solved again. Stated in the docs; one pass is the rule once a tow is under way.
pub const MAX_ACTIVE_SET_PASSES: usize = 8;

/// Smallest segment length treated as a direction (m): below it a segment is taken as slack.
pub const MIN_SEGMENT: f64 = 1e-12;

impl LumpedCable {
    /// A cable of `segments` segments laid on the straight line from `top` to `bottom` (m, z
    /// down), at rest.
    ///
    /// # Errors
    ///
    /// [`DynamicsError::InvalidParameter`] for invalid parameters, no segment, a non-finite end
    /// or a negative end body.
    pub fn new(
        params: CableParams,
        segments: usize,
        top: Vector3<f64>,
        bottom: Vector3<f64>,
        lower: LowerEnd,
    ) -> Result<Self, DynamicsError> {
        params.validate()?;
        if segments == 0 {
            return Err(DynamicsError::InvalidParameter {
                field: "cable.segments",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        for (field, p) in [("cable.top", top), ("cable.bottom", bottom)] {
            if !p.iter().all(|x| x.is_finite()) {
                return Err(DynamicsError::InvalidParameter {
                    field,
                    value: f64::NAN,
                    reason: "must be finite",
                });
            }
        }
        if let LowerEnd::Free(b) = lower {
            for (field, value) in [
                ("cable.body.mass", b.mass),
                ("cable.body.drag_area", b.drag_area),
            ] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(DynamicsError::InvalidParameter {
                        field,
                        value,
                        reason: "must be a finite number ≥ 0",
                    });
                }
            }
            if !b.wet_weight.is_finite() {
                return Err(DynamicsError::InvalidParameter {
                    field: "cable.body.wet_weight",
                    value: b.wet_weight,
                    reason: "must be finite",
                });
            }
        }
        let n = segments;
        let pos = (0..=n)
            .map(|i| top + (bottom - top) * (i as f64 / n as f64))
            .collect();
        Ok(Self {
            params,
            lower,
            seg_len: params.length / n as f64,
            pos,
            vel: vec![Vector3::zeros(); n + 1],
            tension: vec![0.0; n],
            force: vec![Vector3::zeros(); n + 1],
            damping: vec![Matrix3::zeros(); n + 1],
            mass: vec![Matrix3::zeros(); n + 1],
            seg_k: vec![Matrix3::zeros(); n],
            seg_c: vec![Matrix3::zeros(); n],
            upper: vec![Matrix3::zeros(); n + 1],
            rhs: vec![Vector3::zeros(); n + 1],
            node_force: vec![Vector3::zeros(); n + 1],
            dv: vec![Vector3::zeros(); n + 1],
            engaged: vec![false; n],
            start_dir: vec![Vector3::zeros(); n],
            turn: 0.0,
            current: Vector3::zeros(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &CableParams {
        &self.params
    }

    /// Number of segments n.
    pub fn segments(&self) -> usize {
        self.tension.len()
    }

    /// Node positions (m, z down), upper end first.
    pub fn nodes(&self) -> &[Vector3<f64>] {
        &self.pos
    }

    /// Node velocities (m/s).
    pub fn velocities(&self) -> &[Vector3<f64>] {
        &self.vel
    }

    /// Tension of every segment (N), upper first.
    pub fn tensions(&self) -> &[f64] {
        &self.tension
    }

    /// Tension at the upper end (N).
    pub fn top_tension(&self) -> f64 {
        self.tension[0]
    }

    /// Tension at the lower end (N).
    pub fn bottom_tension(&self) -> f64 {
        self.tension[self.tension.len() - 1]
    }

    /// The force the cable exerts on what holds its upper end (N): the first segment's tension
    /// (towards the cable) and the loads on the end node itself, which the attachment carries
    /// (the wet weight and drag of its half segment, in the current `current`; its inertia is
    /// left out), as MoorDyn reports a fairlead force.
    pub fn top_force(&self) -> Vector3<f64> {
        self.segment_force(0) + self.end_load(0)
    }

    /// The force the cable exerts on what holds its lower end (N): the last segment's tension
    /// (towards the cable) and the end node's own loads, as for [`top_force`](Self::top_force).
    /// For a free lower end, the last segment's pull on the end body.
    pub fn bottom_force(&self) -> Vector3<f64> {
        let n = self.tension.len();
        let pull = -self.segment_force(n - 1);
        match self.lower {
            LowerEnd::Held => pull + self.end_load(n),
            LowerEnd::Free(_) => pull,
        }
    }

    /// Wet weight and drag of end node `i`'s half segment (N), in the last step's current.
    fn end_load(&self, i: usize) -> Vector3<f64> {
        let p = self.params;
        let lam = 0.5 * self.seg_len;
        let q = self.tangent(i);
        let vr = self.current - self.vel[i];
        let vt = q * vr.dot(&q);
        let vn = vr - vt;
        let kn = 0.5 * p.water_density * p.normal_drag * p.diameter * lam;
        let kt =
            0.5 * p.water_density * p.tangential_drag * std::f64::consts::PI * p.diameter * lam;
        Vector3::new(0.0, 0.0, p.wet_weight_per_length() * lam)
            + vn * (kn * vn.norm())
            + vt * (kt * vt.norm())
    }

    /// T_j e_j of segment j (N), e_j from node j to node j + 1.
    fn segment_force(&self, j: usize) -> Vector3<f64> {
        let d = self.pos[j + 1] - self.pos[j];
        let len = d.norm();
        if len > MIN_SEGMENT {
            d * (self.tension[j] / len)
        } else {
            Vector3::zeros()
        }
    }

    /// Places the nodes (m) and velocities (m/s) directly, e.g. from a saved state. Lengths
    /// must equal n + 1; otherwise nothing changes and `false` is returned.
    pub fn set_state(&mut self, nodes: &[Vector3<f64>], velocities: &[Vector3<f64>]) -> bool {
        if nodes.len() != self.pos.len() || velocities.len() != self.vel.len() {
            return false;
        }
        self.pos.copy_from_slice(nodes);
        self.vel.copy_from_slice(velocities);
        self.update_tensions();
        true
    }

    /// Advances the cable by `h` (s): the upper end moves to `top`, a held lower end to
    /// `bottom` (ignored for a free end), in the water current `current` (m/s, earth frame), with
    /// `load` (N) an extra force on a free lower end (e.g. the next cable's pull on the
    /// depressor). Allocates nothing. Returns the number of active-set passes the step took
    /// (see [`MAX_ACTIVE_SET_PASSES`]). A step with a non-finite input leaves the state
    /// non-finite, which [`is_finite`](Self::is_finite) reports.
    pub fn step(
        &mut self,
        h: f64,
        top: EndState,
        bottom: EndState,
        current: Vector3<f64>,
        load: Vector3<f64>,
    ) -> usize {
        let n = self.tension.len();
        let l = self.seg_len;
        let free_bottom = matches!(self.lower, LowerEnd::Free(_));
        let ends = Ends {
            top_dx: top.position - self.pos[0],
            top_dv: top.velocity - self.vel[0],
            bottom_dx: if free_bottom {
                Vector3::zeros()
            } else {
                bottom.position - self.pos[n]
            },
            bottom_dv: if free_bottom {
                Vector3::zeros()
            } else {
                bottom.velocity - self.vel[n]
            },
        };
        self.current = current;
        self.node_terms(current, load);
        // Engaged segments: taut now, or taut at the end of the step if the nodes kept their
        // velocities; then every segment that the solved step leaves taut (an active set that
        // only grows, so at most n passes; see `MAX_ACTIVE_SET_PASSES`).
        for j in 0..n {
            let d = self.pos[j + 1] - self.pos[j];
            let predicted = (d + (self.vel[j + 1] - self.vel[j]) * h).norm();
            self.engaged[j] = d.norm() > l || predicted > l;
        }
        let mut passes = 0;
        loop {
            passes += 1;
            self.segment_terms();
            self.solve(h, &ends, free_bottom);
            if passes >= MAX_ACTIVE_SET_PASSES {
                break;
            }
            let mut grew = false;
            for j in 0..n {
                if self.engaged[j] {
                    continue;
                }
                let end = |i: usize| -> Vector3<f64> {
                    if i == 0 {
                        top.position
                    } else if i == n && !free_bottom {
                        bottom.position
                    } else {
                        self.pos[i] + (self.vel[i] + self.dv[i]) * h
                    }
                };
                if (end(j + 1) - end(j)).norm() > l {
                    self.engaged[j] = true;
                    grew = true;
                }
            }
            if !grew {
                break;
            }
        }
        for j in 0..n {
            self.start_dir[j] = self.pos[j + 1] - self.pos[j];
        }
        // Apply: the prescribed ends, then the free nodes.
        self.pos[0] = top.position;
        self.vel[0] = top.velocity;
        if !free_bottom {
            self.pos[n] = bottom.position;
            self.vel[n] = bottom.velocity;
        }
        let last = if free_bottom { n } else { n - 1 };
        for i in 1..=last {
            self.vel[i] += self.dv[i];
            self.pos[i] += self.vel[i] * h;
        }
        self.update_tensions();
        self.turn = self.largest_turn();
        passes
    }

    /// The largest angle (rad, 0 to π) between an engaged segment's vector at the start of
    /// the step and at its end: the segments whose stiffness the step linearised about their
    /// first direction (a slack one carries no force, and may fold as fast as it likes).
    /// Segments shorter than [`MIN_SEGMENT`] at either end are left out; a non-finite state
    /// gives π.
    fn largest_turn(&self) -> f64 {
        // The angle of each segment is atan2(|a × b|, a·b); the largest is found by comparing
        // the (a·b, |a × b|) pairs, points of the upper half plane, by orientation, and only
        // its angle is computed (one atan2 a step, not one a segment).
        let (mut dot, mut cross) = (1.0f64, 0.0f64);
        let min2 = MIN_SEGMENT * MIN_SEGMENT;
        for (j, a) in self.start_dir.iter().enumerate() {
            let b = self.pos[j + 1] - self.pos[j];
            if !b.iter().all(|x| x.is_finite()) {
                return core::f64::consts::PI;
            }
            if !(self.engaged[j] && a.norm_squared() > min2 && b.norm_squared() > min2) {
                continue;
            }
            let (d, c) = (a.dot(&b), a.cross(&b).norm());
            // Not finite, or turned right round (angle π, which the orientation test below
            // cannot tell from 0).
            if !(d.is_finite() && c.is_finite()) || (c == 0.0 && d < 0.0) {
                return core::f64::consts::PI;
            }
            // (d, c) turns further than (dot, cross) when it lies counter-clockwise of it.
            if dot * c - cross * d > 0.0 {
                (dot, cross) = (d, c);
            }
        }
        cross.atan2(dot)
    }

    /// The largest angle (rad) any engaged (taut) segment turned through in the last
    /// [`step`](Self::step):
    /// a measure of how far that step's linearisation (the segments' directions held over
    /// the step) was from the motion it produced. π after a step that left the state
    /// non-finite; 0 before the first step.
    pub fn last_turn(&self) -> f64 {
        self.turn
    }

    /// Takes the state (nodes, velocities, tensions, last turn and current) of `saved`, a
    /// copy of this cable made earlier (the same segment count), without allocating: to
    /// undo steps and take them again shorter.
    ///
    /// # Panics
    ///
    /// If `saved` has another segment count (a caller's bug, not an input's).
    pub fn restore_from(&mut self, saved: &LumpedCable) {
        assert_eq!(
            saved.tension.len(),
            self.tension.len(),
            "restore_from: another cable"
        );
        self.pos.copy_from_slice(&saved.pos);
        self.vel.copy_from_slice(&saved.vel);
        self.tension.copy_from_slice(&saved.tension);
        self.turn = saved.turn;
        self.current = saved.current;
    }

    /// Per node: mass matrix, linearised drag, and every force but the segments' (weight,
    /// drag, the end body's, `load`), at the start of the step.
    fn node_terms(&mut self, current: Vector3<f64>, load: Vector3<f64>) {
        let n = self.tension.len();
        let p = self.params;
        let l = self.seg_len;
        let rho = p.water_density;
        let w = p.wet_weight_per_length();
        let area = p.area();
        for i in 0..=n {
            let lam = if i == 0 || i == n { 0.5 * l } else { l };
            let q = self.tangent(i);
            let qqt = q * q.transpose();
            let normal = Matrix3::identity() - qqt;
            let mut m = Matrix3::identity() * (p.mass_per_length * lam)
                + normal * (p.added_mass * rho * area * lam);
            let vr = current - self.vel[i];
            let vt = q * vr.dot(&q);
            let vn = vr - vt;
            let kn = 0.5 * rho * p.normal_drag * p.diameter * lam;
            let kt = 0.5 * rho * p.tangential_drag * std::f64::consts::PI * p.diameter * lam;
            let mut f =
                Vector3::new(0.0, 0.0, w * lam) + vn * (kn * vn.norm()) + vt * (kt * vt.norm());
            let mut dmp = normal * (kn * vn.norm()) + qqt * (kt * vt.norm());
            if i == n
                && let LowerEnd::Free(b) = self.lower
            {
                m += Matrix3::identity() * b.mass;
                let kb = 0.5 * rho * b.drag_area;
                f += Vector3::new(0.0, 0.0, b.wet_weight) + vr * (kb * vr.norm()) + load;
                dmp += Matrix3::identity() * (kb * vr.norm());
            }
            self.node_force[i] = f;
            self.mass[i] = m;
            self.damping[i] = dmp;
        }
    }

    /// Forces, stiffness and damping of the engaged segments at the start of the step, added
    /// to the node forces. An engaged segment is a linear spring for the whole step, its force
    /// EA·ε + c·ε̇ even where ε < 0 (only while it engages within this step), so that the
    /// linearised step knows the stiffness it runs into. Taken as slack instead, a segment
    /// that becomes taut within the step lets its nodes move freely into the stretch and then
    /// throws them out at the speed stretch/h: a chatter that grows along a chain.
    fn segment_terms(&mut self) {
        let p = self.params;
        let l = self.seg_len;
        let ea = p.axial_stiffness;
        self.force.copy_from_slice(&self.node_force);
        for j in 0..self.tension.len() {
            let d = self.pos[j + 1] - self.pos[j];
            let len = d.norm();
            if !(self.engaged[j] && len > MIN_SEGMENT) {
                self.seg_k[j] = Matrix3::zeros();
                self.seg_c[j] = Matrix3::zeros();
                continue;
            }
            let e = d / len;
            let strain_rate = e.dot(&(self.vel[j + 1] - self.vel[j])) / l;
            let t = ea * (len / l - 1.0) + p.axial_damping * strain_rate;
            let eet = e * e.transpose();
            self.seg_k[j] = eet * (ea / l) + (Matrix3::identity() - eet) * (t.max(0.0) / len);
            self.seg_c[j] = eet * (p.axial_damping / l);
            self.force[j] += e * t;
            self.force[j + 1] -= e * t;
        }
    }

    /// The free nodes' velocity changes `dv` (block Thomas): A Δv = b with A block-tridiagonal,
    /// diagonal M + h(D + Σc) + h²Σk and off-diagonal −(h c + h² k), b = h F + h² K vⁿ plus the
    /// prescribed ends' motion.
    fn solve(&mut self, h: f64, ends: &Ends, free_bottom: bool) {
        let n = self.tension.len();
        let last = if free_bottom { n } else { n - 1 };
        let h2 = h * h;
        let mut prev_upper = Matrix3::zeros();
        let mut prev_rhs = Vector3::zeros();
        for i in 1..=last {
            let (kl, cl) = (self.seg_k[i - 1], self.seg_c[i - 1]);
            let mut diag = self.mass[i] + (self.damping[i] + cl) * h + kl * h2;
            let mut b = self.force[i] * h;
            if i == 1 {
                // Node 0 prescribed: F_i(x₀ + dx₀, v₀ + dv₀) − F_i(x₀, v₀) ≈ k dx₀ + c dv₀.
                b += kl * ends.top_dx * h + cl * ends.top_dv * h - kl * self.vel[1] * h2;
            } else {
                b += kl * (self.vel[i - 1] - self.vel[i]) * h2;
            }
            if i < n {
                let (kr, cr) = (self.seg_k[i], self.seg_c[i]);
                diag += cr * h + kr * h2;
                if i < last {
                    b += kr * (self.vel[i + 1] - self.vel[i]) * h2;
                } else {
                    // Node n prescribed.
                    b += kr * ends.bottom_dx * h + cr * ends.bottom_dv * h - kr * self.vel[i] * h2;
                }
            }
            if i > 1 {
                let lower_off = -(cl * h + kl * h2);
                diag -= lower_off * prev_upper;
                b -= lower_off * prev_rhs;
            }
            let inv = diag.try_inverse().unwrap_or_else(Matrix3::zeros);
            let upper_off = if i < last {
                -(self.seg_c[i] * h + self.seg_k[i] * h2)
            } else {
                Matrix3::zeros()
            };
            prev_upper = inv * upper_off;
            prev_rhs = inv * b;
            self.upper[i] = prev_upper;
            self.rhs[i] = prev_rhs;
        }
        let mut next = Vector3::zeros();
        for i in (1..=last).rev() {
            let dv = self.rhs[i] - self.upper[i] * next;
            self.dv[i] = dv;
            next = dv;
        }
    }

    /// The unit tangent at node i: the mean direction of its segments (zero if they cancel).
    fn tangent(&self, i: usize) -> Vector3<f64> {
        let n = self.tension.len();
        let a = if i > 0 {
            self.pos[i] - self.pos[i - 1]
        } else {
            Vector3::zeros()
        };
        let b = if i < n {
            self.pos[i + 1] - self.pos[i]
        } else {
            Vector3::zeros()
        };
        let unit = |v: Vector3<f64>| {
            let s = v.norm();
            if s > MIN_SEGMENT {
                v / s
            } else {
                Vector3::zeros()
            }
        };
        unit(unit(a) + unit(b))
    }

    /// Segment tensions from the current state (N).
    fn update_tensions(&mut self) {
        let p = self.params;
        let l = self.seg_len;
        for j in 0..self.tension.len() {
            let d = self.pos[j + 1] - self.pos[j];
            let len = d.norm();
            self.tension[j] = if len > MIN_SEGMENT && len > l {
                let e = d / len;
                let strain_rate = e.dot(&(self.vel[j + 1] - self.vel[j])) / l;
                (p.axial_stiffness * (len / l - 1.0) + p.axial_damping * strain_rate).max(0.0)
            } else {
                0.0
            };
        }
    }

    /// Whether every node's position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.pos
            .iter()
            .chain(&self.vel)
            .all(|v| v.iter().all(|x| x.is_finite()))
    }
}
