//! The C API's logic over one controller the caller names, shared word for word by the AVR
//! library (`robot-avr/kilopolicy`, one static controller in flash-and-SRAM terms) and the
//! host library (`kilopolicy-host`, which includes this file by path): both builds answer
//! the same calls with the same code, so a host program (Kilombo, ARGoS) sees exactly what a
//! Kilobot does.
//!
//! Everything here is `#[inline(always)]`: each exported entry point is one copy of it, for
//! the controller type of its target, and the static-instance entry points of the AVR build
//! compile to what they did before this module existed.

use firmware::calibration::{CalibrationConfig, CalibrationStatus, Outcome, TurnCalibrator};
use firmware::message::{KiloMessage, MESSAGE_LEN};
use firmware::motion::{Calibration, MotionConfig, StoredRates};
use firmware::{Controller, ControllerConfig, Status, WeightStore};

/// `kp_config_t`: who the robot is and how its motors are calibrated.
#[repr(C)]
pub struct KpConfig {
    /// `kilo_uid`.
    pub robot_id: u16,
    /// A random byte (`rand_hard()`), to desynchronise robots switched on together.
    pub seed: u8,
    /// `kilo_turn_left`; 0 keeps the typical value.
    pub turn_left: u8,
    /// `kilo_turn_right`; 0 keeps the typical value.
    pub turn_right: u8,
    /// `kilo_straight_left`; 0 keeps the typical value.
    pub straight_left: u8,
    /// `kilo_straight_right`; 0 keeps the typical value.
    pub straight_right: u8,
}

/// `kp_output_t`: what to do after a step.
#[repr(C)]
pub struct KpOutput {
    /// `set_motors` left duty.
    pub left: u8,
    /// `set_motors` right duty.
    pub right: u8,
    /// `set_color` byte (kilolib's `RGB(r, g, b)` packing).
    pub color: u8,
    /// 1 when the message to transmit changed since the last step (fetch it with
    /// `kp_message_tx`).
    pub message_changed: u8,
}

/// The controller configuration a `kp_config_t` (or NULL: the defaults) stands for.
#[inline(always)]
pub fn config_of(c: Option<&KpConfig>) -> ControllerConfig {
    let typical = Calibration::TYPICAL;
    let pick = |v: u8, default: u8| if v == 0 || v == 0xFF { default } else { v };
    let mut config = ControllerConfig::default();
    if let Some(c) = c {
        config.robot_id = c.robot_id;
        config.seed ^= u16::from(c.seed) << 8 | u16::from(c.seed);
        config.motion = MotionConfig {
            calibration: Calibration {
                turn_left: pick(c.turn_left, typical.turn_left),
                turn_right: pick(c.turn_right, typical.turn_right),
                straight_left: pick(c.straight_left, typical.straight_left),
                straight_right: pick(c.straight_right, typical.straight_right),
            },
            ..MotionConfig::default()
        };
    }
    config
}

/// `kp_status`: 0 while the policy runs, else the fault's blink code.
#[inline(always)]
pub fn status<S: WeightStore, const N: usize, const H: usize, const W: usize>(
    c: &Controller<S, N, H, W>,
) -> u8 {
    match c.status() {
        Status::Running => 0,
        Status::Fault(f) => f.code(),
    }
}

/// `kp_robot_neighbours`: neighbours in the table (at most `N`), as the last control step
/// left it plus those heard since.
#[inline(always)]
pub fn neighbours<S: WeightStore, const N: usize, const H: usize, const W: usize>(
    c: &Controller<S, N, H, W>,
) -> u8 {
    c.neighbours().iter().count() as u8
}

/// `kp_init`: configures `c` and validates `image` into it (its result is [`status`]).
#[inline(always)]
pub fn init<S: WeightStore, const N: usize, const H: usize, const W: usize>(
    c: &mut Controller<S, N, H, W>,
    image: S,
    config: Option<&KpConfig>,
) {
    c.configure(config_of(config));
    c.load(image);
}

/// `kp_set_rates`: sizes the motion schedule for the robot's own turn rate (°/s) and forward
/// speed (0.1 mm/s), as the robot firmware does from EEPROM 0xC0 and 0xC1; a blank (0xFF),
/// zero or implausible value leaves that rate as it is (nominal after `kp_init`: 45°/s,
/// 10 mm/s). A separate call, so a
/// program that never makes it pays no flash for it.
#[inline(always)]
pub fn set_rates<S: WeightStore, const N: usize, const H: usize, const W: usize>(
    c: &mut Controller<S, N, H, W>,
    turn_deg_s: u8,
    forward_tenth_mm_s: u8,
) {
    c.set_stored_rates(StoredRates {
        turn_deg_s,
        forward_tenth_mm_s,
    });
}

