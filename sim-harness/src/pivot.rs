//! Which leg a turning Kilobot pivots on: the turning geometry both worlds share.
//!
//! A Kilobot stands on three legs, one at the front and two at the rear. With one vibration
//! motor on it turns about one rear leg, so its centre swings around that leg. Where the leg
//! sits decides how far a turn moves the robot, and that is what a policy learns to use.
//!
//! - [`LegPivot::KILOBOT`], the default: the rear leg **on the inside of the turn**, 125.5° from
//!   the front leg about the centre, 17 mm from it. All three figures are Kilombo's
//!   (JIC-CSB/kilombo `src/skilobot.c`: `leg_angle = 125.5°`, "measured from kilobot PCB design
//!   files"; `radius = 17`, an `int`; `turn_bot_left/right` rotate about the leg on the side
//!   the robot turns towards, `display.c` draws those legs).
//! - [`LegPivot::LATERAL_OUTSIDE`]: a leg straight out to the side, 15 mm from the centre, on
//!   the outside of the turn. It is the rule this project's worlds used before and stays as a
//!   named alternative: which rule a given robot follows is for a lab to see, and a policy
//!   should not break under either.
//!
//! A robot-to-robot spread of the geometry is a [`PivotRange`], drawn per robot.
//!
//! This module owns the geometry and its draw; it knows nothing of ticks, units or worlds
//! (lengths are in whatever unit the caller's positions use).

use crate::rng::{unit_f32, WorldRng};
use serde::{Deserialize, Serialize};

/// Which of the two rear legs a one-motor turn pivots on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PivotSide {
    /// The leg on the side the robot turns towards (Kilombo's rule).
    Inside,
    /// The leg on the other side.
    Outside,
}

/// The leg a turn pivots on: its side, its angle from the front and its distance from the
/// centre (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegPivot {
    /// Inside or outside of the turn.
    pub side: PivotSide,
    /// Angle of the pivot leg from the front, about the centre, degrees (`0..=180`).
    pub angle_deg: f64,
    /// Distance of the pivot leg from the centre (mm in the Kilobot world).
    pub radius: f64,
}

impl LegPivot {
    /// The Kilobot's own geometry, in mm (module docs).
    pub const KILOBOT: LegPivot = LegPivot {
        side: PivotSide::Inside,
        angle_deg: 125.5,
        radius: 17.0,
    };

    /// The earlier rule, in mm: a leg 90° from the front, 15 mm out, outside the turn.
    pub const LATERAL_OUTSIDE: LegPivot = LegPivot {
        side: PivotSide::Outside,
        angle_deg: 90.0,
        radius: 15.0,
    };

    /// The same geometry with its radius in another unit (`factor` of those per mm).
    pub fn scaled(self, factor: f64) -> Self {
        LegPivot {
            radius: self.radius * factor,
            ..self
        }
    }

    /// Checks the figures: an angle within `0..=180`, a finite radius `>= 0`.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.angle_deg.is_finite() && (0.0..=180.0).contains(&self.angle_deg)) {
            return Err(format!(
                "leg angle {} is not within 0..=180 degrees",
                self.angle_deg
            ));
        }
        if !(self.radius.is_finite() && self.radius >= 0.0) {
            return Err(format!("leg radius {} is not a length >= 0", self.radius));
        }
        Ok(())
    }

    /// Angle of the pivot leg in the body frame (counter-clockwise from the heading), radians,
    /// for a counter-clockwise turn (`ccw`) or a clockwise one. At 90° it is exactly `±π/2`.
    pub fn body_angle(&self, ccw: bool) -> f64 {
        let a = if self.angle_deg == 90.0 {
            core::f64::consts::FRAC_PI_2
        } else {
            self.angle_deg.to_radians()
        };
        // Inside a counter-clockwise turn is the robot's left (positive angles).
        if (self.side == PivotSide::Inside) == ccw {
            a
        } else {
            -a
        }
    }

    /// The pivot leg's position in the body frame (`x` forward, `y` left) for a turn of that
    /// sense; at 90° its `x` is exactly 0.
    pub fn body_offset(&self, ccw: bool) -> [f64; 2] {
        let a = self.body_angle(ccw);
        let (s, c) = if a.abs() == core::f64::consts::FRAC_PI_2 {
            (a.signum(), 0.0)
        } else {
            a.sin_cos()
        };
        [self.radius * c, self.radius * s]
    }
}

