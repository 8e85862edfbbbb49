//! The spatial index that keeps the Kilobot world linear in its robot count: a uniform grid
//! that builds, for every node, the ascending list of nodes near it (a Verlet list).
//!
//! A list built with `reach` and `skin` holds every pair within `reach + skin` at build time.
//! While no node has moved more than `skin / 2` since (measured with the arena's own metric),
//! every pair now within `reach` is still listed, so the channel, the collision sweep, contact
//! tracking and edge counting can visit the listed pairs instead of all pairs, in the same
//! ascending index order as before, and draw and compute exactly what they did. The world
//! rebuilds the list whenever a node has drifted too far ([`Neighbors::refresh`]); at the
//! Kilobot's 1 cm/s that is every 15 ticks or so with the default 10 mm skin.

use super::arena::{Arena, Point};
use super::config::Boundary;

/// A uniform grid over the arena: cells at least `cell_mm` wide, so that two points within
/// `cell_mm` of each other sit in the same or adjacent cells (wrapping on a torus).
///
/// The box and the torus have a side, so their grid is a dense square of cells. The open
/// table has none: robots can be anywhere, so its cells are unbounded integer coordinates
/// hashed into a fixed table of buckets (about `4 × expected` of them, as the dense grid).
/// Two cells may share a bucket; that only adds candidates, which every caller filters by
/// distance, and a bucket shared by two cells around a point is visited once.
#[derive(Debug, Clone, Default)]
pub struct PointGrid {
    cells_per_side: usize,
    width: f64,
    torus: bool,
    /// Open table: `cells` are hash buckets, `bucket_mask + 1` of them.
    open: bool,
    bucket_mask: u64,
    side: f64,
    cells: Vec<Vec<u32>>,
    packed_start: Vec<u32>,
    packed: Vec<u32>,
    cell_ids: Vec<u32>,
}

impl PointGrid {
    /// An empty grid for `arena` with cells at least `cell_mm` wide, and at most about
    /// `4 × expected` cells (a sparse swarm in a huge arena does not allocate a huge grid).
    pub fn new(arena: &Arena, cell_mm: f64, expected: usize) -> Self {
        if arena.boundary == Boundary::Open {
            let buckets = (4 * expected.max(1)).next_power_of_two().max(16);
            return PointGrid {
                cells_per_side: 0,
                width: cell_mm.max(1e-9),
                torus: false,
                open: true,
                bucket_mask: buckets as u64 - 1,
                side: arena.side_mm,
                cells: vec![Vec::new(); buckets],
                packed_start: Vec::new(),
                packed: Vec::new(),
                cell_ids: Vec::new(),
            };
        }
        let side = arena.side_mm.max(1e-9);
        let limit = ((4 * expected.max(1)) as f64).sqrt().ceil().max(1.0);
        let torus = arena.boundary == Boundary::Torus;
        let by_size = if torus {
            (side / cell_mm).floor()
        } else {
            (side / cell_mm).ceil()
        };
        let cells_per_side = by_size.clamp(1.0, limit) as usize;
        let width = (side / cells_per_side as f64).max(cell_mm);
        PointGrid {
            cells_per_side,
            width,
            torus,
            open: false,
            bucket_mask: 0,
            side,
            cells: vec![Vec::new(); cells_per_side * cells_per_side],
            packed_start: Vec::new(),
            packed: Vec::new(),
            cell_ids: Vec::new(),
        }
    }

    fn axis(&self, v: f64) -> usize {
        let v = if self.torus {
            v.rem_euclid(self.side)
        } else {
            v
        };
        let c = (v / self.width).floor();
        if c.is_nan() || c < 0.0 {
            0
        } else {
            (c as usize).min(self.cells_per_side - 1)
        }
    }

    fn cell_of(&self, p: Point) -> (usize, usize) {
        (self.axis(p.x), self.axis(p.y))
    }

    /// The open table's unbounded cell of `p` (NaN in cell 0, far points saturate).
    fn open_cell(&self, p: Point) -> (i64, i64) {
        let c = |v: f64| (v / self.width).floor() as i64;
        (c(p.x), c(p.y))
    }