/// `kp_message_rx`: 1 when `msg` was a valid neighbour message, 0 when ignored.
#[inline(always)]
pub fn message_rx<S: WeightStore, const N: usize, const H: usize, const W: usize>(
    c: &mut Controller<S, N, H, W>,
    msg: Option<&[u8; MESSAGE_LEN]>,
    distance_mm: u16,
) -> u8 {
    match msg {
        Some(bytes) => c.on_raw_message(&KiloMessage(*bytes), distance_mm) as u8,
        None => 0,
    }
}

/// `kp_step`: one pass of the main loop at `kilo_ticks`, into `out` when there is one.
#[inline(always)]
pub fn step<S: WeightStore, const N: usize, const H: usize, const W: usize>(
    c: &mut Controller<S, N, H, W>,
    kilo_ticks: u32,
    out: Option<&mut KpOutput>,
) {
    let cmd = c.step(kilo_ticks);
    let changed = c.take_outgoing_changed();
    if let Some(out) = out {
        *out = KpOutput {
            left: cmd.left,
            right: cmd.right,
            color: cmd.led.packed(),
            message_changed: changed as u8,
        };
    }
}

/// `kp_message_tx`: the message to transmit, CRC filled, into `out` when there is one.
#[inline(always)]
pub fn message_tx<S: WeightStore, const N: usize, const H: usize, const W: usize>(
    c: &Controller<S, N, H, W>,
    out: Option<&mut [u8; MESSAGE_LEN]>,
) {
    if let Some(out) = out {
        *out = c.outgoing().0;
    }
}

/// Distance samples per spin of the turn-rate calibration: 150 s at two messages a second.
pub const CALIBRATION_SAMPLES: usize = 300;

/// The `kp_calibrate_*` calls' state (`kp_calibrator_t` on the host).
pub type Calibrator = TurnCalibrator<CALIBRATION_SAMPLES>;

/// `kp_calibrate_init`: restarts `c` for the robot `config` names, spinning at its turn
/// duties (0 or 0xFF: typical).
#[inline(always)]
pub fn calibrate_init(c: &mut Calibrator, config: Option<&KpConfig>) {
    // The same mapping as the policy's (`config_of`): id, and 0 or 0xFF keeps typical duties.
    let robot = config_of(config);
    let config = CalibrationConfig {
        calibration: robot.motion.calibration,
        ..CalibrationConfig::DEFAULT
    };
    c.restart(robot.robot_id, config);
}

/// `kp_calibrate_message_rx`: a received message, its distance and its arrival tick.
#[inline(always)]
pub fn calibrate_message_rx(
    c: &mut Calibrator,
    msg: Option<&[u8; MESSAGE_LEN]>,
    distance_mm: u16,
    kilo_ticks: u32,
) {
    if let Some(bytes) = msg {
        c.on_message(&KiloMessage(*bytes), distance_mm, kilo_ticks);
    }
}

/// `kp_calibrate_step`: one pass; 0 while running, 1 measured, 2 reference, 3 failed.
#[inline(always)]
pub fn calibrate_step(c: &mut Calibrator, kilo_ticks: u32, out: Option<&mut KpOutput>) -> u8 {
    let cmd = c.step(kilo_ticks);
    let status = match c.status() {
        CalibrationStatus::Listening | CalibrationStatus::Spinning { .. } => 0,
        CalibrationStatus::Done(Outcome::Measured(_)) => 1,
        CalibrationStatus::Done(Outcome::Reference) => 2,
        CalibrationStatus::Done(Outcome::Failed) => 3,
    };
    if let Some(out) = out {
        *out = KpOutput {
            left: cmd.left,
            right: cmd.right,
            color: cmd.led.packed(),
            message_changed: (status != 0) as u8,
        };
    }
    status
}

/// `kp_calibrate_rate`: the measured turn rate, °/s; 0xFF until one is measured.
#[inline(always)]
pub fn calibrate_rate(c: &Calibrator) -> u8 {
    c.rate().map_or(0xFF, |r| r.turn_deg_s)
}

/// `kp_calibrate_message_tx`: 1 and the message into `out` once done; 0 while running.
#[inline(always)]
pub fn calibrate_message_tx(c: &Calibrator, out: Option<&mut [u8; MESSAGE_LEN]>) -> u8 {
    match (c.outgoing(), out) {
        (Some(msg), Some(out)) => {
            *out = msg.0;
            1
        }
        _ => 0,
    }
}
