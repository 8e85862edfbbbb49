//! The firmware-in-the-loop mailbox: the byte layout through which a harness drives a robot
//! binary running in an instruction-set simulator (the AVR `fitl` build in simavr).
//!
//! The robot side keeps one `[u8; MAILBOX_LEN]` in RAM under the symbol `FITL_MAILBOX`; the
//! harness reads and writes it between simulated instructions. Both sides use only the
//! offsets below, so the protocol is defined once. All numbers are little-endian.
//!
//! Protocol:
//! 1. The robot boots, writes [`MAGIC`] at [`MAGIC_AT`] and waits for [`STATE_AT`] to be
//!    [`STATE_CONFIGURED`].
//! 2. The harness writes the [`ControllerConfig`] ([`encode_config`]) at [`CONFIG_AT`] and
//!    sets the state; the robot validates its policy (from its flash), writes [`STATUS_AT`]
//!    (0 running, else the fault code), its first outgoing message, and state
//!    [`STATE_BOOTED`].
//! 3. For each request the harness writes up to [`RX_SLOTS`] received messages with their
//!    distances, [`COMMAND_AT`] (bit [`COMMAND_TICK`]: also run a main-loop pass at
//!    [`NOW_AT`]) and then increments [`REQUEST_AT`]; the robot handles the messages (bit i of
//!    [`ACCEPTED_AT`] tells whether message i was taken), runs the pass, writes the motor
//!    duties, LED and outgoing message, and copies the request number to [`DONE_AT`].

use crate::motion::{Calibration, MotionConfig};
use crate::ControllerConfig;

/// Written by the robot when it waits for its configuration ("FK").
pub const MAGIC: u16 = 0x4B46;
/// [`MAGIC`], u16.
pub const MAGIC_AT: usize = 0;
/// Boot state, u8.
pub const STATE_AT: usize = 2;
/// The harness has written the configuration.
pub const STATE_CONFIGURED: u8 = 1;
/// The robot has validated its policy and is ready for requests.
pub const STATE_BOOTED: u8 = 2;
/// Request counter, u8 (harness).
pub const REQUEST_AT: usize = 3;
/// Last request done, u8 (robot).
pub const DONE_AT: usize = 4;
/// 0 while the policy runs, else the fault's blink code, u8 (robot).
pub const STATUS_AT: usize = 5;
/// The controller configuration, [`CONFIG_LEN`] bytes (harness).
pub const CONFIG_AT: usize = 6;
/// Bytes of an encoded configuration.
pub const CONFIG_LEN: usize = 19;
/// kilo_ticks of the pass, u32 (harness).
pub const NOW_AT: usize = CONFIG_AT + CONFIG_LEN;
/// Request flags, u8 (harness).
pub const COMMAND_AT: usize = NOW_AT + 4;
/// Run one main-loop pass after the messages.
pub const COMMAND_TICK: u8 = 1;
/// Messages in this request, u8 (harness).
pub const RX_COUNT_AT: usize = COMMAND_AT + 1;
/// Messages one request carries.
pub const RX_SLOTS: usize = 4;
/// Slot i: 12 message bytes then the distance in mm (u16), at `RX_AT + i * RX_SLOT_LEN`.
pub const RX_AT: usize = RX_COUNT_AT + 1;
/// Bytes of one receive slot.
pub const RX_SLOT_LEN: usize = crate::message::MESSAGE_LEN + 2;
/// Bit i set: message i was a valid neighbour message (robot).
pub const ACCEPTED_AT: usize = RX_AT + RX_SLOTS * RX_SLOT_LEN;
/// Left, right duty and the packed LED colour, 3 × u8 (robot).
pub const OUTPUT_AT: usize = ACCEPTED_AT + 1;
/// The message being broadcast, 12 bytes (robot).
pub const OUTGOING_AT: usize = OUTPUT_AT + 3;
/// Bytes of the mailbox.
pub const MAILBOX_LEN: usize = OUTGOING_AT + crate::message::MESSAGE_LEN;

/// The configuration as mailbox bytes.
pub fn encode_config(c: &ControllerConfig) -> [u8; CONFIG_LEN] {
    let m = &c.motion;
    let cal = &m.calibration;
    let mut b = [0u8; CONFIG_LEN];
    b[0..2].copy_from_slice(&c.robot_id.to_le_bytes());
    b[2..6].copy_from_slice(&c.neighbour_max_age.to_le_bytes());
    b[6..8].copy_from_slice(&c.seed.to_le_bytes());
    b[8] = c.start_jitter;
    b[9..11].copy_from_slice(&m.turn_ticks_per_step_q8.to_le_bytes());
    b[11..13].copy_from_slice(&m.forward_ticks_per_step_q8.to_le_bytes());
    b[13] = m.spinup_ticks;
    b[14] = m.min_period_ticks;
    b[15..19].copy_from_slice(&[
        cal.turn_left,
        cal.turn_right,
        cal.straight_left,
        cal.straight_right,
    ]);
    b
}

/// The configuration from mailbox bytes (every byte pattern is some configuration).
pub fn decode_config(b: &[u8; CONFIG_LEN]) -> ControllerConfig {
    let u16_at = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
    ControllerConfig {
        robot_id: u16_at(0),
        neighbour_max_age: u32::from_le_bytes([b[2], b[3], b[4], b[5]]),
        seed: u16_at(6),
        start_jitter: b[8],
        motion: MotionConfig {
            turn_ticks_per_step_q8: u16_at(9),
            forward_ticks_per_step_q8: u16_at(11),
            spinup_ticks: b[13],
            min_period_ticks: b[14],
            calibration: Calibration {
                turn_left: b[15],
                turn_right: b[16],
                straight_left: b[17],
                straight_right: b[18],
            },
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_round_trips() {
        let mut c = ControllerConfig::DEFAULT;
        c.robot_id = 0xBEEF;
        c.neighbour_max_age = 0x0102_0304;
        c.seed = 0xA55A;
        c.motion.calibration.straight_right = 99;
        assert_eq!(decode_config(&encode_config(&c)), c);
    }

    #[test]
    fn layout_is_packed_and_ordered() {
        assert_eq!(NOW_AT, 25);
        assert_eq!(RX_AT, 31);
        assert_eq!(ACCEPTED_AT, 31 + 4 * 14);
        assert_eq!(MAILBOX_LEN, OUTGOING_AT + 12);
        const {
            assert!(
                MAILBOX_LEN < 128,
                "the mailbox must stay small in 2 KB of SRAM"
            )
        };
    }
}
