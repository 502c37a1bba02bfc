//! Formation potentials `P_k(z_k)` and their gradients `ψ_k = ∇P_k` (eq. 28) behind the
//! [`Potential`] trait, with the built-ins [`DisplacementPotential`], [`DistancePotential`] and the
//! speed-bounding wrapper [`BoundedPotential`].

use nalgebra::SVector;

use crate::{Formation, Graph, GraphError, LinkId};

/// A per-link formation potential `P_k(z_k) ≥ 0` and its gradient `ψ_k(z_k) = ∇P_k(z_k)`.
///
/// This is the graph layer's extension point: a planner implements [`Potential::psi`] and
/// [`Potential::value`] for its own target sets. Both are called once per link per evaluation,
/// must not allocate, and must not panic for any `link` (return zero for a link they have no
/// parameters for; [`Potential::check`] is where a size mismatch becomes an error).
///
/// Passivity (eq. 28-29): if `ψ_k = ∇P_k` with `P_k ≥ 0`, then along any trajectory
/// `∫ ψ_kᵀ ż_k dt = P_k(z_k(T)) − P_k(z_k(0)) ≥ −P_k(z_k(0))`, i.e. the map `ż_k ↦ ψ_k` is
/// passive with storage `P_k`; that is what closes the loop of the paper's Figure 5.
pub trait Potential<const P: usize> {
    /// `ψ_k(z_k) = ∇P_k(z_k)` for link `link`.
    fn psi(&self, link: LinkId, z: &SVector<f64, P>) -> SVector<f64, P>;

    /// `P_k(z_k) ≥ 0` for link `link`.
    fn value(&self, link: LinkId, z: &SVector<f64, P>) -> f64;

    /// Checks that this potential has parameters for a graph with `links` links and that its
    /// parameters are valid. Called once per [`Graph::formation_feedback`]; keep it `O(1)`.
    ///
    /// # Errors
    /// Whatever is wrong, typically [`GraphError::LengthMismatch`]. The default accepts anything.
    fn check(&self, links: usize) -> Result<(), GraphError> {
        let _ = links;
        Ok(())
    }
}

impl<const P: usize, T: Potential<P> + ?Sized> Potential<P> for &T {
    fn psi(&self, link: LinkId, z: &SVector<f64, P>) -> SVector<f64, P> {
        (**self).psi(link, z)
    }
    fn value(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        (**self).value(link, z)
    }
    fn check(&self, links: usize) -> Result<(), GraphError> {
        (**self).check(links)
    }
}

impl<const P: usize, T: Potential<P> + ?Sized> Potential<P> for Box<T> {
    fn psi(&self, link: LinkId, z: &SVector<f64, P>) -> SVector<f64, P> {
        (**self).psi(link, z)
    }
    fn value(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        (**self).value(link, z)
    }
    fn check(&self, links: usize) -> Result<(), GraphError> {
        (**self).check(links)
    }
}

fn check_gain(name: &'static str, gain: f64) -> Result<(), GraphError> {
    if gain.is_finite() && gain >= 0.0 {
        Ok(())
    } else {
        Err(GraphError::InvalidParameter {
            name,
            value: gain,
            requirement: "finite and >= 0",
        })
    }
}

fn check_count(what: &'static str, found: usize, expected: usize) -> Result<(), GraphError> {
    if found == expected {
        Ok(())
    } else {
        Err(GraphError::LengthMismatch {
            what,
            expected,
            found,
        })
    }
}

/// Displacement-based target set `A_k = {z_k^d}`:
/// `P_k = K/2 |z_k − z_k^d|²`, `ψ_k = K (z_k − z_k^d)`.
///
/// With `z^d = (Dᵀ ⊗ I_p) X^f` (see [`Formation::desired_displacements`]) the closed loop is
/// `ẋ = −K (L ⊗ I_p)(x − X^f) + v`: a linear consensus on `x − X^f` that converges for any
/// connected graph, with rate `K λ2`. It controls the shape *and* its orientation, so the
/// vehicles need a common heading reference.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplacementPotential<const P: usize> {
    /// Desired displacement `z_k^d` per link (unit of `x`, m).
    pub desired: Vec<SVector<f64, P>>,
    /// Gain `K ≥ 0` (no default; unit 1/s when `x` is a position and `u` a velocity).
    pub gain: f64,
}

