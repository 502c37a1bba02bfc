//! Ocean current: none, constant, or slowly varying (first-order Gauss–Markov, seeded).
//!
//! The current V_c is an earth-frame planar velocity (m/s); it enters the model through the
//! water-relative velocity ν_r = ν − R(ψ)ᵀ[V_c; 0] (see [`crate::MarineParams::derivative`]).

use nalgebra::Vector2;

use crate::error::{self, DynamicsError};

/// A current model, sampled once per simulation step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Current {
    /// Still water.
    None,
    /// Constant earth-frame current (m/s).
    Constant(Vector2<f64>),
    /// Slowly varying current, see [`GaussMarkovCurrent`].
    GaussMarkov(GaussMarkovCurrent),
}

impl Current {
    /// Advance the current model by `dt` (s) and return the new current (m/s).
    pub fn sample(&mut self, dt: f64) -> Vector2<f64> {
        match self {
            Current::None => Vector2::zeros(),
            Current::Constant(c) => *c,
            Current::GaussMarkov(g) => g.sample(dt),
        }
    }

    /// The current value without advancing (m/s).
    pub fn at(&self) -> Vector2<f64> {
        match self {
            Current::None => Vector2::zeros(),
            Current::Constant(c) => *c,
            Current::GaussMarkov(g) => g.at(),
        }
    }
}

/// First-order Gauss–Markov current V_c = mean + b, ḃ = −b/T + w (Fossen 2011, §8.3), with
/// w white noise scaled so each component of b has stationary standard deviation `sigma`.
///
/// It is sampled with the exact discretisation b_{k+1} = φ b_k + σ√(1 − φ²) n_k, φ = e^{−dt/T},
/// n_k ~ N(0, I) from a seeded xoshiro256** generator with Box–Muller normals, so a given seed
/// reproduces the same sequence bit for bit on every platform. After each sample |V_c| is
/// bounded by `speed_max` (b is scaled back onto the bound).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussMarkovCurrent {
    mean: Vector2<f64>,
    time_constant: f64,
    sigma: f64,
    speed_max: f64,
    b: Vector2<f64>,
    rng: Xoshiro256,
}

/// The defaults of a Gauss–Markov current's settings (what a configuration that leaves them
/// out gets): see [`GaussMarkovCurrent::DEFAULTS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussMarkovDefaults {
    /// Correlation time T (s).
    pub time_constant: f64,
    /// Stationary per-axis standard deviation of the fluctuation (m/s).
    pub sigma: f64,
    /// Bound on |V_c| (m/s).
    pub speed_max: f64,
    /// PRNG seed.
    pub seed: u64,
}

impl GaussMarkovCurrent {
    /// The defaults: T = 60 s, σ = 0 m/s (no fluctuation), |V_c| ≤ 1 m/s, seed 0.
    pub const DEFAULTS: GaussMarkovDefaults = GaussMarkovDefaults {
        time_constant: 60.0,
        sigma: 0.0,
        speed_max: 1.0,
        seed: 0,
    };

    /// A current with the given `mean` (m/s, earth frame), correlation `time_constant` T
    /// (s, positive), stationary per-axis standard deviation `sigma` of the fluctuation (m/s,
    /// non-negative), bound `speed_max` on |V_c| (m/s, positive, at least |mean|) and PRNG
    /// `seed`. Starts at b = 0.
    pub fn new(
        mean: Vector2<f64>,
        time_constant: f64,
        sigma: f64,
        speed_max: f64,
        seed: u64,
    ) -> Result<Self, DynamicsError> {
        error::finite("current.mean.x", mean.x)?;
        error::finite("current.mean.y", mean.y)?;
        error::positive("current.time_constant", time_constant)?;
        error::non_negative("current.sigma", sigma)?;
        error::positive("current.speed_max", speed_max)?;
        if mean.norm() > speed_max {
            return Err(DynamicsError::InvalidParameter {
                field: "current.speed_max",
                value: speed_max,
                reason: "must be at least the mean current speed",
            });
        }
        Ok(Self {
            mean,
            time_constant,
            sigma,
            speed_max,
            b: Vector2::zeros(),
            rng: Xoshiro256::new(seed),
        })
    }

    /// Advance by `dt` (s) and return the new current (m/s). `dt <= 0` or non-finite leaves
    /// the state unchanged.
    pub fn sample(&mut self, dt: f64) -> Vector2<f64> {
        if dt > 0.0 && dt.is_finite() {
            let phi = (-dt / self.time_constant).exp();
            let k = self.sigma * (1.0 - phi * phi).max(0.0).sqrt();
            let (n1, n2) = self.rng.normal_pair();
            self.b = self.b * phi + Vector2::new(n1, n2) * k;
            let c = self.mean + self.b;
            let speed = c.norm();
            if speed > self.speed_max {
                self.b = c * (self.speed_max / speed) - self.mean;
            }
        }
        self.at()
    }

    /// The current value now (m/s).
    pub fn at(&self) -> Vector2<f64> {
        self.mean + self.b
    }

    /// The mean current (m/s).
    pub fn mean(&self) -> Vector2<f64> {
        self.mean
    }

    /// Correlation time constant T (s).
    pub fn time_constant(&self) -> f64 {
        self.time_constant
    }

    /// Stationary per-axis standard deviation of the fluctuation (m/s).
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Bound on |V_c| (m/s).
    pub fn speed_max(&self) -> f64 {
        self.speed_max
    }
}

/// xoshiro256** (Blackman and Vigna 2018) seeded through splitmix64: small, fast, reproducible.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Xoshiro256 {
    s: [u64; 4],
}

impl Xoshiro256 {
    pub(crate) fn new(seed: u64) -> Self {
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
        }
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in (0, 1]: never 0, so ln() below is finite.
    fn uniform_open0(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Two independent standard normals (Box–Muller).
    pub(crate) fn normal_pair(&mut self) -> (f64, f64) {
        let u1 = self.uniform_open0();
        let u2 = self.uniform_open0();
        let rad = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (core::f64::consts::TAU * u2).sin_cos();
        (rad * c, rad * s)
    }
}
