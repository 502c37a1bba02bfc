//! [`Stack`]: evaluated tasks grouped into priority levels, the input of
//! [`Composer::compose`](crate::Composer::compose).
//!
//! A stack is a list of levels, highest priority first; a level holds one or more tasks of
//! equal rank, the way OpenSoT writes `(T1 + T2) / T3`: T1 and T2 share the top level, T3 acts
//! in what they leave free. What equal rank means:
//!
//! - the **set-based** tasks of a level (obstacle and separation barriers, a planner's own
//!   inequalities) are kept together: the velocity closest to what the lower levels want,
//!   subject to every one of them at once ([`crate::planar`]);
//! - the **equality** tasks of a level are one least-squares task: their rows are stacked,
//!   each weighted by the square root of its activation, and solved together (min Σₖ aₖ|Jₖv − ρₖ|²).
//!
//! A stack owns its buffers and is meant to be cleared and refilled every step: after it has
//! grown to the largest stack seen, [`Stack::clear`], [`Stack::push`] and
//! [`Stack::end_level`] allocate nothing.

use nalgebra::Vector2;

use crate::task::TaskEval;

/// Evaluated tasks in priority levels (highest first), and the speed bound of the vehicle
/// they steer.
#[derive(Clone, Debug, PartialEq)]
pub struct Stack {
    evals: Vec<TaskEval>,
    /// End offset (exclusive) of every closed level, increasing; tasks after the last end form
    /// an open level.
    ends: Vec<usize>,
    speed_bound: f64,
    speed_centre: Vector2<f64>,
    motion: Vector2<f64>,
}

impl Default for Stack {
    fn default() -> Self {
        Self::new()
    }
}

impl Stack {
    /// An empty stack with no speed bound.
    pub fn new() -> Self {
        Self::with_capacity(0, 0)
    }

    /// An empty stack with room for `tasks` tasks in `levels` levels.
    pub fn with_capacity(tasks: usize, levels: usize) -> Self {
        Self {
            evals: Vec::with_capacity(tasks),
            ends: Vec::with_capacity(levels),
            speed_bound: f64::INFINITY,
            speed_centre: Vector2::zeros(),
            motion: Vector2::zeros(),
        }
    }

    /// A stack with each task in a level of its own, in the given order: strict priority
    /// among all of them.
    pub fn one_per_level(evals: &[TaskEval]) -> Self {
        let mut s = Self::with_capacity(evals.len(), evals.len());
        for e in evals {
            s.push(*e);
            s.end_level();
        }
        s
    }

    /// A stack with the given levels (empty levels are skipped).
    pub fn from_levels(levels: &[&[TaskEval]]) -> Self {
        let mut s = Self::new();
        for l in levels {
            for e in *l {
                s.push(*e);
            }
            s.end_level();
        }
        s
    }

    /// Removes every task and level (keeps the buffers and the speed bound).
    pub fn clear(&mut self) {
        self.evals.clear();
        self.ends.clear();
    }

    /// Adds a task to the open level.
    #[inline]
    pub fn push(&mut self, eval: TaskEval) {
        self.evals.push(eval);
    }

    /// The open level (the tasks pushed since the last [`end_level`](Self::end_level)), for
    /// sources that fill it directly.
    pub fn tasks_mut(&mut self) -> &mut Vec<TaskEval> {
        &mut self.evals
    }

    /// Closes the open level; does nothing if it is empty (a level with no task is no level).
    #[inline]
    pub fn end_level(&mut self) {
        let n = self.evals.len();
        if self.ends.last().copied().unwrap_or(0) < n {
            self.ends.push(n);
        }
    }

    /// The upper bound R on the composed speed (m/s; default ∞): the vehicle's own speed
    /// bound, so that the set-based levels are solved for a velocity it can fly. The composed
    /// velocity v keeps |v − c| ≤ R about the [`speed_centre`](Self::speed_centre) c.
    pub fn speed_bound(&self) -> f64 {
        self.speed_bound
    }

    /// The centre c of the speed bound's disc (m/s; default 0): a vehicle whose speed is
    /// bounded through the water, in a current V_c, flies the ground velocities
    /// |v − V_c| ≤ R.
    pub fn speed_centre(&self) -> Vector2<f64> {
        self.speed_centre
    }

    /// Sets the speed bound (m/s) about 0; NaN or a negative value means none (∞).
    pub fn set_speed_bound(&mut self, bound: f64) {
        self.speed_bound = speed_bound(bound);
        self.speed_centre = Vector2::zeros();
    }

    /// Sets the speed bound R (m/s) about `centre` (m/s): the composed velocity keeps
    /// |v − centre| ≤ R. NaN or a negative R means none (∞, and the centre is then 0); a
    /// non-finite centre counts as 0.
    ///
    /// ```
    /// use nalgebra::{Matrix2, Vector2};
    /// use towfleet_task::{Composer, ComposeOptions, Stack, TaskEval};
    /// // A velocity task asking for 2 m/s along x, for a vehicle of 1 m/s through the water in
    /// // a current of 0.5 m/s along y: the closest ground velocity it can fly.
    /// let mut stack = Stack::new();
    /// stack.push(TaskEval::velocity(Vector2::new(2.0, 0.0)));
    /// stack.set_speed_disc(Vector2::new(0.0, 0.5), 1.0);
    /// let v = Composer::new().compose(&stack, &ComposeOptions::default()).velocity;
    /// assert!(((v - Vector2::new(0.0, 0.5)).norm() - 1.0).abs() < 1e-12);
    /// ```
    pub fn set_speed_disc(&mut self, centre: Vector2<f64>, bound: f64) {
        self.speed_bound = speed_bound(bound);
        self.speed_centre =
            if self.speed_bound < f64::INFINITY && centre.x.is_finite() && centre.y.is_finite() {
                centre
            } else {
                Vector2::zeros()
            };
    }