impl<const P: usize> DisplacementPotential<P> {
    /// A displacement potential with the given per-link targets and gain.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] for a negative or non-finite gain,
    /// [`GraphError::NonFinite`] for a non-finite target.
    pub fn new(desired: Vec<SVector<f64, P>>, gain: f64) -> Result<Self, GraphError> {
        check_gain("gain", gain)?;
        if let Some(index) = desired
            .iter()
            .position(|d| !d.iter().all(|v| v.is_finite()))
        {
            return Err(GraphError::NonFinite {
                what: "desired displacements",
                index,
            });
        }
        Ok(Self { desired, gain })
    }

    /// Targets `z^d = (Dᵀ ⊗ I_p) X^f` of `formation` on graph `g`, gain `gain`.
    ///
    /// # Errors
    /// As [`Formation::desired_displacements`] and [`DisplacementPotential::new`].
    pub fn from_formation(
        formation: &Formation<P>,
        g: &Graph,
        gain: f64,
    ) -> Result<Self, GraphError> {
        Self::new(formation.desired_displacements(g)?, gain)
    }
}

impl<const P: usize> Potential<P> for DisplacementPotential<P> {
    fn psi(&self, link: LinkId, z: &SVector<f64, P>) -> SVector<f64, P> {
        match self.desired.get(link.0) {
            Some(d) => (z - d) * self.gain,
            None => SVector::zeros(),
        }
    }
    fn value(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        match self.desired.get(link.0) {
            Some(d) => 0.5 * self.gain * (z - d).norm_squared(),
            None => 0.0,
        }
    }
    fn check(&self, links: usize) -> Result<(), GraphError> {
        check_gain("gain", self.gain)?;
        check_count("desired displacements", self.desired.len(), links)
    }
}

/// Distance-based target set `A_k = {z : |z| = d_k}`:
/// `P_k = g (|z_k|² − d_k²)² / 4`, `ψ_k = g (|z_k|² − d_k²) z_k`.
///
/// Rotation-invariant (no heading reference needed), but the shape is only fixed if the graph
/// is infinitesimally rigid ([`crate::is_infinitesimally_rigid_2d`]), and even then the
/// formation may converge to a *flipped* (reflected) or otherwise incorrect equilibrium from
/// some initial conditions; inconsistent distances (no placement realises them all) make it
/// drift or rotate steadily instead of converging. `z_k = 0` is an unstable equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct DistancePotential {
    /// Desired distance `d_k ≥ 0` per link (m).
    pub desired: Vec<f64>,
    /// Gain `g ≥ 0` (no default; unit 1/(m² s) when `x` is a position and `u` a velocity).
    pub gain: f64,
}

impl DistancePotential {
    /// A distance potential with the given per-link distances and gain.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] for a bad gain, [`GraphError::NonFinite`] for a
    /// non-finite or negative distance.
    pub fn new(desired: Vec<f64>, gain: f64) -> Result<Self, GraphError> {
        check_gain("gain", gain)?;
        if let Some(index) = desired.iter().position(|d| !(d.is_finite() && *d >= 0.0)) {
            return Err(GraphError::NonFinite {
                what: "desired distances (finite, >= 0)",
                index,
            });
        }
        Ok(Self { desired, gain })
    }

    /// Distances `d_k = |x^f_tail − x^f_head|` of `formation` on graph `g`.
    ///
    /// # Errors
    /// As [`Formation::desired_distances`] and [`DistancePotential::new`].
    pub fn from_formation<const P: usize>(
        formation: &Formation<P>,
        g: &Graph,
        gain: f64,
    ) -> Result<Self, GraphError> {
        Self::new(formation.desired_distances(g)?, gain)
    }
}

impl<const P: usize> Potential<P> for DistancePotential {
    fn psi(&self, link: LinkId, z: &SVector<f64, P>) -> SVector<f64, P> {
        match self.desired.get(link.0) {
            Some(d) => z * (self.gain * (z.norm_squared() - d * d)),
            None => SVector::zeros(),
        }
    }
    fn value(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        match self.desired.get(link.0) {
            Some(d) => {
                let s = z.norm_squared() - d * d;
                0.25 * self.gain * s * s
            }
            None => 0.0,
        }
    }
    fn check(&self, links: usize) -> Result<(), GraphError> {
        check_gain("gain", self.gain)?;
        check_count("desired distances", self.desired.len(), links)
    }
}

