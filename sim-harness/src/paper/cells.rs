//! The uniform-grid cell list: agents sorted by cell each step (a counting sort into
//! preallocated arrays), then every pair within reach visited once, from a cell to itself and
//! to the forward half of its 3 × 3 neighbourhood on the torus.
//!
//! Correctness rests on two facts: the cell side is at least the search reach (plus a margin
//! for rounding at cell borders), so every pair within reach lies in the same or neighbouring
//! cells; and there are at least 3 cells per axis, so the 9 cells around one are distinct and
//! the forward half meets each neighbouring pair of cells exactly once.

use super::torus::Torus;

/// The grid and its per-step scratch.
#[derive(Debug, Clone)]
pub(crate) struct CellGrid {
    /// Cells per axis (at least 3).
    n: usize,
    /// `n / L`: cells per world unit.
    per_unit: f32,
    half: f32,
    /// `start[c]..start[c + 1]` are the sorted slots of cell `c`.
    start: Vec<u32>,
    /// Next free sorted slot per cell while sorting.
    cursor: Vec<u32>,
    cell_of: Vec<u32>,
    sorted_idx: Vec<u32>,
    sorted_x: Vec<f32>,
    sorted_y: Vec<f32>,
    sorted_sees: Vec<bool>,
}

impl CellGrid {
    /// A grid over a torus of side `side` whose cells are at least `reach` wide, for `agents`
    /// agents, or `None` where that leaves fewer than 3 cells per axis.
    pub fn new(side: f32, reach: f32, agents: usize) -> Option<Self> {
        let n = Self::cells_for(side, reach)?;
        Some(CellGrid {
            n,
            per_unit: n as f32 / side,
            half: side * 0.5,
            start: vec![0; n * n + 1],
            cursor: vec![0; n * n],
            cell_of: vec![0; agents],
            sorted_idx: vec![0; agents],
            sorted_x: vec![0.0; agents],
            sorted_y: vec![0.0; agents],
            sorted_sees: vec![false; agents],
        })
    }

    /// Cells per axis for a torus of side `side` and cells at least `reach` wide, or `None`
    /// where that is fewer than 3.
    pub fn cells_for(side: f32, reach: f32) -> Option<usize> {
        // The margin keeps misrounded cell assignments (about 1e-6) from breaking the
        // "within reach means neighbouring cells" guarantee.
        let n = (side / (reach + 1e-3)).floor();
        (3.0..=1024.0).contains(&n).then_some(n as usize)
    }

    /// Cells per axis.
    #[allow(dead_code)]
    pub fn cells_per_axis(&self) -> usize {
        self.n
    }

    #[inline]
    fn axis_cell(&self, v: f32) -> usize {
        let c = ((v + self.half) * self.per_unit) as usize;
        c.min(self.n - 1)
    }

    /// Sorts the agents into cells.
    pub fn build(&mut self, x: &[f32], y: &[f32], sees: &[bool]) {
        self.start.fill(0);
        for (i, (&xi, &yi)) in x.iter().zip(y).enumerate() {
            let c = self.axis_cell(yi) * self.n + self.axis_cell(xi);
            self.cell_of[i] = c as u32;
            self.start[c + 1] += 1;
        }
        for c in 1..self.start.len() {
            self.start[c] += self.start[c - 1];
        }
        let cells = self.n * self.n;
        self.cursor.copy_from_slice(&self.start[..cells]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = self.cursor[c as usize] as usize;
            self.cursor[c as usize] += 1;
            self.sorted_idx[slot] = i as u32;
            self.sorted_x[slot] = x[i];
            self.sorted_y[slot] = y[i];
            self.sorted_sees[slot] = sees.get(i).copied().unwrap_or(false);
        }
    }

    /// Agent index of each sorted slot.
    pub fn sorted_idx(&self) -> &[u32] {
        &self.sorted_idx
    }

    /// Whether each sorted slot's agent sees the target.
    pub fn sorted_sees(&self) -> &[bool] {
        &self.sorted_sees
    }

    /// Calls `f(a, b, d²)` once for every unordered pair of sorted slots `a != b` whose
    /// squared torus distance is at most `reach2`: pairs within a cell, then each cell against
    /// its forward half of the 3 × 3 neighbourhood (E, NW, N, NE), which with at least 3 cells
    /// per axis meets every neighbouring pair of cells exactly once.
    #[inline]
    pub fn for_each_pair(&self, torus: &Torus, reach2: f32, mut f: impl FnMut(usize, usize, f32)) {
        let n = self.n;
        let (sx, sy) = (&self.sorted_x, &self.sorted_y);
        let range = |c: usize| self.start[c] as usize..self.start[c + 1] as usize;
        for cy in 0..n {
            for cx in 0..n {
                let own = range(cy * n + cx);
                for a in own.clone() {
                    let (xa, ya) = (sx[a], sy[a]);
                    for b in a + 1..own.end {
                        let v = torus.dist2(xa, ya, sx[b], sy[b]);
                        if v <= reach2 {
                            f(a, b, v);
                        }
                    }
                }
                for (dx, dy) in [(1, 0), (n - 1, 1), (0, 1), (1, 1)] {
                    let other = range(((cy + dy) % n) * n + (cx + dx) % n);
                    for a in own.clone() {
                        let (xa, ya) = (sx[a], sy[a]);
                        for b in other.clone() {
                            let v = torus.dist2(xa, ya, sx[b], sy[b]);
                            if v <= reach2 {
                                f(a, b, v);
                            }
                        }
                    }
                }
            }
        }
    }
}
