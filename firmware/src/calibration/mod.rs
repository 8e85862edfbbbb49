//! Self-calibration of the turn rate: a robot measures how fast it really turns, so it can
//! store the rate in EEPROM ([`crate::motion::EEPROM_TURN_RATE`]) and its schedule turns by
//! the angles the policy asks for.
//!
//! A Kilobot turns by pivoting on a rear leg 17 mm from its centre, so while it spins in
//! place its centre circles that leg, and the distance it measures to a robot standing still rises and
//! falls once per full turn. [`TurnCalibrator`] spins left, then right, records the distance
//! estimates of one stationary neighbour (the *reference*), and times the troughs:
//! `rate = 360° / period`. It needs no gyroscope, no camera and no overhead controller, only
//! one robot that stands still and transmits, such as one that finished its own calibration
//! (a finished calibrator stands still and transmits, so robots can calibrate one after the
//! other beside the first).
//!
//! This module owns the procedure, its submodule `troughs` the period estimate
//! ([`rotation_period_ticks`]). It does not write EEPROM (the robot program does, with the result of [`TurnCalibrator::rate`])
//! and shares nothing with the policy controller, so a program that never calibrates pays no
//! flash or RAM for it. Like the rest of the crate it never allocates, uses no floats and
//! never panics: too little signal, a reference that disappears or a motor that does not
//! turn ends in [`Outcome::Failed`] and leaves the EEPROM as it was.

use crate::hal::{Led, MotorCommand};
use crate::message::{KiloMessage, Payload};
use crate::motion::{Calibration, StoredRates};

mod troughs;
pub use troughs::{rotation_period_ticks, troughs_of, Troughs, MIN_DEVIATION_MM, TICKS_PER_SECOND};

/// How the calibration runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CalibrationConfig {
    /// Motor duties (kilolib's EEPROM calibration): the spin uses the turn duties, the ones
    /// the policy's schedule turns with.
    pub calibration: Calibration,
    /// Ticks to wait for a reference before becoming one (default 310, 10 s).
    pub listen_ticks: u16,
    /// Longest spin per direction, ticks (default 4,650, 150 s: four turns at 10°/s).
    pub max_spin_ticks: u16,
    /// Ticks after the start of a spin whose samples are dropped while the motor comes up to
    /// speed (default 16).
    pub settle_ticks: u16,
    /// Troughs timed before a direction counts as measured (default 4: three whole turns).
    pub troughs: u8,
    /// Tries before giving up (default 3): a spin that fails (the other leg's circle landed
    /// out of range, a burst of lost messages) starts the measurement over from both spins.
    pub attempts: u8,
}

impl CalibrationConfig {
    /// All zero: what a calibrator `static` holds until [`TurnCalibrator::restart`]
    /// configures it (all-zero bytes land in `.bss`, not in flash).
    pub const ZERO: CalibrationConfig = CalibrationConfig {
        calibration: Calibration {
            turn_left: 0,
            turn_right: 0,
            straight_left: 0,
            straight_right: 0,
        },
        listen_ticks: 0,
        max_spin_ticks: 0,
        settle_ticks: 0,
        troughs: 0,
        attempts: 0,
    };

    /// The defaults, usable in const context.
    pub const DEFAULT: CalibrationConfig = CalibrationConfig {
        calibration: Calibration::TYPICAL,
        listen_ticks: 310,
        max_spin_ticks: 4_650,
        settle_ticks: 16,
        troughs: 4,
        attempts: 3,
    };
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How a calibration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Both directions measured; the mean turn rate, °/s (what EEPROM 0xC0 should hold).
    Measured(u8),
    /// Nobody was heard while listening: this robot stands still and transmits, a reference
    /// for the others (it has measured nothing).
    Reference,
    /// No usable signal (reference lost, no pivot swing, too few turns): nothing to store.
    Failed,
}

