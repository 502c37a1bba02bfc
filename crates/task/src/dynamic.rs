//! A dynamic-size priority stack through faer, for tasks whose size is known only at run time
//! (for example a task spanning several vehicles, whose Jacobian has 2·vehicles columns).
//!
//! Same mathematics as [`crate::compose()`]'s exact and nested forms, on faer matrices. The
//! composer owns its projector and velocity buffers (allocated once in [`DynComposer::new`]);
//! each pseudoinverse still allocates its result, so this path is for planners' own stacks, not
//! for the simulation's per-vehicle hot loop (which uses the static path).

use faer::{Col, Mat, MatRef};

use crate::TaskError;
use crate::compose::Method;
use crate::pinv::{PinvOptions, pseudo_inverse_dyn};

/// One dynamic-size task: J (m × n), reference σ̇_d + Λσ̃ (m), activation a ∈ [0, 1].
#[derive(Clone, Copy, Debug)]
pub struct DynTask<'a> {
    /// Jacobian, m × n.
    pub jacobian: MatRef<'a, f64>,
    /// Reference σ̇_d + Λσ̃, length m.
    pub rate: &'a [f64],
    /// Activation a ∈ [0, 1].
    pub activation: f64,
}

/// Result of a dynamic composition.
#[derive(Clone, Debug, PartialEq)]
pub struct DynComposition {
    /// Rank of the augmented Jacobian of the active tasks.
    pub rank: usize,
    /// True when an active task lost rank against the tasks above it.
    pub rank_loss: bool,
}

/// Composes dynamic-size stacks over n degrees of freedom.
#[derive(Clone, Debug)]
pub struct DynComposer {
    n: usize,
    projector: Mat<f64>,
    velocity: Col<f64>,
    opts: PinvOptions,
}

impl DynComposer {
    /// A composer over `dof` degrees of freedom.
    pub fn new(dof: usize, opts: PinvOptions) -> Self {
        Self {
            n: dof,
            projector: Mat::identity(dof, dof),
            velocity: Col::zeros(dof),
            opts,
        }
    }

    /// The composed velocity of the last [`compose`](Self::compose) call.
    pub fn velocity(&self) -> &Col<f64> {
        &self.velocity
    }

