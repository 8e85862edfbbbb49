//! Collision resolution: the push-apart that keeps 33 mm bodies from overlapping, over the
//! pairs the spatial index lists ([`super::neighbors`]) instead of all pairs.
//!
//! The sweep visits pairs in ascending `(i, j)` order and moves bodies as it goes, exactly as
//! the all-pairs sweep did; a pair the index does not list is one that cannot overlap, so the
//! all-pairs sweep would have skipped it too. Pushes move bodies, so after each push the two
//! bodies' drift is checked and the index rebuilt mid-sweep when one drifted too far; the sweep
//! then goes on with the pairs after the current one.

use super::arena::{Arena, Body, Point, Resolution};
use super::config::CollisionConfig;
use super::neighbors::Neighbors;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Extra distance the collision index lists beyond the body diameter, mm.
const COLLISION_SKIN_MM: f64 = 10.0;

impl Arena {
    /// Largest pairwise overlap of discs of `diameter`, mm (0 when none overlap); all pairs.
    pub fn max_overlap(&self, bodies: &[Body], diameter: f64) -> f64 {
        let mut worst: f64 = 0.0;
        for (i, a) in bodies.iter().enumerate() {
            for b in &bodies[i + 1..] {
                worst = worst.max(diameter - self.distance(a.pos, b.pos));
            }
        }
        worst
    }

    /// [`max_overlap`](Self::max_overlap) over the pairs `index` lists (its close reach at least
    /// `diameter`, valid for `bodies`): the same value, since only listed pairs can overlap.
    pub fn max_overlap_among(&self, bodies: &[Body], diameter: f64, index: &Neighbors) -> f64 {
        let mut worst: f64 = 0.0;
        for &(i, j) in index.close_pairs() {
            let (i, j) = (i as usize, j as usize);
            if j < bodies.len() {
                worst = worst.max(diameter - self.distance(bodies[i].pos, bodies[j].pos));
            }
        }
        worst
    }

    /// Pushes overlapping discs of `diameter` apart and confines them, sweep after sweep, until
    /// no pair overlaps by more than `cfg.tolerance_mm` or `cfg.iterations` sweeps are done.
    ///
    /// Each sweep visits pairs in index order (deterministic) and separates an overlapping pair
    /// along the line between the centres: half each, or all of it for the movable one when the
    /// other is fixed. Coincident centres separate along a direction fixed by their indices.
    pub fn resolve(&self, bodies: &mut [Body], diameter: f64, cfg: &CollisionConfig) -> Resolution {
        let mut index = Neighbors::new(diameter, COLLISION_SKIN_MM);
        let points: Vec<Point> = bodies.iter().map(|b| b.pos).collect();
        index.rebuild(self, &points);
        self.resolve_among(bodies, diameter, cfg, &mut index)
    }

    /// [`resolve`](Self::resolve) over the pairs `index` lists. The index's close reach must
    /// be at least `diameter` and it must be valid for `bodies` on entry (its nodes past the bodies,
    /// if any, are taken to stay put); it is kept valid on exit.
    pub fn resolve_among(
        &self,
        bodies: &mut [Body],
        diameter: f64,
        cfg: &CollisionConfig,
        index: &mut Neighbors,
    ) -> Resolution {
        let radius = diameter / 2.0;
        let mut sweep = Sweep {
            moved_at: vec![0; bodies.len()],
            moved_before: Vec::new(),
            moved_now: Vec::new(),
            queue: BinaryHeap::new(),
            queued: Vec::new(),
            generation: 0,
            scratch: Vec::new(),
        };
        let mut sweeps = 0;
        while sweeps < cfg.iterations {
            sweeps += 1;
            let worst = sweep.run(self, bodies, diameter, index, sweeps);
            let mut clamped = false;
            let mut drifted = false;
            // A body that did not move this sweep was confined at the end of the last one
            // (confining is idempotent), so after the first sweep only movers need it.
            let confine: Vec<u32> = if sweeps == 1 {
                (0..bodies.len() as u32).collect()
            } else {
                sweep.moved_now.clone()
            };
            for i in confine.into_iter().map(|i| i as usize) {
                let b = &mut bodies[i];
                if b.fixed {
                    continue;
                }
                let before = b.pos;
                if self.confine(&mut b.pos, radius) {
                    clamped = true;
                }
                if b.pos != before {
                    sweep.mark(i, sweeps);
                    drifted |= index.drifted(self, i, b.pos);
                }
            }
            sweep.moved_before = core::mem::take(&mut sweep.moved_now);
            if drifted {
                rebuild(self, index, bodies, &mut sweep.scratch);
            }
            if worst <= cfg.tolerance_mm && !clamped {
                break;
            }
        }
        Resolution {
            sweeps,
            max_overlap_mm: self.max_overlap_among(bodies, diameter, index).max(0.0),
        }
    }
}