/// A per-robot spread of the turning geometry: each robot's side, angle and radius drawn
/// independently (uniform ranges; the side inside with probability `inside_share`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PivotRange {
    /// Probability that a robot pivots on the inside leg.
    pub inside_share: f64,
    /// Leg angle from the front, degrees, `[lo, hi]`.
    pub angle_deg: (f64, f64),
    /// Leg distance from the centre, `[lo, hi]` (mm in the Kilobot world).
    pub radius: (f64, f64),
}

impl PivotRange {
    /// Both named rules and everything between them, in mm.
    pub const KILOBOT_AND_LATERAL: PivotRange = PivotRange {
        inside_share: 0.5,
        angle_deg: (90.0, 125.5),
        radius: (15.0, 17.0),
    };

    /// The same range with its radii in another unit (`factor` of those per mm).
    pub fn scaled(self, factor: f64) -> Self {
        PivotRange {
            radius: (self.radius.0 * factor, self.radius.1 * factor),
            ..self
        }
    }

    /// Checks the share and both ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.inside_share) {
            return Err(format!(
                "inside share {} is not within 0..=1",
                self.inside_share
            ));
        }
        let (a, r) = (self.angle_deg, self.radius);
        if !(a.0 >= 0.0 && a.0 <= a.1 && a.1 <= 180.0) {
            return Err(format!(
                "leg angle range [{}, {}] is not [lo, hi] within 0..=180 degrees",
                a.0, a.1
            ));
        }
        if !(r.0 >= 0.0 && r.0 <= r.1 && r.1.is_finite()) {
            return Err(format!(
                "leg radius range [{}, {}] is not [lo, hi] with 0 <= lo",
                r.0, r.1
            ));
        }
        Ok(())
    }

    /// One robot's geometry from three uniform draws in `[0, 1)`: side, angle, radius.
    pub fn pick(&self, [side, angle, radius]: [f64; 3]) -> LegPivot {
        let lerp = |(lo, hi): (f64, f64), u: f64| lo + (hi - lo) * u;
        LegPivot {
            side: if side < self.inside_share {
                PivotSide::Inside
            } else {
                PivotSide::Outside
            },
            angle_deg: lerp(self.angle_deg, angle),
            radius: lerp(self.radius, radius),
        }
    }

    /// One robot's geometry drawn from `rng`: [`pick`](Self::pick) over three uniform draws,
    /// side first (the order both worlds' streams rely on).
    pub fn draw(&self, rng: &mut WorldRng) -> LegPivot {
        let mut u = || unit_f32(rng) as f64;
        self.pick([u(), u(), u()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kilobot_leg_is_on_the_inside_rear_and_the_lateral_one_outside() {
        let k = LegPivot::KILOBOT;
        // Turning left (counter-clockwise): the left rear leg, behind the centre.
        let [x, y] = k.body_offset(true);
        assert!(x < 0.0 && y > 0.0);
        assert!(((x * x + y * y).sqrt() - 17.0).abs() < 1e-12);
        assert!((y.atan2(x).to_degrees() - 125.5).abs() < 1e-9);
        // Turning right: the right rear leg.
        let [x, y] = k.body_offset(false);
        assert!(x < 0.0 && y < 0.0);
        // The lateral rule: exactly to the side, on the outside.
        assert_eq!(LegPivot::LATERAL_OUTSIDE.body_offset(true), [0.0, -15.0]);
        assert_eq!(LegPivot::LATERAL_OUTSIDE.body_offset(false), [0.0, 15.0]);
        assert_eq!(
            LegPivot::LATERAL_OUTSIDE.body_angle(true),
            -core::f64::consts::FRAC_PI_2
        );
    }

    #[test]
    fn a_range_covers_both_rules_and_refuses_bad_figures() {
        let r = PivotRange::KILOBOT_AND_LATERAL;
        assert!(r.validate().is_ok());
        let inside = r.pick([0.0, 1.0, 1.0]);
        assert_eq!(inside, LegPivot::KILOBOT);
        let outside = r.pick([0.99, 0.0, 0.0]);
        assert_eq!(outside, LegPivot::LATERAL_OUTSIDE);
        for bad in [
            PivotRange {
                inside_share: 1.5,
                ..r
            },
            PivotRange {
                angle_deg: (100.0, 90.0),
                ..r
            },
            PivotRange {
                radius: (-1.0, 2.0),
                ..r
            },
            PivotRange {
                angle_deg: (f64::NAN, 90.0),
                ..r
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        assert!(LegPivot {
            angle_deg: 181.0,
            ..LegPivot::KILOBOT
        }
        .validate()
        .is_err());
        assert!(LegPivot {
            radius: f64::INFINITY,
            ..LegPivot::KILOBOT
        }
        .validate()
        .is_err());
    }
}
