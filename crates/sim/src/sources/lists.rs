//! Verlet candidate lists (as in molecular dynamics), the state of the barrier sources: for
//! each vehicle, the indices of what lay within reach + skin at the last build, sorted, so
//! that a step filters only a vehicle's few candidates by the exact reach.

use core::ops::Range;

use crate::source::WorldView;

/// Relative widening of the candidate-list radius (default 1e-9, dimensionless): the coverage
/// argument (a pair within reach now was within reach + skin at the build, the pair having
/// moved less than the skin relative to each other) holds in exact arithmetic; the widening
/// absorbs the rounding of the distances compared. Extra candidates cost nothing: each step
/// filters by the exact reach.
pub const LIST_RADIUS_SLACK: f64 = 1e-9;

/// Candidate-list room kept per vehicle (entries, default 8): a chunk's candidates vary from
/// build to build as vehicles pass obstacles and each other, by more than a factor of two
/// where a chunk starts with few.
pub const LIST_HEADROOM_PER_VEHICLE: usize = 8;

/// Initial capacity of a candidate-list buffer (entries, default 256).
pub const LIST_HEADROOM_ITEMS: usize = 256;

/// Index lists of a contiguous range of vehicles in one buffer (compressed rows): list r is
/// `items[start[r]..start[r + 1]]`.
#[derive(Clone, Debug, Default)]
pub(crate) struct NearLists {
    start: Vec<u32>,
    items: Vec<u32>,
    scratch: Vec<u32>,
}

impl NearLists {
    pub(crate) fn clear(&mut self) {
        self.start.clear();
        self.items.clear();
        self.start.push(0);
    }

    /// Appends the next list: `fill` pushes its indices (in any order), which are then sorted.
    pub(crate) fn push_list(&mut self, fill: impl FnOnce(&mut Vec<u32>)) {
        self.scratch.clear();
        fill(&mut self.scratch);
        self.scratch.sort_unstable();
        self.items.extend_from_slice(&self.scratch);
        self.start.push(self.items.len() as u32);
    }

    /// Keeps room for twice the current entries, and at least [`LIST_HEADROOM_PER_VEHICLE`]
    /// per vehicle of the range (and [`LIST_HEADROOM_ITEMS`]): a rebuild allocates only when a
    /// scene's candidates exceed both (a formation closing in on itself or reaching a much
    /// denser obstacle field), as the task stacks and grid cells grow only past their
    /// high-water marks.
    pub(crate) fn keep_headroom(&mut self, vehicles: usize) {
        let want = (2 * self.items.len())
            .max(LIST_HEADROOM_PER_VEHICLE * vehicles)
            .max(LIST_HEADROOM_ITEMS);
        if self.items.capacity() < want {
            self.items.reserve(want - self.items.len());
        }
        if self.scratch.capacity() < 64 {
            self.scratch.reserve(64);
        }
    }

    /// List r (empty when there is none).
    #[inline]
    pub(crate) fn get(&self, r: usize) -> &[u32] {
        match (self.start.get(r), self.start.get(r + 1)) {
            (Some(&a), Some(&b)) => &self.items[a as usize..b as usize],
            _ => &[],
        }
    }
}

/// Candidate lists of every vehicle: rebuilt in parallel, chunk by chunk, then gathered into
/// one compressed-row buffer so that a look-up is two loads.
#[derive(Clone, Debug, Default)]
pub(crate) struct ChunkedLists {
    lists: Vec<NearLists>,
    chunk: usize,
    /// Every vehicle's list: `items[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    items: Vec<u32>,
    /// Motion accumulated since the last build (m).
    pub(crate) moved: f64,
    /// The skin of the last build (m); a different requested skin forces a rebuild.
    pub(crate) skin: f64,
    pub(crate) builds: u64,
    pub(crate) built: bool,
}

impl ChunkedLists {
    /// Sizes the chunks for `world` (call in `init`).
    pub(crate) fn init(&mut self, world: &WorldView<'_>) {
        let n = world.vehicle_count();
        let chunks = world.exec.chunks().max(1);
        self.chunk = n.div_ceil(chunks).max(1);
        self.lists = (0..n.div_ceil(self.chunk))
            .map(|_| NearLists::default())
            .collect();
        self.start = vec![0; n + 1];
        self.items = Vec::with_capacity(LIST_HEADROOM_ITEMS.max(LIST_HEADROOM_PER_VEHICLE * n));
        self.moved = 0.0;
        self.built = false;
    }

    /// Rebuilds every vehicle's list: `fill(i, list)` pushes vehicle i's candidates.
    pub(crate) fn rebuild(
        &mut self,
        world: &WorldView<'_>,
        skin: f64,
        fill: impl Fn(usize, &mut Vec<u32>) + Sync + Send,
    ) {
        let n = world.vehicle_count();
        let chunk = self.chunk;
        world.exec.for_each(&mut self.lists, |c, list| {
            let range: Range<usize> = c * chunk..((c + 1) * chunk).min(n);
            list.clear();
            let count = range.len();
            for i in range {
                list.push_list(|near| fill(i, near));
            }
            list.keep_headroom(count);
        });
        // Gather the chunks (in order) into one buffer.
        self.items.clear();
        let mut i = 0;
        for list in &self.lists {
            for r in 0..list.start.len().saturating_sub(1) {
                self.start[i] = self.items.len() as u32;
                self.items.extend_from_slice(list.get(r));
                i += 1;
            }
        }
        self.start[i] = self.items.len() as u32;
        let want = 2 * self.items.len();
        if self.items.capacity() < want {
            self.items.reserve(want - self.items.len());
        }
        self.moved = 0.0;
        self.skin = skin;
        self.builds += 1;
        self.built = true;
    }

    /// Vehicle i's candidates.
    #[inline(always)]
    pub(crate) fn get(&self, i: usize) -> &[u32] {
        match (self.start.get(i), self.start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.items[a as usize..b as usize],
            _ => &[],
        }
    }

    /// Folds in the last step's motion; true when some vehicle may have moved `skin` or more
    /// since the last build (the sum of the steps' largest displacements reaches it, a bound on
    /// any vehicle's displacement by the triangle inequality). NaN counts as moved.
    pub(crate) fn any_moved(&mut self, world: &WorldView<'_>, skin: f64) -> bool {
        self.moved += world.motion.max_step;
        self.moved >= skin || self.moved.is_nan()
    }

    /// Folds in the last step's motion; true when two vehicles may have moved `skin` or more
    /// relative to each other since the last build: the sum of the steps' displacement
    /// bounding-box diagonals reaches it (any two vehicles' relative displacement over a step is
    /// at most that step's diagonal). A formation moving as a whole hardly adds to it.
    pub(crate) fn relative_moved(&mut self, world: &WorldView<'_>, skin: f64) -> bool {
        self.moved += world.motion.relative_step;
        self.moved >= skin || self.moved.is_nan()
    }
}
