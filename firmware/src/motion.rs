//! From an action to a motor schedule: turn by `a_phi` at the calibrated turn rate, then drive
//! forward `a_r`, each phase preceded by a full-power spin-up kick as kilolib does.
//!
//! Time is in kilo_ticks (about 31 per second). The defaults assume kilolib's nominal speeds:
//! about 45°/s turning and about 1 cm/s forward, with 1 world unit = 17.5 mm.

use crate::inference::ActionQ;

/// Per-robot motor calibration, as kilolib stores it in EEPROM (PWM duty, 0..=255).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Calibration {
    /// Left motor duty for a left turn (right motor off).
    pub turn_left: u8,
    /// Right motor duty for a right turn (left motor off).
    pub turn_right: u8,
    /// Left motor duty when going straight.
    pub straight_left: u8,
    /// Right motor duty when going straight.
    pub straight_right: u8,
}

impl Calibration {
    /// Typical values of a calibrated Kilobot.
    pub const TYPICAL: Calibration = Calibration {
        turn_left: 70,
        turn_right: 70,
        straight_left: 70,
        straight_right: 70,
    };
}

impl Default for Calibration {
    fn default() -> Self {
        Self::TYPICAL
    }
}

/// How actions become motor phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotionConfig {
    /// kilo_ticks per step of `|phi|`, Q8. Default: π/127 rad per step at 45°/s and 31
    /// ticks/s is 0.977 ticks, so 250.
    pub turn_ticks_per_step_q8: u16,
    /// kilo_ticks per step of `r`, Q8. Default: 17.5 mm / 127 per step at 10 mm/s is 0.427
    /// ticks, so 109.
    pub forward_ticks_per_step_q8: u16,
    /// Full-power kick before each phase (kilolib's `spinup_motors` is 15 ms: one tick).
    pub spinup_ticks: u8,
    /// Shortest control step in ticks (default 16, one tx period): a policy that stands still
    /// re-decides twice a second instead of every tick, and its neighbours have been heard
    /// again by then.
    pub min_period_ticks: u8,
    /// Motor duties.
    pub calibration: Calibration,
}

impl MotionConfig {
    /// The defaults, usable in const context.
    pub const DEFAULT: MotionConfig = MotionConfig {
        turn_ticks_per_step_q8: 250,
        forward_ticks_per_step_q8: 109,
        spinup_ticks: 1,
        min_period_ticks: 16,
        calibration: Calibration::TYPICAL,
    };
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Where a robot keeps its own measured speeds in EEPROM, beside kilolib's calibration
/// bytes (kilolib uses 0x01, 0x05, 0x09, 0x0C, 0x14, 0x20..0x3B, 0x50..0x6B, 0x90 and
/// 0xB0..0xB1; 0xC0 and 0xC1 are free): the turn rate in °/s, then the forward speed in
/// 0.1 mm/s.
pub const EEPROM_TURN_RATE: u16 = 0xC0;
/// See [`EEPROM_TURN_RATE`].
pub const EEPROM_FORWARD_SPEED: u16 = 0xC1;

/// A robot's own speeds as its EEPROM stores them (raw bytes: a blank cell reads 0xFF).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StoredRates {
    /// Turn rate at the calibrated turn duties, °/s.
    pub turn_deg_s: u8,
    /// Forward speed at the calibrated straight duties, 0.1 mm/s.
    pub forward_tenth_mm_s: u8,
}

impl StoredRates {
    /// What an erased EEPROM holds: no rates, so the schedule keeps its nominal ones.
    pub const BLANK: StoredRates = StoredRates {
        turn_deg_s: 0xFF,
        forward_tenth_mm_s: 0xFF,
    };
    /// Turn rates a Kilobot can plausibly have, °/s; anything else is a blank or corrupt cell.
    pub const TURN_RANGE: core::ops::RangeInclusive<u8> = 5..=180;
    /// Forward speeds a Kilobot can plausibly have, 0.1 mm/s (2 to 25 mm/s).
    pub const FORWARD_RANGE: core::ops::RangeInclusive<u8> = 20..=250;

    /// The turn rate, if the stored byte is plausible.
    pub fn turn(&self) -> Option<u8> {
        // Comparisons, not `RangeInclusive::contains`: that one stays an out-of-line call
        // on the AVR, where the kilolib library counts every byte.
        let t = self.turn_deg_s;
        (t >= *Self::TURN_RANGE.start() && t <= *Self::TURN_RANGE.end()).then_some(t)
    }

