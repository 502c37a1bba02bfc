//! The task layer's error type.

/// Errors of the task layer. Numerical degeneracy (rank loss) is not an error: it is reported
/// in [`crate::Pinv`] and [`crate::Composition`]. These are for inputs that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// A matrix entry or vector component was NaN or infinite.
    #[error("non-finite {what} at row {row}, column {col}")]
    NonFinite {
        /// What held the value.
        what: &'static str,
        /// Row index.
        row: usize,
        /// Column index.
        col: usize,
    },
    /// faer's SVD did not converge.
    #[error("the SVD of a {rows} x {cols} matrix did not converge")]
    SvdNoConvergence {
        /// Rows of the matrix.
        rows: usize,
        /// Columns of the matrix.
        cols: usize,
    },
    /// An option is out of its domain (a negative or non-finite tolerance, say).
    #[error("{field} = {value}: {reason}")]
    InvalidOption {
        /// The option, e.g. `relative_tolerance`.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A composition method that the dynamic-size composer does not implement.
    #[error("method {method} is not available for dynamic-size stacks (use nsb or nsb-nested)")]
    UnsupportedMethod {
        /// The method's configuration name.
        method: &'static str,
    },
    /// A dynamic-size task's shapes do not fit the stack.
    #[error(
        "task {task}: Jacobian is {rows} x {cols} and reference has {rate_len} entries, stack has {dof} degrees of freedom"
    )]
    ShapeMismatch {
        /// Index of the task in the stack.
        task: usize,
        /// Jacobian rows.
        rows: usize,
        /// Jacobian columns.
        cols: usize,
        /// Length of the reference.
        rate_len: usize,
        /// Degrees of freedom of the stack.
        dof: usize,
    },
}
