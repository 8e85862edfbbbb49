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
        let n = bodies.len();
        let mut scratch = Vec::new();
        let mut sweeps = 0;
        while sweeps < cfg.iterations {
            sweeps += 1;
            let mut worst: f64 = 0.0;
            let mut p = 0;
            while let Some(&(i, j)) = index.close_pairs().get(p) {
                p += 1;
                let (i, j) = (i as usize, j as usize);
                if j >= n {
                    continue;
                }
                let (a, b) = (bodies[i], bodies[j]);
                if a.fixed && b.fixed {
                    continue;
                }
                let d = self.delta(a.pos, b.pos);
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
                if index.drifted(self, i, bodies[i].pos) || index.drifted(self, j, bodies[j].pos) {
                    rebuild(self, index, bodies, &mut scratch);
                    p = index
                        .close_pairs()
                        .partition_point(|&(a, b)| (a as usize, b as usize) <= (i, j));
                }
            }
            let mut clamped = false;
            let mut drifted = false;
            for (i, b) in bodies.iter_mut().enumerate().filter(|(_, b)| !b.fixed) {
                let before = b.pos;
                clamped |= self.confine(&mut b.pos, radius);
                drifted |= b.pos != before && index.drifted(self, i, b.pos);
            }
            if drifted {
                rebuild(self, index, bodies, &mut scratch);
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

/// Rebuilds `index` from the bodies' positions, nodes past the bodies where they were.
fn rebuild(arena: &Arena, index: &mut Neighbors, bodies: &[Body], scratch: &mut Vec<Point>) {
    let tail = index.anchors().get(bodies.len()..).unwrap_or(&[]).to_vec();
    scratch.clear();
    scratch.extend(bodies.iter().map(|b| b.pos));
    scratch.extend(tail);
    index.rebuild(arena, scratch);
}
