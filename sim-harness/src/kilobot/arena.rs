//! Arena geometry and collisions: the square box, torus or open table, distances in it, random
//! placement, and the push-apart that keeps 33 mm bodies from overlapping.
//!
//! Positions are in mm with the origin at the arena's corner (`0..side` on both axes); on the
//! open table that square is where the robots start, and they may go anywhere from there.

use super::config::Boundary;
use crate::rng::{unit_f32, WorldRng};
use nalgebra::Vector2;

/// A point or displacement in the arena, mm.
pub type Point = Vector2<f64>;

/// The arena's shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arena {
    /// Walls, torus or open.
    pub boundary: Boundary,
    /// Side length in mm.
    pub side_mm: f64,
}

/// A disc taking part in collision resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Centre, mm.
    pub pos: Point,
    /// Fixed bodies (the beacon) are never moved.
    pub fixed: bool,
}

/// What a resolution did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Resolution {
    /// Sweeps run.
    pub sweeps: u32,
    /// Largest pairwise overlap left, mm.
    pub max_overlap_mm: f64,
}

impl Arena {
    /// Displacement from `from` to `to` (the nearest image on a torus).
    pub fn delta(&self, from: Point, to: Point) -> Point {
        let mut d = to - from;
        if self.boundary == Boundary::Torus && self.side_mm > 0.0 {
            let s = self.side_mm;
            d.x -= s * (d.x / s).round();
            d.y -= s * (d.y / s).round();
        }
        d
    }

    /// Centre-to-centre distance.
    pub fn distance(&self, a: Point, b: Point) -> f64 {
        self.delta(a, b).norm()
    }

    /// Brings a disc of `radius` back inside: clamped off the walls, or wrapped on a torus.
    /// Returns true when a wall stopped it.
    pub fn confine(&self, p: &mut Point, radius: f64) -> bool {
        match self.boundary {
            Boundary::Torus => {
                // `rem_euclid` leaves a coordinate in `[0, side)` as it is; skip its `fmod`.
                let wrap = |v: f64| {
                    if (0.0..self.side_mm).contains(&v) {
                        v
                    } else {
                        v.rem_euclid(self.side_mm)
                    }
                };
                p.x = wrap(p.x);
                p.y = wrap(p.y);
                false
            }
            Boundary::Walls => {
                let (lo, hi) = (radius, (self.side_mm - radius).max(radius));
                let before = *p;
                p.x = p.x.clamp(lo, hi);
                p.y = p.y.clamp(lo, hi);
                *p != before
            }
            Boundary::Open => false,
        }
    }

    /// Whether a disc of `radius` at `p` touches a wall (within `margin`); never on a torus or
    /// the open table.
    pub fn touches_wall(&self, p: Point, radius: f64, margin: f64) -> bool {
        match self.boundary {
            Boundary::Torus | Boundary::Open => false,
            Boundary::Walls => {
                let lo = radius + margin;
                let hi = self.side_mm - radius - margin;
                p.x <= lo || p.y <= lo || p.x >= hi || p.y >= hi
            }
        }
    }

    /// A uniformly random centre for a disc of `radius` fully inside the arena (open: inside
    /// the start square).
    pub fn random_point(&self, radius: f64, rng: &mut WorldRng) -> Point {
        let (lo, span) = match self.boundary {
            Boundary::Torus => (0.0, self.side_mm),
            Boundary::Walls | Boundary::Open => (radius, (self.side_mm - 2.0 * radius).max(0.0)),
        };
        let x = lo + span * unit_f32(rng) as f64;
        let y = lo + span * unit_f32(rng) as f64;
        Point::new(x, y)
    }
}
