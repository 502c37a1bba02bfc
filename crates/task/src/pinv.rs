//! Moore–Penrose and damped least-squares pseudoinverses that never divide by zero.
//!
//! The paper writes the pseudoinverse as J† = Jᵀ(JJᵀ)⁻¹ (eq. 32), which is undefined wherever J
//! loses rank (eq. 40: the vehicle at the obstacle centre gives J = 0). Here every pseudoinverse
//! comes from a singular value decomposition A = U Σ Vᵀ, and each singular value σᵢ is inverted
//! through a filter that is finite for every σᵢ ≥ 0:
//!
//! | [`Damping`] | filter f(σ) | where used |
//! |---|---|---|
//! | `None` | 1/σ if σ > τ, else 0, with τ = max(rtol·σ_max, atol) | default; exact Moore–Penrose |
//! | `Constant { lambda }` | σ / (σ² + λ²) | damped least squares |
//! | `Variable { epsilon, lambda_max }` | σ / (σ² + λ²), λ² = (1 − (σ_min/ε)²) λ_max² if σ_min < ε, else 0 | Chiaverini (1997) |
//!
//! A† = V f(Σ) Uᵀ. The result carries the numerical rank, the smallest and largest singular
//! values and the damping actually used, so rank loss is reported rather than hidden.
//!
//! Static sizes ([`pseudo_inverse`]) use a one-sided Jacobi SVD (Hestenes) written for
//! stack-allocated `SMatrix` inputs: no heap allocation, accurate to working precision for the
//! small matrices of per-vehicle tasks. Dynamic sizes ([`pseudo_inverse_dyn`]) use faer's SVD.

use nalgebra::SMatrix;

use crate::TaskError;

/// Default relative singular-value tolerance: σᵢ ≤ rtol·σ_max counts as zero (default 1e-9,
/// dimensionless). Chosen well above f64 round-off (≈ 2.2e-16 · size) so that a Jacobian that is
/// singular in exact arithmetic but perturbed by rounding is still reported as rank-deficient.
pub const DEFAULT_RELATIVE_TOLERANCE: f64 = 1e-9;

/// Default absolute singular-value floor: σᵢ ≤ atol counts as zero whatever σ_max is
/// (default 1e-12, in the units of the matrix entries).
pub const DEFAULT_ABSOLUTE_TOLERANCE: f64 = 1e-12;

/// Largest number of Jacobi sweeps (default 60). Convergence is quadratic; for the ≤ 6 × 6
/// matrices of per-vehicle tasks it takes 3–6 sweeps. The limit only guards the loop.
pub const MAX_JACOBI_SWEEPS: usize = 60;

/// Two columns count as orthogonal when |wₚ·w_q| ≤ JACOBI_ORTHOGONALITY·|wₚ||w_q|
/// (default 1e-15, dimensionless: a few units of f64 round-off).
pub const JACOBI_ORTHOGONALITY: f64 = 1e-15;

/// How small singular values are treated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// Exact Moore–Penrose pseudoinverse with the truncation tolerances of [`PinvOptions`].
    None,
    /// Damped least squares with constant damping λ (same units as the matrix entries).
    Constant {
        /// Damping factor λ ≥ 0.
        lambda: f64,
    },
    /// Chiaverini's variable damping: zero damping while σ_min ≥ ε, rising smoothly to
    /// λ_max as σ_min → 0.
    Variable {
        /// Size of the singular region ε > 0 (units of the matrix entries).
        epsilon: f64,
        /// Largest damping factor λ_max ≥ 0 (units of the matrix entries).
        lambda_max: f64,
    },
}

/// Options of a pseudoinverse computation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinvOptions {
    /// Relative truncation tolerance (default [`DEFAULT_RELATIVE_TOLERANCE`], dimensionless).
    pub relative_tolerance: f64,
    /// Absolute truncation floor (default [`DEFAULT_ABSOLUTE_TOLERANCE`], units of the entries).
    pub absolute_tolerance: f64,
    /// Damping of small singular values (default [`Damping::None`]).
    pub damping: Damping,
}

