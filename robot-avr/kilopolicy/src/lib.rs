//! `libkilopolicy.a`: the robot firmware core behind a C ABI, for kilolib programs.
//!
//! kilolib owns the Kilobot's hardware (IR, motors, LED, timers and their interrupts); this
//! library owns the policy: it validates an image in program memory, keeps the neighbour
//! table and history, runs int8 inference and plans motor phases, exactly as the `robot`
//! binary does (same `firmware::Controller`, same capacity). The header is
//! `include/kilopolicy.h`; `kilolib-example/` shows the whole bot program.
//!
//! It must not touch hardware registers or define interrupt vectors (kilolib's would clash),
//! allocate, or panic. Every entry point is meant for the main loop: kilolib calls
//! `message_rx` from its receive interrupt, so the C side queues messages and hands them to
//! [`kp_message_rx`] from `loop()` (see the example).
#![no_std]

use core::ptr::addr_of_mut;
use firmware::message::{KiloMessage, MESSAGE_LEN};
use firmware::motion::{Calibration, MotionConfig};
use firmware::{ControllerConfig, Status};
use robot_avr::progmem::Progmem;
use robot_avr::KiloController;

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
    /// [`kp_message_tx`]).
    pub message_changed: u8,
}

static mut CONTROLLER: KiloController = KiloController::empty(ControllerConfig::ZERO);

fn controller() -> &'static mut KiloController {
    // SAFETY: the library's contract is that every entry point runs in the main loop, one at
    // a time, so no two references are live together.
    unsafe { &mut *addr_of_mut!(CONTROLLER) }
}

fn config_of(c: Option<&KpConfig>) -> ControllerConfig {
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

fn start(image: Progmem, config: *const KpConfig) -> u8 {
    // SAFETY: the caller passes a valid `kp_config_t` or NULL.
    let config = config_of(unsafe { config.as_ref() });
    let c = controller();
    c.configure(config);
    c.load(image);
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
    start(unsafe { Progmem::from_raw(image as u16, len) }, config)
}

/// `uint8_t kp_init_from_region(const kp_config_t *config)`: as [`kp_init`] for the image
/// flashed at the policy region (`KP_POLICY_REGION_ADDR`, the exporter's `--hex`).
///
/// # Safety
/// `config` must be a valid pointer or NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_init_from_region(config: *const KpConfig) -> u8 {
    start(Progmem::policy_region(), config)
}

/// `uint8_t kp_status(void)`: 0 while the policy runs, else the fault's blink code
/// (1 no image, 2 bad magic, 3 version, 4 CRC, 5 truncated, 6 too large, 7 bad shapes).
#[no_mangle]
pub extern "C" fn kp_status() -> u8 {
    match controller().status() {
        Status::Running => 0,
        Status::Fault(f) => f.code(),
    }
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
    match unsafe { msg.as_ref() } {
        Some(bytes) => controller().on_raw_message(&KiloMessage(*bytes), distance_mm) as u8,
        None => 0,
    }
}

/// `void kp_step(uint32_t kilo_ticks, kp_output_t *out)`: one pass of the main loop at
/// `kilo_ticks`; fills `out` with the motor duties, colour and whether the message changed.
///
/// # Safety
/// `out` must point to a writable `kp_output_t` or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_step(kilo_ticks: u32, out: *mut KpOutput) {
    let c = controller();
    let cmd = c.step(kilo_ticks);
    let changed = c.take_outgoing_changed();
    // SAFETY: the caller's contract above.
    if let Some(out) = unsafe { out.as_mut() } {
        *out = KpOutput {
            left: cmd.left,
            right: cmd.right,
            color: cmd.led.packed(),
            message_changed: changed as u8,
        };
    }
}

/// `void kp_message_tx(kp_message_t *out)`: copies the message to transmit (CRC filled,
/// ready for kilolib's `message_tx`).
///
/// # Safety
/// `out` must point to 12 writable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_message_tx(out: *mut [u8; MESSAGE_LEN]) {
    let msg = controller().outgoing();
    // SAFETY: the caller's contract above.
    if let Some(out) = unsafe { out.as_mut() } {
        *out = msg.0;
    }
}
