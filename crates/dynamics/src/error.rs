//! The crate's single error type, [`DynamicsError`].
//!
//! `Result` is for bad input (an invalid parameter, an unknown preset name) and for an adaptive
//! integration that cannot continue; numerical degeneracy inside a fixed step is never an error
//! and never a panic (see [`crate::Vehicle::is_finite`]).

/// The names a [`crate::Preset`] can be parsed from, in declaration order.
pub const PRESET_NAMES: &[&str] = &["cybership2", "small_auv", "towfish", "paper_default"];

/// Errors of the dynamics layer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DynamicsError {
    /// A parameter is out of its valid range or not finite.
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter's path, e.g. `"m11"`, `"limits.u_max"`, `"d_vv"` (the quadratic sway
        /// damping, `quadratic[1]`).
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// Why it was rejected, e.g. `"must be positive"`.
        reason: &'static str,
    },
    /// A preset name that is not one of [`PRESET_NAMES`].
    #[error("unknown vehicle preset `{name}`; valid names are: {}", valid.join(", "))]
    UnknownPreset {
        /// The name that was given.
        name: String,
        /// The valid names.
        valid: &'static [&'static str],
    },
    /// The adaptive integrator needed a step smaller than its `h_min`.
    #[error("step size underflow at t = {t} s: h = {h} s < h_min = {h_min} s")]
    StepSizeUnderflow {
        /// Time reached (s).
        t: f64,
        /// Step size the error control asked for (s).
        h: f64,
        /// The configured minimum step (s).
        h_min: f64,
    },
    /// The adaptive integrator used its whole step budget before reaching the end time.
    #[error("step budget of {max_steps} exhausted at t = {t} s")]
    TooManySteps {
        /// Time reached (s).
        t: f64,
        /// The configured budget.
        max_steps: usize,
    },
    /// The state or its derivative became non-finite.
    #[error("non-finite state at t = {t} s")]
    NonFiniteState {
        /// Time at which the non-finite value appeared (s).
        t: f64,
    },
    /// An iterative solve (Newton) did not converge.
    #[error("{what} did not converge after {iterations} iterations (residual {residual})")]
    NoConvergence {
        /// What was being solved.
        what: &'static str,
        /// Iterations performed.
        iterations: usize,
        /// Final residual norm.
        residual: f64,
    },
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<(), DynamicsError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(DynamicsError::InvalidParameter {
            field,
            value,
            reason: "must be positive",
        })
    }
}

/// Check that `value` is finite and non-negative.
pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<(), DynamicsError> {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(DynamicsError::InvalidParameter {
            field,
            value,
            reason: "must be non-negative",
        })
    }
}

/// Check that `value` is finite.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<(), DynamicsError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(DynamicsError::InvalidParameter {
            field,
            value,
            reason: "must be finite",
        })
    }
}