/// Where the calibration is.
// Tag first, `Listening` = 0: an idle calibrator is all zero bytes (`.bss` on the robot).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum CalibrationStatus {
    /// Waiting to hear a reference.
    Listening,
    /// Spinning counter-clockwise (`false`) or clockwise (`true`) beside the reference.
    Spinning {
        /// Whether this is the clockwise (second) spin.
        clockwise: bool,
    },
    /// Finished.
    Done(Outcome),
}

/// The self-calibration procedure over `S` distance samples per spin (3 bytes each; 300
/// hold a 150 s spin at the usual two messages a second).
///
/// Invariant: `len <= S`, and `at[..len]` ascends (samples are appended in tick order).
#[derive(Debug, Clone)]
pub struct TurnCalibrator<const S: usize> {
    config: CalibrationConfig,
    own_id: u16,
    status: CalibrationStatus,
    phase_start: Option<u32>,
    reference: Option<u16>,
    at: [u16; S],
    distance: [u8; S],
    len: usize,
    counter_clockwise_q4: u16,
    turned_back_at: Option<u32>,
    attempt: u8,
    looked_at: usize,
    kicked: bool,
}

/// The pivot legs' distance from the centre, mm: a Kilobot's rear legs stand 125.5° either side
/// of its front leg, 17 mm out (the figures Kilombo takes from the PCB design files), and a
/// one-motor turn pivots on the rear leg inside the turn.
pub const LEG_RADIUS_MM: u32 = 17;
/// The two rear legs' distance apart, mm: `2 · 17 · sin 125.5°` = 27.7.
pub const LEG_SEPARATION_MM: u32 = 28;
/// At a trough of the counter-clockwise spin the centre lies between its pivot (the left rear
/// leg) and the reference; the right rear leg, the next spin's pivot, then bears this many
/// degrees clockwise of the reference as seen from the pivot (`125.5° − 90°`).
pub const OTHER_LEG_BEARING_DEG: u32 = 35;
/// Where the second spin's pivot leg should be, mm from the reference: its circle (±17 mm)
/// then stays clear of contact (33 mm) and mostly inside the IR range (70 mm).
pub const SECOND_PIVOT_MM: u32 = 55;
/// cos(5°·k) × 256 for k = 0..=36.
const COS_Q8: [i16; 37] = [
    256, 255, 252, 247, 241, 232, 222, 210, 196, 181, 165, 147, 128, 108, 88, 66, 44, 22, 0, -22,
    -44, -66, -88, -108, -128, -147, -165, -181, -196, -210, -222, -232, -241, -247, -252, -255,
    -256,
];

/// Degrees past a trough of the first (counter-clockwise) spin at which to stop it, `0..360`,
/// so the other leg ([`LEG_SEPARATION_MM`] from the first pivot, `pivot_mm` from the
/// reference) lands [`SECOND_PIVOT_MM`] from the reference. At `θ` past the trough that leg
/// bears `θ − β` from the reference (`β` = [`OTHER_LEG_BEARING_DEG`]), so it is
/// `√(P² + s² − 2·P·s·cos(θ − β))` away: `θ = β − acos((P² + s² − 55²) / (2·P·s))`, in 5°
/// steps, the acos clamped to the turn.
pub fn stop_phase_deg(pivot_mm: u32) -> u32 {
    let p = pivot_mm.clamp(1, 1_000) as i32;
    let sep = LEG_SEPARATION_MM as i32;
    let target = SECOND_PIVOT_MM as i32;
    let cos_q8 = ((p * p + sep * sep - target * target) * 256)
        .checked_div(2 * sep * p)
        .unwrap_or(256);
    let k = COS_Q8
        .iter()
        .position(|&c| (c as i32) <= cos_q8)
        .unwrap_or(36);
    (OTHER_LEG_BEARING_DEG + 360 - 5 * k as u32) % 360
}

/// Duty of the spin-up kick, as kilolib's `spinup_motors`.
const KICK_DUTY: u8 = 255;