impl Default for PinvOptions {
    fn default() -> Self {
        Self {
            relative_tolerance: DEFAULT_RELATIVE_TOLERANCE,
            absolute_tolerance: DEFAULT_ABSOLUTE_TOLERANCE,
            damping: Damping::None,
        }
    }
}

impl PinvOptions {
    /// Validated options: the tolerances and damping factors are checked as by
    /// [`PinvOptions::validate`] (finite and ≥ 0, ε > 0), so a negative or non-finite one is a
    /// [`TaskError::InvalidOption`] naming it. Zero tolerances are valid: only the min(R, C)
    /// true singular values are ever inverted, so the result stays finite.
    ///
    /// ```
    /// use towfleet_task::pinv::{Damping, PinvOptions};
    /// let exact = PinvOptions::new(0.0, 0.0, Damping::None).unwrap();
    /// assert_eq!(exact.relative_tolerance, 0.0);
    /// assert!(PinvOptions::new(-1e-9, 0.0, Damping::None).is_err());
    /// assert!(PinvOptions::new(1e-9, f64::NAN, Damping::None).is_err());
    /// ```
    pub fn new(
        relative_tolerance: f64,
        absolute_tolerance: f64,
        damping: Damping,
    ) -> Result<Self, TaskError> {
        let opts = Self {
            relative_tolerance,
            absolute_tolerance,
            damping,
        };
        opts.validate()?;
        Ok(opts)
    }

    /// Options with the given damping and default tolerances.
    pub fn damped(damping: Damping) -> Self {
        Self {
            damping,
            ..Self::default()
        }
    }

    /// Checks that the tolerances and damping factors are finite and ≥ 0 (ε > 0 for the
    /// variable damping). Every computation here is total whatever the options (negative
    /// values are taken by magnitude, non-finite ones as 0), but a configuration that gives
    /// them is almost certainly a mistake: a loader should reject it with this.
    pub fn validate(&self) -> Result<(), TaskError> {
        let check = |field: &'static str, value: f64, positive: bool| {
            let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
            if ok {
                Ok(())
            } else {
                Err(TaskError::InvalidOption {
                    field,
                    value,
                    reason: if positive {
                        "must be a finite number > 0"
                    } else {
                        "must be a finite number ≥ 0"
                    },
                })
            }
        };
        check("relative_tolerance", self.relative_tolerance, false)?;
        check("absolute_tolerance", self.absolute_tolerance, false)?;
        match self.damping {
            Damping::None => Ok(()),
            Damping::Constant { lambda } => check("damping.lambda", lambda, false),
            Damping::Variable {
                epsilon,
                lambda_max,
            } => {
                check("damping.epsilon", epsilon, true)?;
                check("damping.lambda_max", lambda_max, false)
            }
        }
    }

    /// The truncation threshold τ = max(rtol·σ_max, atol) for a matrix whose largest singular
    /// value is `sigma_max`.
    pub fn threshold(&self, sigma_max: f64) -> f64 {
        (self.relative_tolerance.abs() * sigma_max).max(self.absolute_tolerance.abs())
    }

    /// The damping factor λ used for a matrix whose smallest singular value is `sigma_min`
    /// (0 for [`Damping::None`]). Never negative, never NaN for finite options.
    pub fn damping_factor(&self, sigma_min: f64) -> f64 {
        match self.damping {
            Damping::None => 0.0,
            Damping::Constant { lambda } => finite_or_zero(lambda.abs()),
            Damping::Variable {
                epsilon,
                lambda_max,
            } => {
                let eps = epsilon.abs();
                if eps > 0.0 && sigma_min < eps {
                    let ratio = sigma_min / eps;
                    let lambda2 = (1.0 - ratio * ratio) * lambda_max * lambda_max;
                    finite_or_zero(lambda2.max(0.0).sqrt())
                } else {
                    0.0
                }
            }
        }
    }

    /// The filtered inverse f(σ) of one singular value, given the threshold τ and damping λ.
    /// Finite for every σ ≥ 0; zero where σ is treated as zero.
    fn filter(sigma: f64, threshold: f64, lambda: f64) -> f64 {
        if lambda > 0.0 {
            let denom = sigma * sigma + lambda * lambda;
            if denom > 0.0 { sigma / denom } else { 0.0 }
        } else if sigma > threshold && sigma > 0.0 {
            1.0 / sigma
        } else {
            0.0
        }
    }
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

