//! The motor model: how a tick of PWM duties `(left, right)` moves a Kilobot's body.
//!
//! This module owns the per-robot motor traits (speed and turn-rate multipliers, best duties)
//! and the pose update; the model and its defaults are documented on
//! [`MotorModel`].

use super::arena::Point;
use super::config::{MotorModel, TICKS_PER_SECOND};
use crate::pivot::LegPivot;
use crate::rng::{normal_f32, unit_f32, WorldRng};
use firmware::motion::{Calibration, StoredRates};

/// A body's pose: centre in mm, heading in radians (counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Centre, mm.
    pub pos: Point,
    /// Heading, radians.
    pub heading: f64,
}

/// How one robot's motors differ from the nominal robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotTraits {
    /// Forward speed multiplier.
    pub speed: f64,
    /// Counter-clockwise (left motor) turn-rate multiplier.
    pub turn_left: f64,
    /// Clockwise (right motor) turn-rate multiplier.
    pub turn_right: f64,
    /// The duties at which this robot's motors work best (its true calibration).
    pub optimum: [f64; 4],
    /// What its EEPROM holds at the rate cells: blank, or (with
    /// [`MotorModel::rates_stored`]) its mean turn rate and its forward speed as a
    /// calibration run would measure them.
    pub stored_rates: StoredRates,
    /// The leg its one-motor turns pivot on (the model's, or drawn from its `pivot_range`).
    pub pivot: LegPivot,
}

impl RobotTraits {
    /// A nominal robot whose best duties are exactly `stored`, on the Kilobot's legs.
    pub fn nominal(stored: &Calibration) -> Self {
        RobotTraits {
            speed: 1.0,
            turn_left: 1.0,
            turn_right: 1.0,
            optimum: [
                stored.turn_left as f64,
                stored.turn_right as f64,
                stored.straight_left as f64,
                stored.straight_right as f64,
            ],
            stored_rates: StoredRates::BLANK,
            pivot: LegPivot::KILOBOT,
        }
    }

    /// Draws a robot around `stored` with the model's spreads.
    pub fn draw(model: &MotorModel, stored: &Calibration, rng: &mut WorldRng) -> Self {
        let mut t = RobotTraits {
            pivot: model.pivot,
            ..RobotTraits::nominal(stored)
        };
        let mult = |spread: f64, rng: &mut WorldRng| {
            (1.0 + spread * normal_f32(rng) as f64).clamp(0.3, 1.7)
        };
        t.speed = mult(model.speed_spread, rng);
        t.turn_left = mult(model.turn_spread, rng);
        t.turn_right = mult(model.turn_spread, rng);
        for o in &mut t.optimum {
            *o += model.calibration_error_duty * normal_f32(rng) as f64;
        }
        let rate = |(lo, hi): (f64, f64), nominal: f64, rng: &mut WorldRng| {
            (lo + (hi - lo) * unit_f32(rng) as f64) / nominal.max(1e-9)
        };
        if let Some(range) = model.turn_rate_range_deg_s {
            let k = rate(range, model.turn_rate_deg_s, rng);
            t.turn_left *= k;
            t.turn_right *= k;
        }
        if let Some(range) = model.forward_speed_range_mm_s {
            t.speed *= rate(range, model.forward_speed_mm_s, rng);
        }
        if model.rates_stored {
            let byte = |v: f64| v.round().clamp(0.0, 255.0) as u8;
            t.stored_rates = StoredRates {
                turn_deg_s: byte(model.turn_rate_deg_s * (t.turn_left + t.turn_right) / 2.0),
                forward_tenth_mm_s: byte(10.0 * model.forward_speed_mm_s * t.speed),
            };
        }
        // Drawn last, so a model without a range draws exactly what it drew before.
        if let Some(range) = model.pivot_range {
            t.pivot = range.draw(rng);
        }
        t
    }
}

/// Which motors are spinning (a motor started from rest needs a spin-up kick).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MotorState {
    /// Left motor running.
    pub left: bool,
    /// Right motor running.
    pub right: bool,
}

