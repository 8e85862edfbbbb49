//! `libkilopolicy.a`: the robot firmware core behind a C ABI, for kilolib programs.
//!
//! kilolib owns the Kilobot's hardware (IR, motors, LED, timers and their interrupts); this
//! library owns the policy: it validates an image in program memory, keeps the neighbour
//! table and history, runs int8 inference and plans motor phases, exactly as the `robot`
//! binary does (same `firmware::Controller`, same capacity). The header is
//! `include/kilopolicy.h`; `example/` shows the whole bot program and its build line. Built
//! with the `streaming` feature it is `libkilopolicy-streaming.a`, which also runs streaming
//! images (format version 2); without, it refuses them (fault 3) and keeps its flash.
//!
//! It must not touch hardware registers, define interrupt vectors or any of kilolib's names
//! (kilolib's would clash: `cargo xtask avr-report` lists the archive's symbols and fails on
//! either), allocate, or panic. Every entry point is meant for the main loop: kilolib calls
//! `message_rx` from its receive interrupt, so the C side queues messages and hands them to
//! [`kp_message_rx`] from `loop()` (see the example).
//!
//! The state is one static controller (a kilolib program runs one robot): its address is a
//! constant, which on the AVR is what keeps the code small (a controller behind a pointer
//! costs about 750 B more flash, as every field past 63 bytes needs pointer arithmetic). The
//! host build (`kilopolicy-host`) adds the `kp_robot_*` calls, whose state the program owns,
//! for simulators that run many robots in one process; the logic behind both is [`api`],
//! one source file for both builds. Apart from the policy, the `kp_calibrate_*` calls
//! (`calibrate.rs`) let a program measure the robot's turn rate for EEPROM 0xC0.
#![no_std]

mod api;
mod calibrate;

pub use api::{KpConfig, KpOutput};
use core::ptr::addr_of_mut;
use firmware::message::MESSAGE_LEN;
use firmware::ControllerConfig;
use robot_avr::progmem::Progmem;
use robot_avr::KiloController;

static mut CONTROLLER: KiloController = KiloController::empty(ControllerConfig::ZERO);

fn controller() -> &'static mut KiloController {
    // SAFETY: the library's contract is that every entry point runs in the main loop, one at
    // a time, so no two references are live together.
    unsafe { &mut *addr_of_mut!(CONTROLLER) }
}

/// Both `kp_init` calls, out of line: one copy of the controller's set-up.
#[inline(never)]
fn start(image: Progmem, config: Option<&KpConfig>) -> u8 {
    api::init(controller(), image, config);
    kp_status()
}

/// `uint8_t kp_init(const uint8_t *image, uint16_t len, const kp_config_t *config)`:
/// validates the image (a `PROGMEM` array, e.g. from the exporter's `--c-header`) and
/// starts the controller. Returns 0 when the policy runs, else the fault's blink code (the
/// controller then keeps the motors off and blinks red).
///
/// # Safety
/// `image..image + len` must be program memory; `config` a valid pointer or NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_init(image: *const u8, len: u16, config: *const KpConfig) -> u8 {
    // SAFETY: the caller's contract above.
    let (image, config) = unsafe { (Progmem::from_raw(image as u16, len), config.as_ref()) };
    start(image, config)
}

/// `uint8_t kp_init_from_region(const kp_config_t *config)`: as [`kp_init`] for the image
/// flashed at the policy region (`KP_POLICY_REGION_ADDR`, the exporter's `--hex`).
///
/// # Safety
/// `config` must be a valid pointer or NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_init_from_region(config: *const KpConfig) -> u8 {
    // SAFETY: the caller's contract above.
    let config = unsafe { config.as_ref() };
    start(Progmem::policy_region(), config)
}

/// `uint8_t kp_status(void)`: 0 while the policy runs, else the fault's blink code
/// (1 no image, 2 bad magic, 3 version, 4 CRC, 5 truncated, 6 too large, 7 bad shapes).
#[no_mangle]
pub extern "C" fn kp_status() -> u8 {
    api::status(controller())
}

/// `uint8_t kp_neighbours(void)`: neighbours the robot currently knows (for debugging
/// output; the robot itself shows them on its LED).
#[no_mangle]
pub extern "C" fn kp_neighbours() -> u8 {
    api::neighbours(controller())
}

/// `uint8_t kp_message_rx(const kp_message_t *msg, uint16_t distance_mm)`: a received
/// message (`message_t`, 12 bytes) and `estimate_distance()`'s result. Returns 1 when it
/// was a valid neighbour message, 0 when ignored (bad CRC, other type, our own, NULL).
///
/// # Safety
/// `msg` must point to 12 readable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_message_rx(msg: *const [u8; MESSAGE_LEN], distance_mm: u16) -> u8 {
    // SAFETY: the caller's contract above.
    api::message_rx(controller(), unsafe { msg.as_ref() }, distance_mm)
}

/// `void kp_step(uint32_t kilo_ticks, kp_output_t *out)`: one pass of the main loop at
/// `kilo_ticks`; fills `out` with the motor duties, colour and whether the message changed.
///
/// # Safety
/// `out` must point to a writable `kp_output_t` or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_step(kilo_ticks: u32, out: *mut KpOutput) {
    // SAFETY: the caller's contract above.
    api::step(controller(), kilo_ticks, unsafe { out.as_mut() })
}

/// `void kp_message_tx(kp_message_t *out)`: copies the message to transmit (CRC filled,
/// ready for kilolib's `message_tx`).
///
/// # Safety
/// `out` must point to 12 writable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_message_tx(out: *mut [u8; MESSAGE_LEN]) {
    // SAFETY: the caller's contract above.
    api::message_tx(controller(), unsafe { out.as_mut() })
}

/// `void kp_set_rates(uint8_t turn_rate_deg_s, uint8_t forward_speed_tenth_mm_s)`: sizes
/// the motion schedule for the robot's own speeds (after `kp_init`); 0 or 0xFF leaves a rate
/// as it is.
#[no_mangle]
pub extern "C" fn kp_set_rates(turn_rate_deg_s: u8, forward_speed_tenth_mm_s: u8) {
    api::set_rates(controller(), turn_rate_deg_s, forward_speed_tenth_mm_s)
}