/// A pseudoinverse together with what the decomposition revealed about the matrix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinv<const R: usize, const C: usize> {
    /// The pseudoinverse, C × R for an R × C input.
    pub matrix: SMatrix<f64, C, R>,
    /// Numerical rank: singular values above the truncation threshold.
    pub rank: usize,
    /// Smallest of the min(R, C) singular values (0 for a rank-deficient matrix).
    pub sigma_min: f64,
    /// Largest singular value (the spectral norm).
    pub sigma_max: f64,
    /// Damping factor λ actually applied (0 without damping).
    pub damping: f64,
    /// False when the input had a non-finite entry; the pseudoinverse is then zero and the rank 0.
    pub input_finite: bool,
}

impl<const R: usize, const C: usize> Pinv<R, C> {
    /// True when the numerical rank is below min(R, C).
    pub fn is_rank_deficient(&self) -> bool {
        self.rank < R.min(C)
    }
}

/// The singular value decomposition of a small static matrix in the form A V = W, where V is
/// orthogonal and W has mutually orthogonal columns wⱼ = σⱼ uⱼ.
#[derive(Clone, Copy, Debug)]
pub struct SmallSvd<const R: usize, const C: usize> {
    /// Right singular vectors (columns), C × C orthogonal.
    pub v: SMatrix<f64, C, C>,
    /// A V: column j is σⱼ uⱼ.
    pub w: SMatrix<f64, R, C>,
    /// Singular value of column j (|wⱼ|), unsorted.
    pub sigma: [f64; C],
    /// Scale factor the input was divided by before the sweeps (max |aᵢⱼ|), undone in `w`/`sigma`.
    scale: f64,
    /// False when the input had a non-finite entry (then everything is zero).
    finite: bool,
}

impl<const R: usize, const C: usize> SmallSvd<R, C> {
    /// Decomposes `a` by one-sided Jacobi rotations. Total for every input: a zero or non-finite
    /// matrix gives all-zero singular values.
    pub fn new(a: &SMatrix<f64, R, C>) -> Self {
        let mut v = SMatrix::<f64, C, C>::identity();
        let finite = a.iter().all(|x| x.is_finite());
        let scale = if finite { a.amax() } else { 0.0 };
        if scale == 0.0 {
            return Self {
                v,
                w: SMatrix::zeros(),
                sigma: [0.0; C],
                scale: 0.0,
                finite,
            };
        }
        // Work on A / scale so that squared column norms cannot overflow or underflow badly.
        let mut w = a / scale;
        for _ in 0..MAX_JACOBI_SWEEPS {
            let mut rotated = false;
            for p in 0..C {
                for q in (p + 1)..C {
                    let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                    for i in 0..R {
                        let (wp, wq) = (w[(i, p)], w[(i, q)]);
                        alpha += wp * wp;
                        beta += wq * wq;
                        gamma += wp * wq;
                    }
                    if gamma == 0.0 || gamma.abs() <= JACOBI_ORTHOGONALITY * (alpha * beta).sqrt() {
                        continue;
                    }
                    rotated = true;
                    let zeta = (beta - alpha) / (2.0 * gamma);
                    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                    let c = 1.0 / (1.0 + t * t).sqrt();
                    let s = c * t;
                    for i in 0..R {
                        let (wp, wq) = (w[(i, p)], w[(i, q)]);
                        w[(i, p)] = c * wp - s * wq;
                        w[(i, q)] = s * wp + c * wq;
                    }
                    for i in 0..C {
                        let (vp, vq) = (v[(i, p)], v[(i, q)]);
                        v[(i, p)] = c * vp - s * vq;
                        v[(i, q)] = s * vp + c * vq;
                    }
                }
            }
            if !rotated {
                break;
            }
        }
        let mut sigma = [0.0; C];
        for (j, s) in sigma.iter_mut().enumerate() {
            *s = w.column(j).norm() * scale;
        }
        Self {
            v,
            w: w * scale,
            sigma,
            scale,
            finite,
        }
    }