    /// The forward speed, if the stored byte is plausible.
    pub fn forward(&self) -> Option<u8> {
        let f = self.forward_tenth_mm_s;
        (f >= *Self::FORWARD_RANGE.start() && f <= *Self::FORWARD_RANGE.end()).then_some(f)
    }
}

/// kilo_ticks per encoded step of `|phi|` (π/127 rad), Q8, at `deg_s` °/s and 31 ticks/s:
/// `(180/127) / deg_s · 31 · 256`, rounded (250 at 45°/s).
pub fn turn_ticks_q8(deg_s: u8) -> u16 {
    let d = 127 * deg_s.max(1) as u32;
    ((180 * 31 * 256 + d / 2) / d).min(u16::MAX as u32) as u16
}

/// kilo_ticks per encoded step of `r` (17.5 mm / 127), Q8, at `tenth_mm_s` × 0.1 mm/s and
/// 31 ticks/s: `(175/127) / tenth_mm_s · 31 · 256`, rounded (109 at 10 mm/s).
pub fn forward_ticks_q8(tenth_mm_s: u8) -> u16 {
    let d = 127 * tenth_mm_s.max(1) as u32;
    ((175 * 31 * 256 + d / 2) / d).min(u16::MAX as u32) as u16
}

impl MotionConfig {
    /// This configuration with the schedule sized for the robot's stored speeds; a blank or
    /// implausible byte keeps the corresponding rate as configured (the nominal 45°/s and
    /// 10 mm/s by default), each on its own.
    pub fn with_stored_rates(mut self, rates: StoredRates) -> Self {
        if let Some(t) = rates.turn() {
            self.turn_ticks_per_step_q8 = turn_ticks_q8(t);
        }
        if let Some(f) = rates.forward() {
            self.forward_ticks_per_step_q8 = forward_ticks_q8(f);
        }
        self
    }
}

/// What the motors do during one phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    /// Both motors off.
    Stop,
    /// Left motor only: the robot turns counter-clockwise (positive `phi`).
    TurnLeft,
    /// Right motor only: clockwise.
    TurnRight,
    /// Both motors.
    Forward,
}

/// The plan for one control step: a turn phase, then a forward phase, in ticks.
///
/// `turn` is [`Phase::Stop`] when there is no turn phase (so [`MotorSchedule::IDLE`] is all
/// zero bytes and a controller `static` lands in `.bss`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorSchedule {
    turn: Phase,
    turn_ticks: u16,
    forward_ticks: u16,
    spinup: u8,
}

impl Default for MotorSchedule {
    fn default() -> Self {
        Self::IDLE
    }
}

impl MotorSchedule {
    /// Nothing to do.
    pub const IDLE: MotorSchedule = MotorSchedule {
        turn: Phase::Stop,
        turn_ticks: 0,
        forward_ticks: 0,
        spinup: 0,
    };

    /// Plans `action`.
    pub fn plan(action: ActionQ, cfg: &MotionConfig) -> Self {
        let steps_phi = (action.phi as i16).unsigned_abs() as u32;
        let steps_r = action.r.max(0) as u32;
        let turn_ticks = ((steps_phi * cfg.turn_ticks_per_step_q8 as u32 + 128) >> 8) as u16;
        let forward_ticks = ((steps_r * cfg.forward_ticks_per_step_q8 as u32 + 128) >> 8) as u16;
        let turn = match action.phi {
            p if p > 0 && turn_ticks > 0 => Phase::TurnLeft,
            p if p < 0 && turn_ticks > 0 => Phase::TurnRight,
            _ => Phase::Stop,
        };
        MotorSchedule {
            turn,
            turn_ticks,
            forward_ticks,
            spinup: cfg.spinup_ticks,
        }
    }

    fn turn_span(&self) -> u32 {
        match self.turn {
            Phase::Stop => 0,
            _ => self.spinup as u32 + self.turn_ticks as u32,
        }
    }

    fn forward_span(&self) -> u32 {
        if self.forward_ticks > 0 {
            self.spinup as u32 + self.forward_ticks as u32
        } else {
            0
        }
    }

    /// Ticks the whole schedule lasts.
    pub fn duration(&self) -> u32 {
        self.turn_span() + self.forward_span()
    }

    /// Ticks spent turning (without the spin-up kick).
    pub fn turn_ticks(&self) -> u16 {
        self.turn_ticks
    }