    /// The augmented null-space projector after the last composition (exact method).
    pub fn projector(&self) -> MatRef<'_, f64> {
        self.projector.as_ref()
    }

    /// Composes `tasks` (highest priority first) with [`Method::Exact`] or [`Method::Nested`];
    /// weighted-sum and layered arbitration are not implemented for dynamic stacks and give
    /// [`TaskError::UnsupportedMethod`].
    pub fn compose(
        &mut self,
        tasks: &[DynTask<'_>],
        method: Method,
    ) -> Result<DynComposition, TaskError> {
        if !matches!(method, Method::Exact | Method::Nested) {
            return Err(TaskError::UnsupportedMethod {
                method: method.name(),
            });
        }
        let n = self.n;
        for (i, t) in tasks.iter().enumerate() {
            if t.jacobian.ncols() != n || t.jacobian.nrows() != t.rate.len() {
                return Err(TaskError::ShapeMismatch {
                    task: i,
                    rows: t.jacobian.nrows(),
                    cols: t.jacobian.ncols(),
                    rate_len: t.rate.len(),
                    dof: n,
                });
            }
        }
        self.projector = Mat::identity(n, n);
        self.velocity = Col::zeros(n);
        let mut rank = 0;
        let mut rank_loss = false;
        let mut own: Vec<Col<f64>> = Vec::with_capacity(tasks.len());
        for t in tasks {
            let a = t.activation.clamp(0.0, 1.0);
            let p = pseudo_inverse_dyn(t.jacobian, &self.opts)?;
            let rate = Col::from_fn(t.rate.len(), |i| t.rate[i]);
            own.push(&p.matrix * &rate * a);
            let jp = t.jacobian * &self.projector;
            let pj = pseudo_inverse_dyn(jp.as_ref(), &self.opts)?;
            if pj.rank < p.rank {
                rank_loss = true;
            }
            rank += pj.rank;
            if method != Method::Nested
                && let Some(v) = own.last()
            {
                self.velocity += &self.projector * v;
            }
            let removed = &pj.matrix * &jp * a;
            self.projector = &self.projector - removed;
        }
        if method == Method::Nested {
            let mut acc = Col::<f64>::zeros(n);
            for (t, v) in tasks.iter().zip(own.iter()).rev() {
                let a = t.activation.clamp(0.0, 1.0);
                let p = pseudo_inverse_dyn(t.jacobian, &self.opts)?;
                let jj = &p.matrix * t.jacobian * a;
                acc = v + &acc - jj * &acc;
            }
            self.velocity = acc;
        }
        Ok(DynComposition { rank, rank_loss })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_vehicle_stack_keeps_priority() {
        // 4 DOF: two planar vehicles. Task 1: keep x₁ − x₂ = 0 rate (1 row). Task 2: move both +x.
        let j1 = Mat::from_fn(1, 4, |_, j| [1.0, 0.0, -1.0, 0.0][j]);
        let j2 = Mat::<f64>::identity(4, 4);
        let r1 = [0.0];
        let r2 = [1.0, 0.0, 0.0, 0.0];
        let mut c = DynComposer::new(4, PinvOptions::default());
        let out = c
            .compose(
                &[
                    DynTask {
                        jacobian: j1.as_ref(),
                        rate: &r1,
                        activation: 1.0,
                    },
                    DynTask {
                        jacobian: j2.as_ref(),
                        rate: &r2,
                        activation: 1.0,
                    },
                ],
                Method::Exact,
            )
            .expect("shapes fit");
        let v = c.velocity();
        // Task 1 held: ẋ₁ − ẋ₂ = 0; task 2 partly: both move +0.5.
        assert!((v[0] - v[2]).abs() < 1e-14);
        assert!((v[0] - 0.5).abs() < 1e-14 && v[1].abs() < 1e-14);
        assert_eq!(out.rank, 4);
        assert!(out.rank_loss);
    }

    #[test]
    fn arbitration_methods_are_refused() {
        let j = Mat::<f64>::identity(2, 2);
        let mut c = DynComposer::new(2, PinvOptions::default());
        for m in [Method::WeightedSum, Method::Layered] {
            let err = c.compose(
                &[DynTask {
                    jacobian: j.as_ref(),
                    rate: &[1.0, 0.0],
                    activation: 1.0,
                }],
                m,
            );
            assert!(
                matches!(err, Err(TaskError::UnsupportedMethod { .. })),
                "{m:?}"
            );
        }
    }

    #[test]
    fn nested_and_exact_differ_as_the_static_path() {
        // The static counter-example of compose.rs: task 3 disturbs task 2 in the nested form.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let j1 = Mat::from_fn(1, 2, |_, c| [1.0, 0.0][c]);
        let j2 = Mat::from_fn(1, 2, |_, c| [s, s][c]);
        let j3 = Mat::<f64>::identity(2, 2);
        let tasks = [
            DynTask {
                jacobian: j1.as_ref(),
                rate: &[0.0],
                activation: 1.0,
            },
            DynTask {
                jacobian: j2.as_ref(),
                rate: &[0.0],
                activation: 1.0,
            },
            DynTask {
                jacobian: j3.as_ref(),
                rate: &[0.0, 1.0],
                activation: 1.0,
            },
        ];
        let mut c = DynComposer::new(2, PinvOptions::default());
        c.compose(&tasks, Method::Nested).expect("shapes fit");
        let nested = (c.velocity()[0], c.velocity()[1]);
        c.compose(&tasks, Method::Exact).expect("shapes fit");
        let exact = (c.velocity()[0], c.velocity()[1]);
        assert!(
            (s * nested.0 + s * nested.1 - 0.5 * s).abs() < 1e-15,
            "{nested:?}"
        );
        assert!(exact.0.abs() < 1e-15 && exact.1.abs() < 1e-15, "{exact:?}");
    }

    #[test]
    fn shape_mismatch_is_reported() {
        let j = Mat::<f64>::identity(2, 3);
        let mut c = DynComposer::new(4, PinvOptions::default());
        let err = c.compose(
            &[DynTask {
                jacobian: j.as_ref(),
                rate: &[0.0, 0.0],
                activation: 1.0,
            }],
            Method::Exact,
        );
        assert!(matches!(err, Err(TaskError::ShapeMismatch { task: 0, .. })));
    }
}