impl<const S: usize> TurnCalibrator<S> {
    /// A calibrator that starts listening at its first [`step`](Self::step).
    pub const fn new(own_id: u16, config: CalibrationConfig) -> Self {
        TurnCalibrator {
            config,
            own_id,
            status: CalibrationStatus::Listening,
            phase_start: None,
            reference: None,
            at: [0; S],
            distance: [0; S],
            len: 0,
            counter_clockwise_q4: 0,
            turned_back_at: None,
            attempt: 0,
            looked_at: 0,
            kicked: false,
        }
    }

    /// Starts over for robot `own_id` with `config`, in place (on the robot the calibrator
    /// is a `static` of about 900 B, too large to build on the stack and copy).
    pub fn restart(&mut self, own_id: u16, config: CalibrationConfig) {
        self.config = config;
        self.own_id = own_id;
        self.status = CalibrationStatus::Listening;
        self.phase_start = None;
        self.reference = None;
        self.len = 0;
        self.counter_clockwise_q4 = 0;
        self.turned_back_at = None;
        self.attempt = 0;
        self.looked_at = 0;
        self.kicked = false;
    }

    /// Where the calibration is.
    pub fn status(&self) -> CalibrationStatus {
        self.status
    }

    /// The current spin's samples: ticks since its start, distance estimates (mm).
    pub fn samples(&self) -> (&[u16], &[u8]) {
        let at = self.at.get(..self.len).unwrap_or(&[]);
        (at, self.distance.get(..self.len).unwrap_or(&[]))
    }

    /// The measured rate as the EEPROM cells should hold it (forward speed blank: this
    /// procedure does not measure it), once the calibration has measured one.
    pub fn rate(&self) -> Option<StoredRates> {
        match self.status {
            CalibrationStatus::Done(Outcome::Measured(t)) => Some(StoredRates {
                turn_deg_s: t,
                ..StoredRates::BLANK
            }),
            _ => None,
        }
    }

    /// The message to transmit: once done, a plain swarm message so the robot serves as a
    /// reference for the next; nothing while listening or spinning (a moving robot would
    /// spoil another's measurement).
    pub fn outgoing(&self) -> Option<KiloMessage> {
        matches!(self.status, CalibrationStatus::Done(_)).then(|| {
            KiloMessage::encode(Payload {
                sender: self.own_id,
                flags: 0,
            })
        })
    }

    /// A received message and its distance estimate; returns whether it was kept as a
    /// sample. The first valid sender heard becomes the reference; anything else (corrupt,
    /// foreign type, another sender, our own id) is ignored.
    pub fn on_message(&mut self, msg: &KiloMessage, distance_mm: u16, now: u32) -> bool {
        let Some(p) = msg.decode() else {
            return false;
        };
        if p.sender == self.own_id || self.reference.is_some_and(|r| r != p.sender) {
            return false;
        }
        match self.status {
            CalibrationStatus::Listening => {
                self.reference = Some(p.sender);
                false
            }
            CalibrationStatus::Spinning { .. } => {
                let Some(start) = self.phase_start else {
                    return false;
                };
                let since = now.wrapping_sub(start);
                if since < self.config.settle_ticks as u32 {
                    return false;
                }
                let slot = (self.at.get_mut(self.len), self.distance.get_mut(self.len));
                let (Some(at), Some(distance)) = slot else {
                    return false;
                };
                *at = since.min(u16::MAX as u32) as u16;
                *distance = distance_mm.min(255) as u8;
                self.len += 1;
                true
            }
            CalibrationStatus::Done(_) => false,
        }
    }