/// One resolution's bookkeeping. Sweep 1 visits every close pair; a later sweep visits only
/// the pairs with a body that moved since the last sweep began (a pair whose bodies stayed put
/// since it was last found apart is still apart, and the all-pairs sweep would skip it), in
/// the same ascending order, so both compute the same bits while the later sweeps cost only
/// what is still moving.
struct Sweep {
    /// The sweep in which each body last moved (0: not yet).
    moved_at: Vec<u32>,
    /// Bodies that moved in the previous sweep, and in this one so far.
    moved_before: Vec<u32>,
    moved_now: Vec<u32>,
    queue: BinaryHeap<Reverse<u32>>,
    /// Per pair position, the generation it was last queued in.
    queued: Vec<u32>,
    generation: u32,
    scratch: Vec<Point>,
}

impl Sweep {
    /// Queues the pairs at positions `from..` of every body that moved in sweep `since` or
    /// later (a fresh generation: after a rebuild the positions are new).
    fn seed(&mut self, index: &Neighbors, from: usize, since: u32) {
        self.generation += 1;
        self.queue.clear();
        self.queued.clear();
        self.queued.resize(index.close_pairs().len(), 0);
        let movers: Vec<u32> = self
            .moved_before
            .iter()
            .chain(&self.moved_now)
            .copied()
            .collect();
        for b in movers {
            if self.moved_at[b as usize] >= since {
                self.enqueue(index, b as usize, from);
            }
        }
    }

    /// Notes that `body` moved in sweep `sweep`.
    fn mark(&mut self, body: usize, sweep: u32) {
        if self.moved_at[body] != sweep {
            self.moved_at[body] = sweep;
            self.moved_now.push(body as u32);
        }
    }

    fn enqueue(&mut self, index: &Neighbors, body: usize, from: usize) {
        let pairs = index.close_pairs_of(body);
        let start = pairs.partition_point(|&p| (p as usize) < from);
        for &p in &pairs[start..] {
            if self.queued[p as usize] != self.generation {
                self.queued[p as usize] = self.generation;
                self.queue.push(Reverse(p));
            }
        }
    }

    /// Sweep number `sweep`; returns the largest overlap it met.
    fn run(
        &mut self,
        arena: &Arena,
        bodies: &mut [Body],
        diameter: f64,
        index: &mut Neighbors,
        sweep: u32,
    ) -> f64 {
        let n = bodies.len();
        let all = sweep == 1;
        if !all {
            self.seed(index, 0, sweep - 1);
        }
        let mut next_all = 0usize;
        let mut worst: f64 = 0.0;
        loop {
            let p = if all {
                next_all += 1;
                next_all - 1
            } else {
                match self.queue.pop() {
                    Some(Reverse(p)) => p as usize,
                    None => break,
                }
            };
            let Some(&(i, j)) = index.close_pairs().get(p) else {
                break;
            };
            let (i, j) = (i as usize, j as usize);
            if j >= n {
                continue;
            }
            let (a, b) = (bodies[i], bodies[j]);
            if a.fixed && b.fixed {
                continue;
            }
            let d = arena.delta(a.pos, b.pos);
            let dist = d.norm();
            let overlap = diameter - dist;
            if overlap <= 0.0 {
                continue;
            }
            worst = worst.max(overlap);
            let dir = if dist > 1e-9 {
                d / dist
            } else {
                // Golden-angle direction from the pair's indices: deterministic.
                let angle = (i as f64 + 2.0 * j as f64) * 2.399_963_229_728_653;
                Point::new(angle.cos(), angle.sin())
            };
            let (share_a, share_b) = match (a.fixed, b.fixed) {
                (true, _) => (0.0, 1.0),
                (_, true) => (1.0, 0.0),
                _ => (0.5, 0.5),
            };
            bodies[i].pos -= dir * (overlap * share_a);
            bodies[j].pos += dir * (overlap * share_b);
            for k in [i, j] {
                if bodies[k].pos != [a, b][(k == j) as usize].pos {
                    self.mark(k, sweep);
                }
            }
            if index.drifted(arena, i, bodies[i].pos) || index.drifted(arena, j, bodies[j].pos) {
                rebuild(arena, index, bodies, &mut self.scratch);
                let from = index
                    .close_pairs()
                    .partition_point(|&(a, b)| (a as usize, b as usize) <= (i, j));
                if all {
                    next_all = from;
                } else {
                    self.seed(index, from, sweep - 1);
                }
            } else if !all {
                for k in [i, j] {
                    if self.moved_at[k] == sweep {
                        self.enqueue(index, k, p + 1);
                    }
                }
            }
        }
        worst
    }
}

/// Rebuilds `index` from the bodies' positions, nodes past the bodies where they were.
fn rebuild(arena: &Arena, index: &mut Neighbors, bodies: &[Body], scratch: &mut Vec<Point>) {
    let tail = index.anchors().get(bodies.len()..).unwrap_or(&[]).to_vec();
    scratch.clear();
    scratch.extend(bodies.iter().map(|b| b.pos));
    scratch.extend(tail);
    index.rebuild(arena, scratch);
}