    /// The motion hint m (m/s; default 0): see [`set_motion`](Self::set_motion).
    pub fn motion(&self) -> Vector2<f64> {
        self.motion
    }

    /// Sets the motion hint m (m/s): the vehicle's velocity now, for the composer's tie-break
    /// to keep the vehicle going round a centre the way it already goes (the sign of t·m,
    /// where it is above [`TIE_ZERO_RATIO`](crate::compose::TIE_ZERO_RATIO)·|candidate|; see
    /// the [`compose`](mod@crate::compose) module, "Tie-break"). Zero (the default) gives the
    /// stateless rule. Meant for vehicles that follow their command with a lag: the
    /// simulation sets it for marine vehicles only. A non-finite component counts as 0 (no
    /// hint). Unlike the tasks, it stays through [`clear`](Self::clear), as the speed bound
    /// does.
    ///
    /// ```
    /// use nalgebra::{Matrix2, Vector2};
    /// use towfleet_task::{Composer, ComposeOptions, Stack, TaskEval, TaskKind};
    /// // A vehicle on a wall's boundary, the wall towards +x (J = [−1, 0], b = 0: v_x ≤ 0), and
    /// // a goal almost straight through it: the tie-break slides along the wall.
    /// let wall = TaskEval {
    ///     jacobian: Matrix2::new(-1.0, 0.0, 0.0, 0.0),
    ///     rate: Vector2::new(0.0, 0.0),
    ///     kind: TaskKind::SetBased,
    ///     ..TaskEval::velocity(Vector2::zeros())
    /// };
    /// let goal = TaskEval::velocity(Vector2::new(1.0, 0.01));
    /// let compose = |motion: Vector2<f64>| {
    ///     let mut stack = Stack::from_levels(&[&[wall], &[goal]]);
    ///     stack.set_motion(motion);
    ///     Composer::new().compose(&stack, &ComposeOptions::default()).velocity
    /// };
    /// // Without a hint the goal's own (slight) sideways part decides: +y.
    /// assert!(compose(Vector2::zeros()).y > 0.0);
    /// // A vehicle already sliding towards −y goes on that way.
    /// assert!(compose(Vector2::new(0.0, -0.2)).y < 0.0);
    /// ```
    pub fn set_motion(&mut self, motion: Vector2<f64>) {
        self.motion = if motion.x.is_finite() && motion.y.is_finite() {
            motion
        } else {
            Vector2::zeros()
        };
    }

    /// Every task, highest level first.
    pub fn evals(&self) -> &[TaskEval] {
        &self.evals
    }

    /// Number of tasks.
    pub fn len(&self) -> usize {
        self.evals.len()
    }

    /// True without tasks.
    pub fn is_empty(&self) -> bool {
        self.evals.is_empty()
    }

    /// Number of levels (the open one counts if it has tasks).
    pub fn level_count(&self) -> usize {
        self.ends.len() + usize::from(self.open_start() < self.evals.len())
    }

    fn open_start(&self) -> usize {
        self.ends.last().copied().unwrap_or(0)
    }

    /// The index range of level `l` in [`evals`](Self::evals).
    pub fn level_range(&self, l: usize) -> core::ops::Range<usize> {
        let start = if l == 0 { 0 } else { self.ends[l - 1] };
        let end = self.ends.get(l).copied().unwrap_or(self.evals.len());
        start..end
    }

    /// The levels, highest first.
    pub fn levels(&self) -> impl Iterator<Item = &[TaskEval]> + '_ {
        (0..self.level_count()).map(move |l| &self.evals[self.level_range(l)])
    }
}

/// A speed bound as [`Stack::set_speed_bound`] takes it (m/s): NaN or a negative value is none
/// (∞).
#[inline]
pub(crate) fn speed_bound(bound: f64) -> f64 {
    if bound >= 0.0 { bound } else { f64::INFINITY }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_close_and_skip_empty() {
        let t = TaskEval::velocity(Vector2::new(1.0, 0.0));
        let mut s = Stack::new();
        s.end_level();
        s.push(t);
        s.push(t);
        s.end_level();
        s.end_level();
        s.push(t);
        assert_eq!(s.level_count(), 2);
        assert_eq!(s.level_range(0), 0..2);
        assert_eq!(s.level_range(1), 2..3);
        s.end_level();
        assert_eq!(s.level_count(), 2);
        assert_eq!(s.levels().map(<[_]>::len).collect::<Vec<_>>(), vec![2, 1]);
        s.clear();
        assert_eq!(s.level_count(), 0);
    }
}
