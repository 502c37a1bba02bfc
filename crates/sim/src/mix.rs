//! What a run's stacks were made of: the "mix" a benchmark reports, so that a workload can be
//! checked to exercise what it claims to (active barriers, active separations, the composition
//! paths, the candidate-list rebuilds) and cannot quietly turn trivial.
//!
//! Counting is a few integer additions per vehicle and source per step, in each planning
//! thread's own counters (summed in a fixed order, so the mix is independent of the thread
//! count). Nothing here changes a result.

use towfleet_task::{ComposePath, Composition, TaskEval, TaskKind};

/// One planning thread's counters.
#[derive(Clone, Debug, Default)]
pub(crate) struct MixCounters {
    /// Vehicle-steps planned.
    pub vehicle_steps: u64,
    /// Vehicle-steps per composition path ([`ComposePath::index`]).
    pub paths: [u64; 4],
    /// Vehicle-steps with at least one, and at least two, set-based constraints kept by the
    /// gating.
    pub kept: [u64; 2],
    /// Vehicle-steps with another vehicle reported within reach.
    pub crowded: u64,
    /// Per source (levels flattened, stack order): vehicle-steps at which it pushed at least
    /// one, and at least two, active set-based tasks (activation > 0).
    pub sources: Vec<[u64; 2]>,
    /// This vehicle-step's end of each of the first [`COUNTED_SOURCES`] sources' tasks in the
    /// stack (a fixed array: no bounds check on the hot path).
    ends: [u32; COUNTED_SOURCES],
}

/// Sources whose tasks the mix counts one by one (default 8, stack order); those after them
/// are counted with the eighth.
pub(crate) const COUNTED_SOURCES: usize = 8;

impl MixCounters {
    /// Counters for a stack of `sources` sources.
    pub fn new(sources: usize) -> Self {
        Self {
            sources: vec![[0; 2]; sources.min(COUNTED_SOURCES)],
            ..Self::default()
        }
    }

    /// Marks where source `k`'s tasks end in this vehicle-step's stack (`len`).
    #[inline(always)]
    pub fn end_source(&mut self, k: usize, len: usize) {
        self.ends[k.min(COUNTED_SOURCES - 1)] = len as u32;
    }

    /// Counts one vehicle-step's composition (`crowded`: another vehicle within reach) of the
    /// stack `evals`, whose sources' ends [`end_source`](Self::end_source) marked. A stack
    /// composed by the `single` or `empty` path has no active set-based task, so its sources
    /// are not looked at (most vehicle-steps of a formation in open water).
    #[inline]
    pub fn composed(&mut self, c: &Composition, crowded: bool, evals: &[TaskEval]) {
        self.vehicle_steps += 1;
        self.paths[c.path.index()] += 1;
        self.kept[0] += u64::from(c.constraints_active > 0);
        self.kept[1] += u64::from(c.constraints_active > 1);
        self.crowded += u64::from(crowded);
        if matches!(c.path, ComposePath::Single | ComposePath::Empty) {
            return;
        }
        let mut start = 0;
        for (count, &end) in self.sources.iter_mut().zip(&self.ends) {
            let end = end as usize;
            let active = evals
                .get(start..end)
                .unwrap_or(&[])
                .iter()
                .filter(|e| e.kind == TaskKind::SetBased && e.activation > 0.0)
                .count();
            count[0] += u64::from(active > 0);
            count[1] += u64::from(active > 1);
            start = end;
        }
    }

    /// Adds `o`'s counts to these.
    pub fn add(&mut self, o: &MixCounters) {
        self.vehicle_steps += o.vehicle_steps;
        for (a, b) in self.paths.iter_mut().zip(&o.paths) {
            *a += b;
        }
        for (a, b) in self.kept.iter_mut().zip(&o.kept) {
            *a += b;
        }
        self.crowded += o.crowded;
        if self.sources.len() < o.sources.len() {
            self.sources.resize(o.sources.len(), [0; 2]);
        }
        for (a, b) in self.sources.iter_mut().zip(&o.sources) {
            a[0] += b[0];
            a[1] += b[1];
        }
    }
}

/// A source's share of the vehicle-steps.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SourceMix {
    /// The source's name (`obstacles`, `separation`, `mission`, …).
    pub name: String,
    /// Its level (0 the highest).
    pub level: usize,
    /// Share of vehicle-steps at which it pushed at least one active set-based task (a barrier
    /// within its band), in [0, 1].
    pub active_share: f64,
    /// Share of vehicle-steps at which it pushed at least two.
    pub two_active_share: f64,
}

/// What the stacks of a run were made of, over every vehicle-step planned so far
/// ([`crate::Simulation::mix`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Mix {
    /// Vehicle-steps planned.
    pub vehicle_steps: u64,
    /// Share of vehicle-steps with at least one set-based constraint kept by the gating
    /// (a binding barrier), in [0, 1].
    pub constrained_share: f64,
    /// Share with at least two kept.
    pub two_constrained_share: f64,
    /// Share with another vehicle within the separation barriers' reach.
    pub crowded_share: f64,
    /// Vehicle-steps at which the tie-break added a tangential part.
    pub tie_breaks: u64,
    /// Vehicle-steps with a rank-deficient composition (some task lost rank against those
    /// above it).
    pub rank_deficient: u64,
    /// Vehicle-steps per composition path: `empty`, `single` (one equality task), `closed_form`
    /// (the exact method's closed forms), `general`.
    pub paths: std::collections::BTreeMap<&'static str, u64>,
    /// Candidate-list (Verlet) rebuilds of the sources, summed over sources.
    pub list_builds: u64,
    /// Per source, stack order.
    pub sources: Vec<SourceMix>,
}

impl Mix {
    /// The mix of counters `c`, with the per-vehicle tie-break and rank-loss step counts and
    /// the sources' `(name, level)` in stack order.
    pub(crate) fn new(
        c: &MixCounters,
        tie_breaks: u64,
        rank_deficient: u64,
        list_builds: u64,
        sources: &[(String, usize)],
    ) -> Self {
        let n = c.vehicle_steps.max(1) as f64;
        Mix {
            vehicle_steps: c.vehicle_steps,
            constrained_share: c.kept[0] as f64 / n,
            two_constrained_share: c.kept[1] as f64 / n,
            crowded_share: c.crowded as f64 / n,
            tie_breaks,
            rank_deficient,
            paths: ComposePath::ALL
                .iter()
                .map(|p| (p.name(), c.paths[p.index()]))
                .collect(),
            list_builds,
            sources: sources
                .iter()
                .zip(c.sources.iter().chain(std::iter::repeat(&[0; 2])))
                .map(|((name, level), k)| SourceMix {
                    name: name.clone(),
                    level: *level,
                    active_share: k[0] as f64 / n,
                    two_active_share: k[1] as f64 / n,
                })
                .collect(),
        }
    }

    /// The share of vehicle-steps at which source `name` pushed at least one active task (0
    /// when there is no such source).
    pub fn active_share(&self, name: &str) -> f64 {
        self.sources
            .iter()
            .filter(|s| s.name == name)
            .map(|s| s.active_share)
            .fold(0.0, f64::max)
    }

    /// The share of vehicle-steps at which source `name` pushed at least two active tasks.
    pub fn two_active_share(&self, name: &str) -> f64 {
        self.sources
            .iter()
            .filter(|s| s.name == name)
            .map(|s| s.two_active_share)
            .fold(0.0, f64::max)
    }
}