    /// One pass of the main loop at `now`: advances the procedure and says what the motors
    /// and LED do (blue listening, red/green blinking while spinning, then green when
    /// measured, white as a reference, red when failed; motors off once done).
    pub fn step(&mut self, now: u32) -> MotorCommand {
        let start = *self.phase_start.get_or_insert(now);
        let elapsed = now.wrapping_sub(start);
        match self.status {
            CalibrationStatus::Listening => {
                if self.reference.is_some() {
                    self.begin_spin(false, now);
                } else if elapsed >= self.config.listen_ticks as u32 {
                    self.status = CalibrationStatus::Done(Outcome::Reference);
                }
            }
            CalibrationStatus::Spinning { clockwise } => {
                let out_of_time = elapsed >= self.config.max_spin_ticks as u32 || self.len >= S;
                if let Some(end) = self.turned_back_at {
                    // Measured: spin on to where the other leg's spin should start.
                    if now.wrapping_sub(end) < u32::MAX / 2 {
                        self.begin_spin(true, now);
                    }
                } else if self.len != self.looked_at || out_of_time {
                    // Only when a sample arrived (twice a second), not every pass of the loop.
                    self.looked_at = self.len;
                    let (at, distance) = self.samples();
                    let troughs = troughs_of(at, distance);
                    if troughs.count >= self.config.troughs || out_of_time {
                        self.finish_spin(clockwise, &troughs, start, elapsed);
                    }
                }
            }
            CalibrationStatus::Done(_) => {}
        }
        self.command(now)
    }

    fn finish_spin(&mut self, clockwise: bool, troughs: &Troughs, start: u32, elapsed: u32) {
        match (troughs.rate_q4(), troughs.period_ticks_q4(), clockwise) {
            (Some(ccw), Some(p), false) => {
                self.counter_clockwise_q4 = ccw as u16;
                // The other spin pivots on the other rear leg: stop where that leg is the
                // right distance from the reference (see [`stop_phase_deg`]). The phase comes
                // from the last trough, so neither a rate error nor heading drift adds up
                // over the turns: only the last turn's drift counts.
                let p = p.max(1);
                let pivot = troughs.last_depth_mm as u32 + LEG_RADIUS_MM;
                // The trough is confirmed only half a turn on: a phase already behind is
                // taken a turn later.
                let mut back = troughs.last_q4 + p * stop_phase_deg(pivot) / 360;
                while back < elapsed * 16 {
                    back += p;
                }
                self.turned_back_at = Some(start.wrapping_add(back.div_ceil(16)));
            }
            (Some(cw), _, true) => {
                // The mean of the two, rounded once (°/s × 16 until here).
                let sum = self.counter_clockwise_q4 as u32 + cw;
                let mean = ((sum + 16) / 32) as u8;
                self.status = CalibrationStatus::Done(Outcome::Measured(mean));
            }
            _ if self.attempt + 1 < self.config.attempts => {
                self.attempt += 1;
                self.begin_spin(false, start.wrapping_add(elapsed));
            }
            _ => self.status = CalibrationStatus::Done(Outcome::Failed),
        }
    }

    fn begin_spin(&mut self, clockwise: bool, now: u32) {
        self.turned_back_at = None;
        self.looked_at = 0;
        self.status = CalibrationStatus::Spinning { clockwise };
        self.phase_start = Some(now);
        self.len = 0;
        self.kicked = false;
    }

    fn command(&mut self, now: u32) -> MotorCommand {
        let blink = now & 16 != 0;
        let (left, right, led) = match self.status {
            CalibrationStatus::Listening => (0, 0, Led::BLUE),
            CalibrationStatus::Spinning { clockwise } => {
                let duty = if self.kicked {
                    match clockwise {
                        false => self.config.calibration.turn_left,
                        true => self.config.calibration.turn_right,
                    }
                } else {
                    self.kicked = true;
                    KICK_DUTY
                };
                let led = if blink { Led::GREEN } else { Led::RED };
                match clockwise {
                    false => (duty, 0, led),
                    true => (0, duty, led),
                }
            }
            CalibrationStatus::Done(Outcome::Measured(_)) => (0, 0, Led::GREEN),
            CalibrationStatus::Done(Outcome::Reference) => (0, 0, Led { r: 3, g: 3, b: 3 }),
            CalibrationStatus::Done(Outcome::Failed) => (0, 0, Led::RED),
        };
        MotorCommand { left, right, led }
    }
}