    /// Largest singular value.
    pub fn sigma_max(&self) -> f64 {
        self.sigma.iter().copied().fold(0.0, f64::max)
    }

    /// Smallest of the min(R, C) largest singular values (the C − R extra columns of a wide
    /// matrix are zero in exact arithmetic and are not singular values).
    pub fn sigma_min(&self) -> f64 {
        let mut sorted = self.sigma;
        sorted.sort_unstable_by(|a, b| b.total_cmp(a));
        let k = R.min(C);
        if k == 0 { 0.0 } else { sorted[k - 1] }
    }

    /// Number of singular values above `threshold`.
    pub fn rank(&self, threshold: f64) -> usize {
        // Only min(R, C) of the C columns can be non-zero.
        let mut sorted = self.sigma;
        sorted.sort_unstable_by(|a, b| b.total_cmp(a));
        sorted
            .iter()
            .take(R.min(C))
            .filter(|&&s| s > threshold && s > 0.0)
            .count()
    }

    /// Which columns hold the min(R, C) true singular values: the largest ones (ties by
    /// index). The other C − R columns of a wide matrix are zero in exact arithmetic; in
    /// floating point they come out tiny (10⁻¹⁵⁵ has been seen) and must never be inverted,
    /// whatever the tolerances.
    fn true_columns(&self) -> [bool; C] {
        let mut keep = [true; C];
        if C > R {
            let mut order = [0usize; C];
            for (j, o) in order.iter_mut().enumerate() {
                *o = j;
            }
            order.sort_by(|&a, &b| self.sigma[b].total_cmp(&self.sigma[a]).then(a.cmp(&b)));
            for &j in &order[R..] {
                keep[j] = false;
            }
        }
        keep
    }

    /// The pseudoinverse under `opts`, with its rank report.
    pub fn pinv(&self, opts: &PinvOptions) -> Pinv<R, C> {
        self.pinv_above(opts.threshold(self.sigma_max()), opts)
    }

    /// The pseudoinverse with an explicit truncation threshold (used for projected Jacobians
    /// J·N, whose threshold must be relative to J), damping from `opts`.
    pub fn pinv_above(&self, threshold: f64, opts: &PinvOptions) -> Pinv<R, C> {
        let sigma_max = self.sigma_max();
        let sigma_min = self.sigma_min();
        let lambda = opts.damping_factor(sigma_min);
        let mut matrix = SMatrix::<f64, C, R>::zeros();
        let keep = self.true_columns();
        if self.scale > 0.0 {
            for j in (0..C).filter(|&j| keep[j]) {
                let s = self.sigma[j];
                let f = PinvOptions::filter(s, threshold, lambda);
                if f == 0.0 || s == 0.0 {
                    continue;
                }
                // f(σ) vⱼ uⱼᵀ with uⱼ = wⱼ/σⱼ.
                let g = f / s;
                for r in 0..C {
                    let vr = self.v[(r, j)] * g;
                    for c in 0..R {
                        matrix[(r, c)] += vr * self.w[(c, j)];
                    }
                }
            }
        }
        Pinv {
            matrix,
            rank: self.rank(threshold),
            sigma_min,
            sigma_max,
            damping: lambda,
            input_finite: self.finite,
        }
    }

    /// The orthogonal projector onto the row space of A, Σ_{σⱼ > τ} vⱼ vⱼᵀ (= A†A without
    /// damping). Built from V alone, so it is well conditioned however small the kept σⱼ are.
    pub fn row_space_projector(&self, opts: &PinvOptions) -> SMatrix<f64, C, C> {
        self.row_space_projector_above(opts.threshold(self.sigma_max()))
    }