    /// The bucket of open cell `(cx, cy)`.
    fn bucket(&self, (cx, cy): (i64, i64)) -> usize {
        let h = (cx as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (cy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        ((h ^ (h >> 31)) & self.bucket_mask) as usize
    }

    /// The index in `cells` of the cell (or bucket) holding `p`.
    fn cell_index(&self, p: Point) -> usize {
        if self.open {
            return self.bucket(self.open_cell(p));
        }
        let (cx, cy) = self.cell_of(p);
        cy * self.cells_per_side + cx
    }

    /// Files all of `points` at once (indices in order), packed cell by cell into one array:
    /// what [`around_packed`](Self::around_packed) reads. Replaces what was filed.
    pub fn pack(&mut self, points: &[Point]) {
        let cells = self.cells.len();
        self.packed_start.clear();
        self.packed_start.resize(cells + 1, 0);
        self.cell_ids.clear();
        for p in points {
            let c = self.cell_index(*p);
            self.cell_ids.push(c as u32);
            self.packed_start[c + 1] += 1;
        }
        for c in 0..cells {
            self.packed_start[c + 1] += self.packed_start[c];
        }
        self.packed.clear();
        self.packed.resize(points.len(), 0);
        let mut fill = self.packed_start.clone();
        for (i, &c) in self.cell_ids.iter().enumerate() {
            let slot = &mut fill[c as usize];
            self.packed[*slot as usize] = i as u32;
            *slot += 1;
        }
    }

    /// [`around`](Self::around) over what [`pack`](Self::pack) filed.
    pub fn around_packed(&self, p: Point, mut visit: impl FnMut(u32)) {
        self.cells_around(p, |c| {
            let (a, b) = (self.packed_start[c], self.packed_start[c + 1]);
            self.packed[a as usize..b as usize]
                .iter()
                .for_each(|&i| visit(i));
        });
    }

    /// Empties every cell.
    pub fn clear(&mut self) {
        self.cells.iter_mut().for_each(Vec::clear);
    }

    /// Files point `index` at `p`.
    pub fn insert(&mut self, index: u32, p: Point) {
        let c = self.cell_index(p);
        self.cells[c].push(index);
    }

    /// Calls `visit` with every point filed in the cells around `p` (each cell once): a
    /// superset of the points within the cell width of `p`, cell by cell, each cell in filing
    /// order.
    pub fn around(&self, p: Point, mut visit: impl FnMut(u32)) {
        self.cells_around(p, |c| self.cells[c].iter().for_each(|&i| visit(i)));
    }

    /// Calls `visit` with each cell index around `p` once.
    fn cells_around(&self, p: Point, mut visit: impl FnMut(usize)) {
        if self.open {
            return self.buckets_around(p, visit);
        }
        let n = self.cells_per_side as isize;
        let (cx, cy) = self.cell_of(p);
        let axis = |c: usize| -> ([isize; 3], usize) {
            let c = c as isize;
            if n <= 3 && self.torus {
                ([0, 1, 2], n as usize)
            } else {
                ([c - 1, c, c + 1], 3)
            }
        };
        let (xs, nx) = axis(cx);
        let (ys, ny) = axis(cy);
        for &y in &ys[..ny] {
            for &x in &xs[..nx] {
                let (x, y) = if self.torus {
                    (x.rem_euclid(n), y.rem_euclid(n))
                } else if x < 0 || y < 0 || x >= n || y >= n {
                    continue;
                } else {
                    (x, y)
                };
                visit((y * n + x) as usize);
            }
        }
    }
}

impl PointGrid {
    /// The open table's [`cells_around`](Self::cells_around): the buckets of the 3 × 3 cells
    /// around `p`, each bucket once.
    fn buckets_around(&self, p: Point, mut visit: impl FnMut(usize)) {
        let (cx, cy) = self.open_cell(p);
        let mut seen = [usize::MAX; 9];
        let mut n = 0;
        for dy in -1..=1i64 {
            for dx in -1..=1i64 {
                let b = self.bucket((cx.saturating_add(dx), cy.saturating_add(dy)));
                if !seen[..n].contains(&b) {
                    seen[n] = b;
                    n += 1;
                    visit(b);
                }
            }
        }
    }
}

/// Every node's ascending list of the nodes within `reach + skin` at the last build, and
/// (for collisions and contacts, which look much closer) the ascending list of the pairs
/// within `close_reach + skin`.
#[derive(Debug, Clone)]
pub struct Neighbors {
    reach: f64,
    close_reach: f64,
    skin: f64,
    anchors: Vec<Point>,
    start: Vec<u32>,
    list: Vec<u32>,
    close_pairs: Vec<(u32, u32)>,
    incident_start: Vec<u32>,
    incident: Vec<u32>,
    grid: PointGrid,
    builds: u64,
}

impl Neighbors {
    /// An empty index (built on the first [`refresh`](Self::refresh)) guaranteeing every pair
    /// within `reach` mm while no node has drifted `skin / 2` mm.
    pub fn new(reach: f64, skin: f64) -> Self {
        Neighbors {
            reach,
            close_reach: reach,
            skin,
            anchors: Vec::new(),
            start: vec![0],
            list: Vec::new(),
            close_pairs: Vec::new(),
            incident_start: vec![0],
            incident: Vec::new(),
            grid: PointGrid::default(),
            builds: 0,
        }
    }

    /// The index with close lists guaranteeing the pairs within `close_reach` (at most
    /// `reach`).
    pub fn with_close_reach(mut self, close_reach: f64) -> Self {
        self.close_reach = close_reach.min(self.reach);
        self
    }

    /// The distance within which every pair is listed, mm.
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// Where the last build saw each node.
    pub fn anchors(&self) -> &[Point] {
        &self.anchors
    }

    /// Builds done so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Whether node `i` at `pos` has drifted too far from where the last build saw it (or was
    /// not there at all).
    pub fn drifted(&self, arena: &Arena, i: usize, pos: Point) -> bool {
        // A hair under half the skin, so rounding in the distances cannot break the guarantee.
        let limit = self.skin * 0.5 - 1e-6;
        self.anchors
            .get(i)
            .is_none_or(|a| arena.delta(*a, pos).norm_squared() > limit * limit)
    }

    /// Whether the lists still hold every pair within `reach` for the nodes at `points`.
    pub fn valid_for(&self, arena: &Arena, points: &[Point]) -> bool {
        points.len() == self.anchors.len()
            && points
                .iter()
                .enumerate()
                .all(|(i, p)| !self.drifted(arena, i, *p))
    }

    /// Rebuilds if any node of `points` drifted (or their number changed); true if it did.
    pub fn refresh(&mut self, arena: &Arena, points: &[Point]) -> bool {
        if self.valid_for(arena, points) {
            return false;
        }
        self.rebuild(arena, points);
        true
    }

    /// Builds the lists for the nodes at `points`.
    pub fn rebuild(&mut self, arena: &Arena, points: &[Point]) {
        let radius = self.reach + self.skin;
        let cell = radius + 1.0;
        if self.builds == 0 || self.anchors.len() != points.len() {
            self.grid = PointGrid::new(arena, cell, points.len());
        }
        self.grid.pack(points);
        self.anchors.clear();
        self.anchors.extend_from_slice(points);
        self.start.clear();
        self.list.clear();
        self.start.push(0);
        self.close_pairs.clear();
        let close = self.close_reach + self.skin;
        for (i, p) in points.iter().enumerate() {
            let from = self.list.len();
            let list = &mut self.list;
            self.grid.around_packed(*p, |j| {
                if j as usize != i && arena.distance(*p, points[j as usize]) <= radius {
                    list.push(j);
                }
            });
            self.list[from..].sort_unstable();
            self.start.push(self.list.len() as u32);
            for &j in &self.list[from..] {
                if j as usize > i && arena.distance(*p, points[j as usize]) <= close {
                    self.close_pairs.push((i as u32, j));
                }
            }
        }
        self.index_incidence(points.len());
        self.builds += 1;
    }

    /// Node `i`'s neighbours at the last build, ascending (empty for an unknown node).
    pub fn of(&self, i: usize) -> &[u32] {
        match (self.start.get(i), self.start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.list[a as usize..b as usize],
            _ => &[],
        }
    }
}

impl Neighbors {
    /// For each node, the positions in [`close_pairs`](Self::close_pairs) of the pairs it is
    /// in, ascending (filled in pair order, so each node's run comes out sorted).
    fn index_incidence(&mut self, nodes: usize) {
        self.incident_start.clear();
        self.incident_start.resize(nodes + 1, 0);
        for &(i, j) in &self.close_pairs {
            self.incident_start[i as usize + 1] += 1;
            self.incident_start[j as usize + 1] += 1;
        }
        for k in 0..nodes {
            self.incident_start[k + 1] += self.incident_start[k];
        }
        self.incident.clear();
        self.incident.resize(self.close_pairs.len() * 2, 0);
        let mut fill = self.incident_start.clone();
        for (p, &(i, j)) in self.close_pairs.iter().enumerate() {
            for end in [i, j] {
                let slot = &mut fill[end as usize];
                self.incident[*slot as usize] = p as u32;
                *slot += 1;
            }
        }
    }

    /// Positions in [`close_pairs`](Self::close_pairs) of the pairs node `i` is in, ascending.
    pub fn close_pairs_of(&self, i: usize) -> &[u32] {
        match (self.incident_start.get(i), self.incident_start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.incident[a as usize..b as usize],
            _ => &[],
        }
    }

    /// The pairs `(i, j)`, `i < j`, within `close_reach + skin` at the last build, in
    /// ascending `(i, j)` order.
    pub fn close_pairs(&self) -> &[(u32, u32)] {
        &self.close_pairs
    }

    /// The distance within which every later pair is in the close lists, mm.
    pub fn close_reach(&self) -> f64 {
        self.close_reach
    }
}

/// Which nodes a node must consider: the listed neighbours, or (no index) every node.
pub trait Candidates {
    /// Candidates of node `i`, ascending; may include `i` itself and nodes past the caller's
    /// range, which the caller skips.
    fn of(&self, i: usize) -> &[u32];
}

impl Candidates for Neighbors {
    fn of(&self, i: usize) -> &[u32] {
        Neighbors::of(self, i)
    }
}

/// Every node is a candidate of every node: the all-pairs reference.
#[derive(Debug, Clone)]
pub struct AllPairs(Vec<u32>);

impl AllPairs {
    /// Candidates for `n` nodes.
    pub fn new(n: usize) -> Self {
        AllPairs((0..n as u32).collect())
    }
}

impl Candidates for AllPairs {
    fn of(&self, _i: usize) -> &[u32] {
        &self.0
    }
}
