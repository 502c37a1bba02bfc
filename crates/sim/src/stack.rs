//! [`StackSpec`]: a scenario's task stack, levels of task sources, highest priority first.
//!
//! The default stack is the paper's: a safety level (obstacle and separation barriers, of
//! equal rank), then the mission level (go-to-target or formation, one of the two for each
//! vehicle: the `mission` source), written in OpenSoT's notation
//! `(obstacles + separation) / mission`.

use crate::source::{SourceBox, TaskSource};
use crate::sources::{MissionSource, ObstacleSource, SeparationSource};

/// One level: sources whose tasks share a rank.
#[derive(Clone, Debug)]
pub struct LevelSpec {
    /// A name for reports (`"safety"`, `"mission"`, …).
    pub name: String,
    /// The level's sources, in the order their tasks are pushed.
    pub sources: Vec<SourceBox>,
}

/// Levels of task sources, highest priority first.
#[derive(Clone, Debug)]
pub struct StackSpec {
    /// The levels.
    pub levels: Vec<LevelSpec>,
}

impl Default for StackSpec {
    /// `(obstacles + separation) / mission`.
    fn default() -> Self {
        Self::new()
            .level(
                "safety",
                vec![
                    SourceBox::new(ObstacleSource::default()),
                    SourceBox::new(SeparationSource::default()),
                ],
            )
            .level("mission", vec![SourceBox::new(MissionSource::default())])
    }
}

impl StackSpec {
    /// A stack without levels.
    pub fn new() -> Self {
        Self { levels: Vec::new() }
    }

    /// Appends a level (builder style).
    pub fn level(mut self, name: &str, sources: Vec<SourceBox>) -> Self {
        self.levels.push(LevelSpec {
            name: name.to_string(),
            sources,
        });
        self
    }

    /// Inserts `source` as a level of its own at position `at` (0 = top; clamped).
    pub fn insert_level<S: TaskSource + Clone + 'static>(
        &mut self,
        at: usize,
        name: &str,
        source: S,
    ) {
        let at = at.min(self.levels.len());
        self.levels.insert(
            at,
            LevelSpec {
                name: name.to_string(),
                sources: vec![SourceBox::new(source)],
            },
        );
    }

    /// The stack in OpenSoT's notation, e.g. `(obstacles + separation) / mission`.
    pub fn describe(&self) -> String {
        self.levels
            .iter()
            .map(|l| {
                let names: Vec<&str> = l.sources.iter().map(|s| s.get().name()).collect();
                if names.len() == 1 {
                    names[0].to_string()
                } else {
                    format!("({})", names.join(" + "))
                }
            })
            .collect::<Vec<_>>()
            .join(" / ")
    }
}