    /// Ticks spent driving forward (without the spin-up kick).
    pub fn forward_ticks(&self) -> u16 {
        self.forward_ticks
    }

    /// The phase `elapsed` ticks into the schedule and whether it is a spin-up kick;
    /// `None` once the schedule is over.
    pub fn phase_at(&self, elapsed: u32) -> Option<(Phase, bool)> {
        let turn = self.turn_span();
        if elapsed < turn {
            return Some((self.turn, elapsed < self.spinup as u32));
        }
        let into_forward = elapsed - turn;
        if into_forward < self.forward_span() {
            return Some((Phase::Forward, into_forward < self.spinup as u32));
        }
        None
    }

    /// Motor duties `(left, right)` `elapsed` ticks in; `(0, 0)` once over.
    pub fn motors_at(&self, elapsed: u32, cal: &Calibration) -> (u8, u8) {
        match self.phase_at(elapsed) {
            None | Some((Phase::Stop, _)) => (0, 0),
            Some((Phase::TurnLeft, kick)) => (if kick { 255 } else { cal.turn_left }, 0),
            Some((Phase::TurnRight, kick)) => (0, if kick { 255 } else { cal.turn_right }),
            Some((Phase::Forward, true)) => (255, 255),
            Some((Phase::Forward, false)) => (cal.straight_left, cal.straight_right),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_rates_give_the_default_schedule() {
        assert_eq!(
            turn_ticks_q8(45),
            MotionConfig::DEFAULT.turn_ticks_per_step_q8
        );
        assert_eq!(
            forward_ticks_q8(100),
            MotionConfig::DEFAULT.forward_ticks_per_step_q8
        );
        let stored = StoredRates {
            turn_deg_s: 45,
            forward_tenth_mm_s: 100,
        };
        assert_eq!(
            MotionConfig::DEFAULT.with_stored_rates(stored),
            MotionConfig::DEFAULT
        );
    }

    #[test]
    fn a_slow_robot_turns_and_drives_for_longer() {
        let slow = MotionConfig::DEFAULT.with_stored_rates(StoredRates {
            turn_deg_s: 15,
            forward_tenth_mm_s: 50,
        });
        // Three times slower turning, half the speed: three times and twice the ticks.
        assert_eq!(slow.turn_ticks_per_step_q8, 750);
        assert_eq!(slow.forward_ticks_per_step_q8, 219);
        let action = ActionQ { r: 127, phi: -127 };
        let (a, b) = (
            MotorSchedule::plan(action, &MotionConfig::DEFAULT),
            MotorSchedule::plan(action, &slow),
        );
        assert_eq!(a.turn_ticks(), 124);
        assert_eq!(b.turn_ticks(), 372);
        assert_eq!((a.forward_ticks(), b.forward_ticks()), (54, 109));
    }

    #[test]
    fn blank_or_implausible_bytes_keep_the_configured_rates() {
        let custom = MotionConfig {
            turn_ticks_per_step_q8: 300,
            forward_ticks_per_step_q8: 120,
            ..MotionConfig::DEFAULT
        };
        for (t, f) in [(0xFF, 0xFF), (0, 0), (4, 19), (181, 251), (255, 0)] {
            let stored = StoredRates {
                turn_deg_s: t,
                forward_tenth_mm_s: f,
            };
            assert_eq!(custom.with_stored_rates(stored), custom, "{t} {f}");
        }
        assert_eq!(custom.with_stored_rates(StoredRates::BLANK), custom);
        // Each rate on its own: a good turn byte with a blank forward byte.
        let half = custom.with_stored_rates(StoredRates {
            turn_deg_s: 90,
            forward_tenth_mm_s: 0xFF,
        });
        assert_eq!(half.turn_ticks_per_step_q8, 125);
        assert_eq!(half.forward_ticks_per_step_q8, 120);
    }

    #[test]
    fn every_byte_gives_a_schedule_without_overflow() {
        for t in 0..=255u8 {
            for f in [0u8, 1, 20, 100, 250, 255] {
                let cfg = MotionConfig::DEFAULT.with_stored_rates(StoredRates {
                    turn_deg_s: t,
                    forward_tenth_mm_s: f,
                });
                let s = MotorSchedule::plan(ActionQ { r: 127, phi: 127 }, &cfg);
                assert!(s.duration() > 0 && s.duration() < 2_000, "{t} {f}");
            }
        }
        assert!(turn_ticks_q8(0) > 0 && forward_ticks_q8(0) > 0);
    }
}
