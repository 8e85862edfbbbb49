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
