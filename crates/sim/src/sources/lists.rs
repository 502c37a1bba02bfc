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
}

impl NearLists {
    pub(crate) fn clear(&mut self) {
        self.start.clear();
        self.items.clear();
        self.start.push(0);
    }

    /// Appends the next list: `fill` pushes its indices (in any order) onto the buffer's end,
    /// where they are then sorted (in place: a copy through a scratch list cost a `memcpy`
    /// call per list).
    pub(crate) fn push_list(&mut self, fill: impl FnOnce(&mut Vec<u32>)) {
        let from = self.items.len();
        fill(&mut self.items);
        if let Some(list) = self.items.get_mut(from..) {
            list.sort_unstable();
        }
        self.start.push(self.items.len() as u32);
    }

    /// Keeps room for twice the current entries, and at least `per_vehicle` (at least
    /// [`LIST_HEADROOM_PER_VEHICLE`]) per vehicle of the range (and [`LIST_HEADROOM_ITEMS`]): a rebuild allocates only when a
    /// scene's candidates exceed both (a formation closing in on itself or reaching a much
    /// denser obstacle field), as the task stacks and grid cells grow only past their
    /// high-water marks.
    pub(crate) fn keep_headroom(&mut self, vehicles: usize, per_vehicle: usize) {
        let want = (2 * self.items.len())
            .max(per_vehicle * vehicles)
            .max(LIST_HEADROOM_ITEMS);
        if self.items.capacity() < want {
            self.items.reserve(want - self.items.len());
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
    /// Room per vehicle from packing (0: none known), see [`Self::bound_by_packing`].
    pub(crate) bound: usize,
}

/// An estimate, from above, of the discs of diameter `spacing` (m) that fit with their centres
/// within `radius` (m) of a point's disc: the hexagonal packing density π/(2√3) (the densest
/// in the plane, Thue) times the area of the disc of radius `radius + spacing/2`, which holds
/// every such disc whole, over the area of one disc. It counts the point's own disc too, so it
/// has one to spare; `packing_bound_covers_the_densest_packing` checks it against the
/// hexagonal lattice at many radii. (A finite arrangement is not bound by the plane's density
/// in general; should one exceed the estimate, its list grows once, as any high-water mark.)
pub(crate) fn packing_bound(radius: f64, spacing: f64) -> Option<usize> {
    if !(spacing > 0.0 && radius.is_finite() && radius >= 0.0) {
        return None;
    }
    let ratio = (radius + 0.5 * spacing) / (0.5 * spacing);
    let density = std::f64::consts::PI / (2.0 * 3f64.sqrt());
    let count = (density * ratio * ratio).floor();
    (count < 1e6).then_some(count as usize)
}

impl ChunkedLists {
    /// Candidates kept room for per vehicle: the packing bound when one is known, at least
    /// [`LIST_HEADROOM_PER_VEHICLE`].
    fn per_vehicle(&self) -> usize {
        self.bound.max(LIST_HEADROOM_PER_VEHICLE)
    }

    /// Bounds the candidate lists by packing: no two vehicles closer than `spacing` (m), the
    /// lists reach `radius` (m). With the bound, a crowd that packs as tight as its barriers
    /// allow never outgrows the lists (no allocation in a step); `cap` is the most there can
    /// be (the other vehicles or obstacles).
    pub(crate) fn bound_by_packing(&mut self, radius: f64, spacing: f64, cap: usize) {
        self.bound = packing_bound(radius, spacing).map_or(0, |b| b.min(cap));
    }

    /// Sizes the chunks for `world` (call in `init`).
    pub(crate) fn init(&mut self, world: &WorldView<'_>) {
        let n = world.vehicle_count();
        let chunks = world.exec.chunks().max(1);
        self.chunk = n.div_ceil(chunks).max(1);
        self.lists = (0..n.div_ceil(self.chunk))
            .map(|_| NearLists::default())
            .collect();
        self.start = vec![0; n + 1];
        self.items = Vec::with_capacity(LIST_HEADROOM_ITEMS.max(self.per_vehicle() * n));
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
        let per_vehicle = self.per_vehicle();
        world.exec.for_each(&mut self.lists, |c, list| {
            let range: Range<usize> = c * chunk..((c + 1) * chunk).min(n);
            list.clear();
            let count = range.len();
            for i in range {
                list.push_list(|near| fill(i, near));
            }
            list.keep_headroom(count, per_vehicle);
        });
        // Gather the chunks (in order) into one buffer: each chunk's entries in one copy, its
        // lists' starts shifted by where they land.
        self.items.clear();
        let mut i = 0;
        for list in &self.lists {
            let base = self.items.len() as u32;
            self.items.extend_from_slice(&list.items);
            let rows = list.start.len().saturating_sub(1);
            for (s, &a) in self.start[i..i + rows].iter_mut().zip(&list.start) {
                *s = base + a;
            }
            i += rows;
        }
        self.start[i] = self.items.len() as u32;
        self.built_with(n, skin);
    }

    /// A build's end: room kept for twice the entries and at least the per-vehicle room for
    /// `n` vehicles (a rebuild allocates only past both), the accumulated motion reset and
    /// `skin` kept.
    fn built_with(&mut self, n: usize, skin: f64) {
        let want = (2 * self.items.len()).max(self.per_vehicle() * n);
        if self.items.capacity() < want {
            self.items.reserve(want - self.items.len());
        }
        self.moved = 0.0;
        self.skin = skin;
        self.builds += 1;
        self.built = true;
    }

    /// Rebuilds every vehicle's list from the pairs of `bands`, each unordered pair of the `n`
    /// vehicles once among them (i ≠ j, both below `n`): j goes into i's list and i into j's, and each list is
    /// sorted, as [`rebuild`](Self::rebuild) sorts it. In one pass over the pairs to count the
    /// lists' lengths and one to place the entries (compressed rows, `cursor` the next free
    /// slot of each list).
    pub(crate) fn rebuild_from_pairs(
        &mut self,
        n: usize,
        bands: &[Vec<(u32, u32)>],
        cursor: &mut Vec<u32>,
        skin: f64,
    ) {
        self.start.clear();
        self.start.resize(n + 1, 0);
        for band in bands {
            for &(i, j) in band {
                self.start[i as usize + 1] += 1;
                self.start[j as usize + 1] += 1;
            }
        }
        for k in 0..n {
            self.start[k + 1] += self.start[k];
        }
        let total = self.start[n] as usize;
        self.items.clear();
        self.items.resize(total, 0);
        cursor.clear();
        cursor.extend_from_slice(&self.start[..n]);
        for band in bands {
            for &(i, j) in band {
                let (i, j) = (i as usize, j as usize);
                self.items[cursor[i] as usize] = j as u32;
                cursor[i] += 1;
                self.items[cursor[j] as usize] = i as u32;
                cursor[j] += 1;
            }
        }
        for k in 0..n {
            let (a, b) = (self.start[k] as usize, self.start[k + 1] as usize);
            if b - a > 1 {
                self.items[a..b].sort_unstable();
            }
        }
        self.built_with(n, skin);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Points of the hexagonal lattice of spacing `s` (the densest packing) within `r` of a
    /// lattice point, that point excluded.
    fn hex_count(r: f64, s: f64) -> usize {
        let k = (r / s).ceil() as i64 + 2;
        let mut n = 0;
        for i in -k..=k {
            for j in -k..=k {
                let x = s * (i as f64 + 0.5 * j as f64);
                let y = s * (3f64.sqrt() / 2.0 * j as f64);
                let d = (x * x + y * y).sqrt();
                if d > 0.0 && d <= r * (1.0 + 1e-12) {
                    n += 1;
                }
            }
        }
        n
    }

    #[test]
    fn lists_from_the_grid_s_close_pairs_are_the_brute_force_lists() {
        use crate::grid::{Grid, PAIR_SLACK};
        use nalgebra::Vector2;
        let mut rng = towfleet_testkit::Rng(0x51f1_5eed);
        for (n, radius, side) in [
            (300, 1.6, 20.0),
            (200, 0.7, 4.0),
            (40, 3.0, 1.0),
            (1, 1.0, 1.0),
        ] {
            let mut pts: Vec<Vector2<f64>> = (0..n)
                .map(|_| Vector2::new(rng.uniform(0.0, side), rng.uniform(0.0, side)))
                .collect();
            // A non-finite position has no candidates and is none.
            if n > 10 {
                pts[3] = Vector2::new(f64::NAN, 1.0);
                pts[7] = Vector2::new(f64::INFINITY, 2.0);
            }
            let mut g = Grid::new();
            g.rebuild(&pts, radius * (1.0 + PAIR_SLACK));
            let mut pairs = Vec::new();
            g.for_each_close_pair(|i, j| {
                if (pts[j] - pts[i]).norm_squared() <= radius * radius {
                    pairs.push((i as u32, j as u32));
                }
            });
            let mut lists = ChunkedLists::default();
            // In two bands, as the separation source splits them.
            let cut = pairs.len() / 3;
            let bands = [pairs[..cut].to_vec(), pairs[cut..].to_vec()];
            lists.rebuild_from_pairs(n, &bands, &mut Vec::new(), 0.5);
            assert_eq!((lists.builds, lists.built, lists.skin), (1, true, 0.5));
            for i in 0..n {
                let brute: Vec<u32> = (0..n)
                    .filter(|&j| j != i && (pts[j] - pts[i]).norm_squared() <= radius * radius)
                    .map(|j| j as u32)
                    .collect();
                assert_eq!(lists.get(i), &brute[..], "vehicle {i}, n {n}");
            }
        }
    }

    #[test]
    fn packing_bound_covers_the_densest_packing() {
        for &s in &[0.25, 0.5, 1.1] {
            for k in 0..40 {
                let r = s * (0.5 + 0.25 * k as f64);
                let bound = packing_bound(r, s).expect("bounded");
                assert!(
                    bound >= hex_count(r, s),
                    "r {r} s {s}: {bound} < {}",
                    hex_count(r, s)
                );
            }
        }
        // Six neighbours at one spacing: the bound is close (8), not wildly loose.
        assert_eq!(hex_count(1.0, 1.0), 6);
        assert_eq!(packing_bound(1.0, 1.0), Some(8));
        assert_eq!(packing_bound(1.0, 0.0), None);
        assert_eq!(packing_bound(f64::NAN, 1.0), None);
    }
}