/// The potential of a [`TargetKind`](crate::TargetKind): displacement or distance based, built
/// from a formation `X^f` on a graph.
#[derive(Debug, Clone, PartialEq)]
pub enum TargetPotential<const P: usize> {
    /// [`DisplacementPotential`].
    Displacement(DisplacementPotential<P>),
    /// [`DistancePotential`].
    Distance(DistancePotential),
}

impl<const P: usize> TargetPotential<P> {
    /// The potential of `kind` for `formation` on `g` with gain `gain`.
    ///
    /// # Errors
    /// As [`DisplacementPotential::from_formation`] or [`DistancePotential::from_formation`].
    pub fn from_formation(
        kind: crate::TargetKind,
        formation: &Formation<P>,
        g: &Graph,
        gain: f64,
    ) -> Result<Self, GraphError> {
        Ok(match kind {
            crate::TargetKind::Displacement => {
                Self::Displacement(DisplacementPotential::from_formation(formation, g, gain)?)
            }
            crate::TargetKind::Distance => {
                Self::Distance(DistancePotential::from_formation(formation, g, gain)?)
            }
        })
    }

    /// The squared error of link `link` at relative position `z`: |z − z^d|² (displacement) or
    /// (|z| − d)² (distance), in the units of z². Its square root is
    /// [`link_error`](Self::link_error) (bit for bit for displacement targets, within an ulp
    /// for distance ones); comparing squares saves a square root per link.
    #[inline]
    pub fn link_error_squared(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        match self {
            Self::Displacement(p) => p
                .desired
                .get(link.0)
                .map_or(0.0, |d| (z - d).norm_squared()),
            Self::Distance(p) => p.desired.get(link.0).map_or(0.0, |d| {
                let e = z.norm() - d;
                e * e
            }),
        }
    }

    /// The squared errors of links `first..first + out.len()` into `out` (m²), for links with
    /// ends `ends[k] = (tail, head)` at `positions`; returns the largest. One pass without
    /// per-link look-ups of the target kind.
    pub fn link_errors_squared(
        &self,
        ends: &[(usize, usize)],
        positions: &[SVector<f64, P>],
        first: usize,
        out: &mut [f64],
    ) -> f64 {
        let ends = ends.get(first..first + out.len()).unwrap_or(&[]);
        let mut worst = 0.0f64;
        match self {
            Self::Displacement(p) => {
                let desired = p.desired.get(first..first + out.len()).unwrap_or(&[]);
                for ((e, &(t, h)), d) in out.iter_mut().zip(ends).zip(desired) {
                    *e = (positions[t] - positions[h] - d).norm_squared();
                    // `>`, not `f64::max`: the same here (a NaN error is skipped either way;
                    // squares are never −0) without max's NaN handling.
                    if *e > worst {
                        worst = *e;
                    }
                }
            }
            Self::Distance(p) => {
                let desired = p.desired.get(first..first + out.len()).unwrap_or(&[]);
                for ((e, &(t, h)), d) in out.iter_mut().zip(ends).zip(desired) {
                    let r = (positions[t] - positions[h]).norm() - d;
                    *e = r * r;
                    // `>`, not `f64::max`: the same here (a NaN error is skipped either way;
                    // squares are never −0) without max's NaN handling.
                    if *e > worst {
                        worst = *e;
                    }
                }
            }
        }
        worst
    }

    /// The error of link `link` at relative position `z`: |z − z^d| (displacement) or
    /// ||z| − d| (distance), in the units of z.
    #[inline]
    pub fn link_error(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        match self {
            Self::Displacement(p) => p.desired.get(link.0).map_or(0.0, |d| (z - d).norm()),
            Self::Distance(p) => p.desired.get(link.0).map_or(0.0, |d| (z.norm() - d).abs()),
        }
    }
}