/// Effectiveness of a running motor at `duty` when its best duty is `optimum`: 1 at the
/// optimum, falling linearly to 0 at `tolerance` PWM steps away.
pub fn effectiveness(duty: u8, optimum: f64, tolerance: f64) -> f64 {
    if tolerance <= 0.0 {
        return if (duty as f64 - optimum).abs() < 0.5 {
            1.0
        } else {
            0.0
        };
    }
    (1.0 - (duty as f64 - optimum).abs() / tolerance).max(0.0)
}

impl MotorModel {
    /// Forward distance per tick at full effectiveness, mm.
    pub fn mm_per_tick(&self) -> f64 {
        self.forward_speed_mm_s / TICKS_PER_SECOND
    }

    /// Turn per tick at full effectiveness, radians.
    pub fn rad_per_tick(&self) -> f64 {
        self.turn_rate_deg_s.to_radians() / TICKS_PER_SECOND
    }

    /// Updates which motors run for duties `(left, right)`.
    pub fn update_state(&self, state: &mut MotorState, left: u8, right: u8) {
        let start = |running: bool, duty: u8| {
            duty > 0 && (running || !self.require_spinup || duty >= self.spinup_duty)
        };
        state.left = start(state.left, left);
        state.right = start(state.right, right);
    }

    /// Moves `pose` by one tick of duties `(left, right)`; returns whether the body moved.
    pub fn step(
        &self,
        traits: &RobotTraits,
        state: &mut MotorState,
        pose: &mut Pose,
        (left, right): (u8, u8),
        rng: &mut WorldRng,
    ) -> bool {
        self.update_state(state, left, right);
        let tol = self.duty_tolerance;
        let [opt_tl, opt_tr, opt_sl, opt_sr] = traits.optimum;
        let (dist, turn, pivot_turn) = match (state.left, state.right) {
            (true, true) => {
                let el = effectiveness(left, opt_sl, tol);
                let er = effectiveness(right, opt_sr, tol);
                let v = self.mm_per_tick() * traits.speed * (el + er) / 2.0;
                let w =
                    self.rad_per_tick() * (el * traits.turn_left - er * traits.turn_right) / 2.0;
                (v, w, None)
            }
            (true, false) => {
                let e = effectiveness(left, opt_tl, tol);
                (0.0, self.rad_per_tick() * traits.turn_left * e, Some(true))
            }
            (false, true) => {
                let e = effectiveness(right, opt_tr, tol);
                (
                    0.0,
                    -self.rad_per_tick() * traits.turn_right * e,
                    Some(false),
                )
            }
            (false, false) => return false,
        };
        if dist == 0.0 && turn == 0.0 {
            return false;
        }
        let noise = (1.0 + self.speed_noise * normal_f32(rng) as f64).max(0.0);
        let jitter = self.heading_noise_rad * normal_f32(rng) as f64;
        let (dist, turn) = (dist * noise, turn * noise);
        if let Some(ccw) = pivot_turn {
            // The leg's direction from the centre (its angle from the heading for this sense
            // of turn), then a rigid rotation of the body about it.
            let leg = traits.pivot;
            let side = pose.heading + leg.body_angle(ccw);
            let pivot = pose.pos + Point::new(side.cos(), side.sin()) * leg.radius;
            let arm = pose.pos - pivot;
            let (s, c) = turn.sin_cos();
            pose.pos = pivot + Point::new(c * arm.x - s * arm.y, s * arm.x + c * arm.y);
            pose.heading += turn;
        } else {
            // Forward along the mean heading of the tick (drift turns it slightly).
            let mid = pose.heading + turn / 2.0;
            pose.pos += Point::new(mid.cos(), mid.sin()) * dist;
            pose.heading += turn;
        }
        pose.heading = wrap_angle(pose.heading + jitter);
        true
    }
}

/// An angle wrapped into `(-π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let x = a + PI;
    // `rem_euclid` returns `x` itself for `x` in `[0, τ)` (the usual case: a small turn);
    // skipping its `fmod` there gives the same bits.
    let r = if (0.0..TAU).contains(&x) {
        x
    } else {
        x.rem_euclid(TAU)
    };
    let w = r - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}