    /// The projector Σ_{σⱼ > threshold} vⱼ vⱼᵀ for an explicit threshold (used when the
    /// matrix is a projection J·N and the threshold must be relative to J, not to J·N).
    pub fn row_space_projector_above(&self, threshold: f64) -> SMatrix<f64, C, C> {
        let mut p = SMatrix::<f64, C, C>::zeros();
        let keep = self.true_columns();
        for j in (0..C).filter(|&j| keep[j]) {
            if self.sigma[j] > threshold && self.sigma[j] > 0.0 {
                let vj = self.v.column(j);
                p += vj * vj.transpose();
            }
        }
        p
    }
}

/// Pseudoinverse of a small static matrix (no heap allocation). Total: every finite input gives
/// a finite result; a non-finite input gives zero with `input_finite = false`.
///
/// # Example
/// ```
/// use nalgebra::Matrix1x2;
/// use towfleet_task::pinv::{pseudo_inverse, PinvOptions};
/// // Eq. 39 at η − P0 = (3, 4): J = r̂ᵀ = [0.6, 0.8], J† = r̂.
/// let j = Matrix1x2::new(0.6, 0.8);
/// let p = pseudo_inverse(&j, &PinvOptions::default());
/// assert_eq!(p.rank, 1);
/// assert!((p.matrix[(0, 0)] - 0.6).abs() < 1e-15 && (p.matrix[(1, 0)] - 0.8).abs() < 1e-15);
/// // At the obstacle centre J = 0 (eq. 40): no division by zero, rank 0.
/// let z = pseudo_inverse(&Matrix1x2::zeros(), &PinvOptions::default());
/// assert_eq!(z.rank, 0);
/// assert_eq!(z.matrix, nalgebra::Matrix2x1::zeros());
/// ```
pub fn pseudo_inverse<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    opts: &PinvOptions,
) -> Pinv<R, C> {
    SmallSvd::new(a).pinv(opts)
}

/// Null-space projector N = I − A†A of a small static matrix (eq. 34, 42), with A†A taken as
/// the orthogonal projector onto the numerical row space (undamped, truncated at τ).
pub fn null_space_projector<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    opts: &PinvOptions,
) -> SMatrix<f64, C, C> {
    SMatrix::<f64, C, C>::identity() - SmallSvd::new(a).row_space_projector(opts)
}

/// Null-space projector N = I − A†A (n × n) of a dynamic-size m × n matrix, through faer's SVD
/// with the truncation of [`pseudo_inverse_dyn`] (undamped): N = I − Σ_{σⱼ > τ} vⱼvⱼᵀ.
/// Returns N and the numerical rank. Errors as [`pseudo_inverse_dyn`].
///
/// # Example
/// ```
/// use towfleet_task::faer::Mat;
/// use towfleet_task::pinv::{PinvOptions, null_space_projector_dyn};
/// // Two vehicles (4 DOF) keeping their x difference: J = [1, 0, −1, 0].
/// let j = Mat::from_fn(1, 4, |_, c| [1.0, 0.0, -1.0, 0.0][c]);
/// let (n, rank) = null_space_projector_dyn(j.as_ref(), &PinvOptions::default()).unwrap();
/// assert_eq!(rank, 1);
/// // J N = 0, and moving both vehicles together along x is in the null space.
/// let both = Mat::from_fn(4, 1, |r, _| [1.0, 0.0, 1.0, 0.0][r]);
/// assert!(((&n * &both) - &both).norm_max() < 1e-15);
/// assert!((&j * &n).norm_max() < 1e-15);
/// ```
pub fn null_space_projector_dyn(
    a: faer::MatRef<'_, f64>,
    opts: &PinvOptions,
) -> Result<(faer::Mat<f64>, usize), TaskError> {
    let (m, n) = (a.nrows(), a.ncols());
    check_finite_dyn(a)?;
    let mut out = faer::Mat::<f64>::identity(n, n);
    let k = m.min(n);
    if k == 0 {
        return Ok((out, 0));
    }
    let svd = a
        .thin_svd()
        .map_err(|_| TaskError::SvdNoConvergence { rows: m, cols: n })?;
    let s = svd.S().column_vector();
    let v = svd.V();
    let threshold = opts.threshold(s[0].max(0.0));
    let mut rank = 0;
    for j in 0..k {
        let sj = s[j].max(0.0);
        if sj > threshold && sj > 0.0 {
            rank += 1;
            for c in 0..n {
                let vc = v[(c, j)];
                for r in 0..n {
                    out[(r, c)] -= v[(r, j)] * vc;
                }
            }
        }
    }
    Ok((out, rank))
}

