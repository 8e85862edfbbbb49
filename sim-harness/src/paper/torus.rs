//! Torus geometry: wrapping coordinates and headings, and the shorter-way-round offset between
//! two points. The one place the paper world measures distances.

use core::f32::consts::{PI, TAU};

/// A square torus of side `side`, coordinates in `[-side/2, side/2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Torus {
    side: f32,
    half: f32,
}

impl Torus {
    /// A torus of side `side` (positive).
    pub fn new(side: f32) -> Self {
        Torus {
            side,
            half: side * 0.5,
        }
    }

    /// Side L.
    pub fn side(&self) -> f32 {
        self.side
    }

    /// Wraps a coordinate into `[-L/2, L/2)`: the paper's `((v + L/2) mod L) - L/2`.
    #[inline]
    pub fn wrap(&self, v: f32) -> f32 {
        let mut w = v;
        if w >= self.half {
            w -= self.side;
        } else if w < -self.half {
            w += self.side;
        }
        if !(-self.half..self.half).contains(&w) {
            w = (v + self.half).rem_euclid(self.side) - self.half;
        }
        // rem_euclid can round up to exactly L; keep the half-open interval.
        if w >= self.half {
            w -= self.side;
        }
        if w < -self.half {
            w = -self.half;
        }
        w
    }

    /// The offset `a - b` along one axis, the shorter way round (`|result| <= L/2`), for two
    /// coordinates already in `[-L/2, L/2)`.
    #[inline(always)]
    pub fn fold(&self, a: f32, b: f32) -> f32 {
        let d = a - b;
        if d > self.half {
            d - self.side
        } else if d < -self.half {
            d + self.side
        } else {
            d
        }
    }

    /// Squared torus distance between `(ax, ay)` and `(bx, by)`.
    #[inline(always)]
    pub fn dist2(&self, ax: f32, ay: f32, bx: f32, by: f32) -> f32 {
        let dx = self.fold(ax, bx);
        let dy = self.fold(ay, by);
        dx * dx + dy * dy
    }

    /// `[cos(2πv/L), sin(2πv/L)]`: a coordinate with no jump at the seam.
    #[inline]
    pub fn circle(&self, v: f32) -> [f32; 2] {
        let (s, c) = (TAU * v / self.side).sin_cos();
        [c, s]
    }
}

/// Wraps a heading into `[-π, π)`.
#[inline]
pub fn wrap_angle(phi: f32) -> f32 {
    let mut w = phi;
    if w >= PI {
        w -= TAU;
    } else if w < -PI {
        w += TAU;
    }
    if !(-PI..PI).contains(&w) {
        w = (phi + PI).rem_euclid(TAU) - PI;
    }
    if w >= PI {
        w -= TAU;
    }
    if w < -PI {
        w = -PI;
    }
    w
}
