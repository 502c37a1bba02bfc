//! [`Registry`]: task-source names → factories, so that a `[[stack]]` in a TOML file can name a
//! planner's own task. [`Registry::builtin`] holds the built-in sources; a downstream crate
//! registers its own and loads a file through it with [`crate::config::load_str_with`].
//!
//! # Example: a planner's task in a TOML run
//! ```
//! use towfleet_sim::config::load_str_with;
//! use towfleet_sim::registry::Registry;
//! use towfleet_sim::source::{SourceBox, TaskOut, TaskSource, WorldView};
//! use towfleet_task::{TaskContext, TaskEval, TaskKind, nalgebra::{Matrix2, Vector2}};
//!
//! #[derive(Clone, Debug)]
//! struct NorthOf { y0: f64 }
//! impl TaskSource for NorthOf {
//!     fn name(&self) -> &str { "north-of" }
//!     fn push(&self, _: &WorldView<'_>, _: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
//!         let mut e = TaskEval::equality(Matrix2::new(0.0, 1.0, 0.0, 0.0),
//!                                        Vector2::new(self.y0 - ctx.position.y, 0.0));
//!         e.kind = TaskKind::SetBased;
//!         out.push(e);
//!     }
//! }
//!
//! let mut registry = Registry::builtin();
//! registry.register("north-of", |p| Ok(SourceBox::new(NorthOf { y0: p.f64_or("y0", 0.0)? })));
//! let toml = r#"
//!     name = "north"
//!     [[vehicles]]
//!     name = "a"
//!     role = "leader"
//!     model = "kinematic"
//!     initial = [0.0, 1.0, 0.0]
//!     target = [10.0, -5.0]
//!     [[stack]]
//!     tasks = [{ type = "north-of", y0 = 0.5 }]
//!     [[stack]]
//!     tasks = ["target"]
//! "#;
//! let scenario = load_str_with(&registry, toml, "<doc>").unwrap();
//! assert_eq!(scenario.stack.describe(), "north-of / target");
//! ```

use std::cell::RefCell;
use std::sync::Arc;

use nalgebra::Vector2;

use crate::source::SourceBox;
use crate::sources::{
    CommRangeSource, DEFAULT_COMM_RANGE, FormationSource, MissionSource, ObstacleSource,
    SeparationSource, TargetSource, TetherSource,
};

/// Why a task's parameters were rejected: the key (relative to the task's table) and what is
/// wrong. The loader adds the file, line and full field path.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct ParamError {
    /// The parameter's key, e.g. `range`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl ParamError {
    /// An error for `key`.
    pub fn new(key: &str, message: impl Into<String>) -> Self {
        Self {
            key: key.to_string(),
            message: message.into(),
        }
    }
}

/// The parameters of one task in a `[[stack]]`: the keys of its table other than `type`.
/// Every key a factory does not read is an error (the format is strict).
#[derive(Debug)]
pub struct TaskParams<'a> {
    table: Option<&'a toml::Table>,
    read: RefCell<Vec<String>>,
}

impl<'a> TaskParams<'a> {
    /// Parameters from a task's table (`None`: a task named by its string only).
    pub fn new(table: Option<&'a toml::Table>) -> Self {
        Self {
            table,
            read: RefCell::new(Vec::new()),
        }
    }