fn check_finite_dyn(a: faer::MatRef<'_, f64>) -> Result<(), TaskError> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            if !a[(i, j)].is_finite() {
                return Err(TaskError::NonFinite {
                    what: "matrix entry",
                    row: i,
                    col: j,
                });
            }
        }
    }
    Ok(())
}

/// A pseudoinverse of a dynamic-size matrix, with its rank report.
#[derive(Clone, Debug)]
pub struct DynPinv {
    /// The pseudoinverse, n × m for an m × n input.
    pub matrix: faer::Mat<f64>,
    /// Numerical rank.
    pub rank: usize,
    /// Smallest of the min(m, n) singular values.
    pub sigma_min: f64,
    /// Largest singular value.
    pub sigma_max: f64,
    /// Damping factor applied.
    pub damping: f64,
}

/// Pseudoinverse of a dynamic-size matrix through faer's SVD, with the same filters as
/// [`pseudo_inverse`]. Errors on a non-finite input or if the SVD does not converge.
pub fn pseudo_inverse_dyn(
    a: faer::MatRef<'_, f64>,
    opts: &PinvOptions,
) -> Result<DynPinv, TaskError> {
    let (m, n) = (a.nrows(), a.ncols());
    check_finite_dyn(a)?;
    let k = m.min(n);
    if k == 0 {
        return Ok(DynPinv {
            matrix: faer::Mat::zeros(n, m),
            rank: 0,
            sigma_min: 0.0,
            sigma_max: 0.0,
            damping: 0.0,
        });
    }
    let svd = a
        .thin_svd()
        .map_err(|_| TaskError::SvdNoConvergence { rows: m, cols: n })?;
    let s = svd.S().column_vector();
    let (u, v) = (svd.U(), svd.V());
    let sigma_max = s[0].max(0.0);
    let sigma_min = s[k - 1].max(0.0);
    let threshold = opts.threshold(sigma_max);
    let lambda = opts.damping_factor(sigma_min);
    let mut out = faer::Mat::<f64>::zeros(n, m);
    let mut rank = 0;
    for j in 0..k {
        let sj = s[j].max(0.0);
        if sj > threshold && sj > 0.0 {
            rank += 1;
        }
        let f = PinvOptions::filter(sj, threshold, lambda);
        if f == 0.0 {
            continue;
        }
        for c in 0..m {
            let uc = u[(c, j)] * f;
            for r in 0..n {
                out[(r, c)] += v[(r, j)] * uc;
            }
        }
    }
    Ok(DynPinv {
        matrix: out,
        rank,
        sigma_min,
        sigma_max,
        damping: lambda,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix2x3, Matrix3};

    fn close<const R: usize, const C: usize>(
        a: &SMatrix<f64, R, C>,
        b: &SMatrix<f64, R, C>,
        tol: f64,
    ) {
        assert!((a - b).amax() <= tol, "{a} != {b}");
    }

    #[test]
    fn diagonal_rank_deficient_exact() {
        let j = Matrix2::new(2.0, 0.0, 0.0, 0.0);
        let p = pseudo_inverse(&j, &PinvOptions::default());
        close(&p.matrix, &Matrix2::new(0.5, 0.0, 0.0, 0.0), 1e-15);
        assert_eq!(p.rank, 1);
        assert_eq!(p.sigma_min, 0.0);
        assert!(p.is_rank_deficient());
    }

    #[test]
    fn constant_damping_known_answer() {
        // diag(1, 0), λ = 0.5: f(1) = 1/(1 + 0.25) = 0.8, f(0) = 0.
        let j = Matrix2::new(1.0, 0.0, 0.0, 0.0);
        let p = pseudo_inverse(&j, &PinvOptions::damped(Damping::Constant { lambda: 0.5 }));
        close(&p.matrix, &Matrix2::new(0.8, 0.0, 0.0, 0.0), 1e-15);
        assert_eq!(p.damping, 0.5);
    }

    #[test]
    fn variable_damping_known_answers() {
        let opts = PinvOptions::damped(Damping::Variable {
            epsilon: 0.1,
            lambda_max: 0.5,
        });
        // σ_min = 0 < ε: λ² = λ_max² = 0.25.
        let p = pseudo_inverse(&Matrix2::new(1.0, 0.0, 0.0, 0.0), &opts);
        close(&p.matrix, &Matrix2::new(0.8, 0.0, 0.0, 0.0), 1e-15);
        // σ_min = 0.05: λ² = (1 − 0.25)·0.25 = 0.1875.
        let p = pseudo_inverse(&Matrix2::new(1.0, 0.0, 0.0, 0.05), &opts);
        close(
            &p.matrix,
            &Matrix2::new(1.0 / 1.1875, 0.0, 0.0, 0.05 / (0.0025 + 0.1875)),
            1e-14,
        );
        // σ_min = 0.2 ≥ ε: no damping at all, the exact inverse.
        let p = pseudo_inverse(&Matrix2::new(1.0, 0.0, 0.0, 0.2), &opts);
        close(&p.matrix, &Matrix2::new(1.0, 0.0, 0.0, 5.0), 1e-14);
        assert_eq!(p.damping, 0.0);
    }

    #[test]
    fn rank_one_outer_product() {
        // A = a bᵀ with a = (1, 2), b = (3, 4, 0): A† = b aᵀ / (|a|²|b|²).
        let a = nalgebra::Vector2::new(1.0, 2.0);
        let b = nalgebra::Vector3::new(3.0, 4.0, 0.0);
        let m: Matrix2x3<f64> = a * b.transpose();
        let p = pseudo_inverse(&m, &PinvOptions::default());
        let expected = b * a.transpose() / (5.0 * 25.0);
        close(&p.matrix, &expected, 1e-15);
        assert_eq!(p.rank, 1);
    }

    #[test]
    fn non_finite_is_zero_and_flagged() {
        let m = Matrix3::new(1.0, f64::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let p = pseudo_inverse(&m, &PinvOptions::default());
        assert!(!p.input_finite);
        assert_eq!(p.rank, 0);
        assert_eq!(p.matrix, Matrix3::zeros());
    }

    #[test]
    fn huge_and_tiny_entries_stay_finite() {
        let m = Matrix2::new(1e300, 1e-300, 0.0, 1e-300);
        let p = pseudo_inverse(&m, &PinvOptions::default());
        assert!(p.matrix.iter().all(|x| x.is_finite()));
        assert_eq!(p.rank, 1);
    }

    #[test]
    fn dynamic_matches_static() {
        let m = Matrix2x3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.1);
        let s = pseudo_inverse(&m, &PinvOptions::default());
        let dm = faer::Mat::from_fn(2, 3, |i, j| m[(i, j)]);
        let d = pseudo_inverse_dyn(dm.as_ref(), &PinvOptions::default()).expect("finite");
        assert_eq!(d.rank, s.rank);
        for i in 0..3 {
            for j in 0..2 {
                assert!((d.matrix[(i, j)] - s.matrix[(i, j)]).abs() < 1e-10);
            }
        }
        assert!((d.sigma_min - s.sigma_min).abs() < 1e-12);
    }

    #[test]
    fn dynamic_rejects_nan() {
        let dm = faer::Mat::from_fn(2, 2, |i, j| if i == j { f64::NAN } else { 0.0 });
        assert!(matches!(
            pseudo_inverse_dyn(dm.as_ref(), &PinvOptions::default()),
            Err(TaskError::NonFinite { .. })
        ));
    }
}