impl<const P: usize> Potential<P> for TargetPotential<P> {
    #[inline]
    fn psi(&self, link: LinkId, z: &SVector<f64, P>) -> SVector<f64, P> {
        match self {
            Self::Displacement(p) => p.psi(link, z),
            Self::Distance(p) => Potential::<P>::psi(p, link, z),
        }
    }
    fn value(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        match self {
            Self::Displacement(p) => p.value(link, z),
            Self::Distance(p) => Potential::<P>::value(p, link, z),
        }
    }
    fn check(&self, links: usize) -> Result<(), GraphError> {
        match self {
            Self::Displacement(p) => p.check(links),
            Self::Distance(p) => Potential::<P>::check(p, links),
        }
    }
}

/// Above this value of `s² = |ψ|² / max²` [`BoundedPotential`] returns `max · ψ/|ψ|` directly
/// (default `1e16`, dimensionless): `s / √(1 + s²)` is then 1 to within `5e-17`, and the
/// direct form cannot overflow for huge `|ψ|`.
pub const SATURATION_FAR: f64 = 1e16;

/// Wraps a potential so that `|ψ| < max` (a speed bound): smooth norm saturation
/// `ψ_b = ψ / √(1 + |ψ|²/max²)`, so `|ψ_b| = max · s/√(1 + s²)` with `s = |ψ|/max`.
///
/// Properties:
/// - `|ψ_b| < max` (up to rounding), and `ψ_b = ψ (1 − |ψ|²/(2 max²) + …)` for small `ψ`:
///   near the target the formation dynamics are unchanged. Smooth (analytic in `ψ`), one
///   square root per link, no branch near `ψ = 0`.
/// - `ψ_b` is `ψ` times a positive scalar, so it has the same direction and the same zeros:
///   every sector condition of the inner potential (`(z − z^d)·ψ ≥ 0`, `(|z|² − d²) z·ψ ≥ 0`)
///   still holds, and the equilibria are the same.
/// - `ψ_b` is a gradient (curl-free, hence passive from `ż` with some storage `Φ ≥ 0`) whenever
///   the inner field is radial about a point, `ψ = f(|w|) w/|w|` with `w = z − c`: both
///   built-ins are (`c = z^d`, resp. `c = 0`). Then `Φ(z) = ∫₀^{|w|} σ(f(r)) dr` with
///   `σ(f) = f/√(1 + f²/max²)`. For a general inner field it need not be a gradient.
/// - [`Potential::value`] returns the *inner* `P_k`, a measure of the formation error with the
///   same minimisers; it is not the exact storage `Φ`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedPotential<Inner> {
    /// The wrapped potential.
    pub inner: Inner,
    /// Bound on `|ψ_k|` (no default; unit of `u`, for example 1 m/s for the paper's vehicles).
    pub max: f64,
}

impl<Inner> BoundedPotential<Inner> {
    /// Wraps `inner` with the bound `max`.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] unless `max` is finite and `> 0`.
    pub fn new(inner: Inner, max: f64) -> Result<Self, GraphError> {
        check_max(max)?;
        Ok(Self { inner, max })
    }

    fn saturate<const P: usize>(&self, psi: SVector<f64, P>) -> SVector<f64, P> {
        let s2 = psi.norm_squared() / (self.max * self.max);
        if s2 <= SATURATION_FAR {
            psi / (1.0 + s2).sqrt()
        } else {
            // Huge (or overflowing) |ψ|: rescale by the largest component first.
            let m = psi.amax();
            (psi / m).normalize() * self.max
        }
    }
}

fn check_max(max: f64) -> Result<(), GraphError> {
    if max.is_finite() && max > 0.0 {
        Ok(())
    } else {
        Err(GraphError::InvalidParameter {
            name: "max",
            value: max,
            requirement: "finite and > 0",
        })
    }
}

impl<const P: usize, Inner: Potential<P>> Potential<P> for BoundedPotential<Inner> {
    fn psi(&self, link: LinkId, z: &SVector<f64, P>) -> SVector<f64, P> {
        self.saturate(self.inner.psi(link, z))
    }
    fn value(&self, link: LinkId, z: &SVector<f64, P>) -> f64 {
        self.inner.value(link, z)
    }
    fn check(&self, links: usize) -> Result<(), GraphError> {
        check_max(self.max)?;
        self.inner.check(links)
    }
}
