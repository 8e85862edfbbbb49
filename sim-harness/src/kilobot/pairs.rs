//! The Kilobot world's pairwise rules over its neighbour index ([`super::neighbors`]): body
//! contacts, the paper's edge count, the localization bit, and keeping the index fresh.

use super::config::{KilobotConfig, Units, BODY_DIAMETER_MM, BODY_RADIUS_MM};
use super::world::{World, EDGE_BAND_UNITS};

impl World {
    /// Points the neighbour index covers: robots, then the beacon.
    pub(super) fn refresh_neighbors(&mut self) {
        self.points.clear();
        self.points.extend(self.robots.iter().map(|r| r.pose.pos));
        self.points.extend(self.beacon.map(|b| b.pos));
        self.neighbors.refresh(&self.arena, &self.points);
    }

    pub(super) fn update_contacts(&mut self, count: bool) {
        let n = self.bodies.len();
        let reach = BODY_DIAMETER_MM + self.config.collision.contact_margin_mm;
        let mut next = core::mem::take(&mut self.touching_next);
        next.clear();
        for &(i, j) in self.neighbors.close_pairs() {
            let (i, j) = (i as usize, j as usize);
            if j < n && self.arena.distance(self.bodies[i].pos, self.bodies[j].pos) < reach {
                next.push((i as u32, j as u32));
            }
        }
        if count {
            self.collisions += count_new(&self.touching, &next);
        }
        self.touching_next = core::mem::replace(&mut self.touching, next);
        let margin = self.config.collision.contact_margin_mm;
        for r in &mut self.robots {
            let on = self.arena.touches_wall(r.pose.pos, BODY_RADIUS_MM, margin);
            if on && !r.on_wall && count {
                self.wall_contacts += 1;
            }
            r.on_wall = on;
        }
    }

    pub(super) fn update_truth(&mut self) {
        let Some(b) = self.beacon else { return };
        let radius = self.comm_radius_mm();
        for (l, r) in self.localized.iter_mut().zip(&self.robots) {
            *l |= self.arena.distance(r.pose.pos, b.pos) <= radius;
        }
    }

    /// The paper's edge count: robot pairs at a distance in [`EDGE_BAND_UNITS`].
    pub fn edges(&self) -> usize {
        let (lo, hi) = EDGE_BAND_UNITS;
        let n = self.robots.len();
        let in_band = |&(i, j): &(usize, usize)| (lo..=hi).contains(&self.distance_units(i, j));
        let indexed = self.index_fresh && self.neighbors.reach() >= self.units.to_mm(hi) + 1.0;
        if !indexed {
            // Robots moved by hand since the last tick: count over all pairs.
            return (0..n)
                .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
                .filter(in_band)
                .count();
        }
        (0..n)
            .flat_map(|i| {
                self.neighbors
                    .of(i)
                    .iter()
                    .map(move |&j| (i, j as usize))
                    .filter(move |&(i, j)| j > i && j < n)
            })
            .filter(in_band)
            .count()
    }
}

/// Extra distance the neighbour index lists beyond its reach, mm: with bodies at 1 cm/s the
/// index is rebuilt every 15 ticks or so.
pub(super) const NEIGHBOR_SKIN_MM: f64 = 10.0;

/// The farthest any pairwise rule of the world looks, mm: the IR range, the contact distance,
/// and the paper's edge band (with a millimetre to spare for rounding in the unit bridge).
pub(super) fn neighbor_reach(config: &KilobotConfig, units: &Units) -> f64 {
    let contact = BODY_DIAMETER_MM + config.collision.contact_margin_mm.max(0.0);
    let edge = units.to_mm(EDGE_BAND_UNITS.1) + 1.0;
    config.channel.range_mm.max(contact).max(edge)
}

/// Pairs of `next` not in `previous` (both ascending).
fn count_new(previous: &[(u32, u32)], next: &[(u32, u32)]) -> u64 {
    let mut old = previous.iter().peekable();
    let mut new = 0;
    for pair in next {
        while old.next_if(|p| *p < pair).is_some() {}
        if old.peek() != Some(&pair) {
            new += 1;
        }
    }
    new
}
