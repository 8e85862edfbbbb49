//! The turn-rate self-calibration (`firmware::calibration`) behind the C ABI: `kp_calibrate_*`,
//! for a kilolib program that measures the robot's turn rate and writes it to EEPROM 0xC0
//! (`example/calibrate_bot.c`). The logic is [`crate::api`]'s, shared with the host
//! library's `kp_robot_calibrate_*`; the state is a static of its own, apart from the policy
//! controller's, so a program that never calls these links neither their code nor their
//! 900 B.

use crate::api::{self, Calibrator, KpConfig, KpOutput};
use core::ptr::addr_of_mut;
use firmware::calibration::{CalibrationConfig, TurnCalibrator};
use firmware::message::MESSAGE_LEN;

// All zero until `kp_calibrate_init`, so it lands in `.bss` rather than costing flash.
static mut CALIBRATOR: Calibrator = TurnCalibrator::new(0, CalibrationConfig::ZERO);

fn calibrator() -> &'static mut Calibrator {
    // SAFETY: as the controller's: every entry point runs in the main loop, one at a time.
    unsafe { &mut *addr_of_mut!(CALIBRATOR) }
}

/// `void kp_calibrate_init(const kp_config_t *config)`: starts a calibration (listening for
/// a reference) for the robot `config` names, spinning at its turn duties (0 or 0xFF:
/// typical).
///
/// # Safety
/// `config` must be a valid pointer or NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_calibrate_init(config: *const KpConfig) {
    // SAFETY: the caller's contract above.
    api::calibrate_init(calibrator(), unsafe { config.as_ref() })
}

/// `void kp_calibrate_message_rx(const kp_message_t *msg, uint16_t distance_mm, uint32_t
/// kilo_ticks)`: a received message, its distance estimate and when it arrived.
///
/// # Safety
/// `msg` must point to 12 readable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_calibrate_message_rx(
    msg: *const [u8; MESSAGE_LEN],
    distance_mm: u16,
    kilo_ticks: u32,
) {
    // SAFETY: the caller's contract above.
    let msg = unsafe { msg.as_ref() };
    api::calibrate_message_rx(calibrator(), msg, distance_mm, kilo_ticks)
}

/// `uint8_t kp_calibrate_step(uint32_t kilo_ticks, kp_output_t *out)`: one pass of the main
/// loop; fills `out` (motors, colour; `message_changed` is 1 once there is a message to
/// send, see `kp_calibrate_message_tx`). Returns 0 while running, 1 measured (read
/// `kp_calibrate_rate`), 2 reference (heard nobody: stands still and transmits), 3 failed.
///
/// # Safety
/// `out` must point to a writable `kp_output_t` or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_calibrate_step(kilo_ticks: u32, out: *mut KpOutput) -> u8 {
    // SAFETY: the caller's contract above.
    api::calibrate_step(calibrator(), kilo_ticks, unsafe { out.as_mut() })
}

/// `uint8_t kp_calibrate_rate(void)`: the measured turn rate in °/s, for EEPROM 0xC0 (what
/// `kp_set_rates` reads); 0xFF (an erased cell) until one is measured.
#[no_mangle]
pub extern "C" fn kp_calibrate_rate() -> u8 {
    api::calibrate_rate(calibrator())
}

/// `uint8_t kp_calibrate_message_tx(kp_message_t *out)`: once done, the message that makes
/// this robot the next one's reference, into `out`; returns 1, or 0 while running (send
/// nothing: a spinning robot would spoil another's measurement).
///
/// # Safety
/// `out` must point to 12 writable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_calibrate_message_tx(out: *mut [u8; MESSAGE_LEN]) -> u8 {
    // SAFETY: the caller's contract above.
    api::calibrate_message_tx(calibrator(), unsafe { out.as_mut() })
}