    fn get(&self, key: &str) -> Option<&'a toml::Value> {
        self.read.borrow_mut().push(key.to_string());
        self.table.and_then(|t| t.get(key))
    }

    /// A number (an integer is accepted), finite; `None` when absent.
    pub fn f64(&self, key: &str) -> Result<Option<f64>, ParamError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::Float(x)) if x.is_finite() => Ok(Some(*x)),
            Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
            Some(toml::Value::Float(x)) => {
                Err(ParamError::new(key, format!("{key} = {x}: must be finite")))
            }
            Some(other) => Err(ParamError::new(
                key,
                format!("invalid type: {}, expected a number", other.type_str()),
            )),
        }
    }

    /// A number with a default.
    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64, ParamError> {
        Ok(self.f64(key)?.unwrap_or(default))
    }

    /// A number that must be > 0 when given.
    pub fn positive(&self, key: &str) -> Result<Option<f64>, ParamError> {
        match self.f64(key)? {
            Some(x) if x <= 0.0 => Err(ParamError::new(
                key,
                format!("{key} = {x}: must be a finite number > 0"),
            )),
            other => Ok(other),
        }
    }

    /// A number that must be ≥ 0 when given.
    pub fn non_negative(&self, key: &str) -> Result<Option<f64>, ParamError> {
        match self.f64(key)? {
            Some(x) if x < 0.0 => Err(ParamError::new(
                key,
                format!("{key} = {x}: must be a finite number ≥ 0"),
            )),
            other => Ok(other),
        }
    }

    /// A number within `range` when given (> 0 if `positive`, else ≥ 0, and at most
    /// `range.max`): the built-in tasks' gains and lengths, from [`crate::config::limits`].
    pub fn within(
        &self,
        key: &str,
        range: &crate::config::limits::Range,
        positive: bool,
    ) -> Result<Option<f64>, ParamError> {
        let v = if positive {
            self.positive(key)?
        } else {
            self.non_negative(key)?
        };
        match v {
            Some(x) if x > range.max => Err(ParamError::new(
                key,
                format!(
                    "{key} = {x:e}: out of range, must be at most {:e} {}",
                    range.max, range.unit
                ),
            )),
            other => Ok(other),
        }
    }

    /// A boolean; `None` when absent.
    pub fn bool(&self, key: &str) -> Result<Option<bool>, ParamError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::Boolean(b)) => Ok(Some(*b)),
            Some(other) => Err(ParamError::new(
                key,
                format!("invalid type: {}, expected a boolean", other.type_str()),
            )),
        }
    }

    /// A string; `None` when absent.
    pub fn str(&self, key: &str) -> Result<Option<&'a str>, ParamError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s.as_str())),
            Some(other) => Err(ParamError::new(
                key,
                format!("invalid type: {}, expected a string", other.type_str()),
            )),
        }
    }

    /// A point `[x, y]` of two finite numbers; `None` when absent.
    pub fn vec2(&self, key: &str) -> Result<Option<Vector2<f64>>, ParamError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::Array(a)) if a.len() == 2 => {
                let num = |v: &toml::Value| match v {
                    toml::Value::Float(x) if x.is_finite() => Some(*x),
                    toml::Value::Integer(i) => Some(*i as f64),
                    _ => None,
                };
                match (num(&a[0]), num(&a[1])) {
                    (Some(x), Some(y)) => Ok(Some(Vector2::new(x, y))),
                    _ => Err(ParamError::new(key, "expected two finite numbers [x, y]")),
                }
            }
            Some(toml::Value::Array(a)) => Err(ParamError::new(
                key,
                format!("invalid length {}, expected 2 numbers [x, y]", a.len()),
            )),
            Some(other) => Err(ParamError::new(
                key,
                format!("invalid type: {}, expected [x, y]", other.type_str()),
            )),
        }
    }

    /// The first key of the table that no getter asked for, with the keys that were asked
    /// for (the ones the task knows).
    pub fn unread(&self) -> Option<(String, Vec<String>)> {
        let read = self.read.borrow();
        let table = self.table?;
        table
            .keys()
            .find(|k| k.as_str() != "type" && !read.iter().any(|r| r == *k))
            .map(|k| (k.clone(), read.clone()))
    }
}

/// A factory: builds a source from its parameters.
pub type Factory = dyn Fn(&TaskParams<'_>) -> Result<SourceBox, ParamError> + Send + Sync;

/// Task-source names and their factories, in registration order.
#[derive(Clone, Default)]
pub struct Registry {
    entries: Vec<(String, Arc<Factory>)>,
}

impl core::fmt::Debug for Registry {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// The built-in sources: `obstacles` (`gain`, `band`), `separation` (`distance`, `gain`,
    /// `band`, `reciprocal`), `mission` (`gain`), `target` (`gain`), `formation`, `comm-range` (`range`,
    /// `gain`, `band`), `tether` (`margin`, `gain`, `band`); see
    /// [`crate::sources`]. Parameters left out take the scenario's `[avoidance]` and
    /// `[mission]` values.
    pub fn builtin() -> Self {
        use crate::config::limits::{GAIN, LENGTH};
        let mut r = Self::new();
        r.register("obstacles", |p| {
            Ok(SourceBox::new(ObstacleSource::new(
                p.within("gain", &GAIN, true)?,
                p.within("band", &LENGTH, false)?,
            )))
        });
        r.register("separation", |p| {
            let mut s = SeparationSource::new(
                p.within("distance", &LENGTH, false)?,
                p.within("gain", &GAIN, true)?,
                p.within("band", &LENGTH, false)?,
            );
            s.reciprocal = p.bool("reciprocal")?;
            Ok(SourceBox::new(s))
        });
        r.register("target", |p| {
            Ok(SourceBox::new(TargetSource {
                gain: p.within("gain", &GAIN, true)?,
            }))
        });
        r.register("formation", |_| Ok(SourceBox::new(FormationSource)));
        r.register("mission", |p| {
            Ok(SourceBox::new(MissionSource::new(
                p.within("gain", &GAIN, true)?,
            )))
        });
        r.register("comm-range", |p| {
            Ok(SourceBox::new(CommRangeSource::new(
                p.within("range", &LENGTH, true)?
                    .unwrap_or(DEFAULT_COMM_RANGE),
                p.within("gain", &GAIN, true)?,
                p.within("band", &LENGTH, false)?,
            )))
        });
        r.register("tether", |p| {
            Ok(SourceBox::new(TetherSource::new(
                p.within("margin", &LENGTH, false)?,
                p.within("gain", &GAIN, true)?,
                p.within("band", &LENGTH, false)?,
            )))
        });
        r
    }

    /// Registers (or replaces) the factory of `name`.
    pub fn register<F>(&mut self, name: &str, factory: F) -> &mut Self
    where
        F: Fn(&TaskParams<'_>) -> Result<SourceBox, ParamError> + Send + Sync + 'static,
    {
        let f: Arc<Factory> = Arc::new(factory);
        match self.entries.iter_mut().find(|(n, _)| n == name) {
            Some(e) => e.1 = f,
            None => self.entries.push((name.to_string(), f)),
        }
        self
    }

    /// The registered names, in registration order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(n, _)| n.as_str())
    }

    /// The factory of `name`, if registered.
    pub fn factory(&self, name: &str) -> Option<&Factory> {
        self.entries
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, f)| &**f)
    }
}
