//! `libkilopolicy_host.a`: the Kilobot library's C API (`robot-avr/kilopolicy/include/
//! kilopolicy.h`) built for the host, for simulators that run every robot in one process
//! (Kilombo, ARGoS's Kilobot plugin).
//!
//! It owns the per-robot variant of the API: each robot's state is a `kp_robot_t` the
//! program owns (Kilombo keeps it in the robot's `USERDATA`) and passes to every
//! `kp_robot_*` call, so robots never share anything. The logic behind every call is the
//! AVR library's own (`robot-avr/kilopolicy/src/api.rs`, included here by path) over the
//! same `firmware::Controller` capacity as the robot, so a simulated robot acts exactly as
//! a Kilobot does. It also answers the single-robot `kp_*` calls (one static robot), for
//! kilolib programs run on a host.
//!
//! It must not allocate, keep per-robot state anywhere but in `kp_robot_t`, or panic
//! across the C boundary; the image a robot was started with must outlive it (the
//! controller reads its weights in place).

#[path = "../../robot-avr/kilopolicy/src/api.rs"]
mod api;

pub use api::{Calibrator, KpConfig, KpOutput};
use firmware::message::MESSAGE_LEN;
use firmware::{Controller, ControllerConfig};
use std::ptr::addr_of_mut;

/// The robot's capacity (`robot_avr::NEIGHBOURS`, `HISTORY_BYTES`, `WIDTH`): a host robot
/// runs exactly the images a Kilobot runs.
pub const NEIGHBOURS: usize = 8;
/// See [`NEIGHBOURS`].
pub const HISTORY_BYTES: usize = 260;
/// See [`NEIGHBOURS`].
pub const WIDTH: usize = 32;

/// One robot's state: the controller over an image the program keeps alive.
pub type HostController = Controller<&'static [u8], NEIGHBOURS, HISTORY_BYTES, WIDTH>;

/// `KP_ROBOT_SIZE` in the header (host builds): bytes of a `kp_robot_t`.
pub const KP_ROBOT_SIZE: usize = 1024;
/// `kp_robot_t`'s alignment in the header (a union with `uint64_t` and `void *`).
pub const KP_ROBOT_ALIGN: usize = 8;
const _: () = assert!(std::mem::size_of::<HostController>() <= KP_ROBOT_SIZE);
const _: () = assert!(std::mem::align_of::<HostController>() <= KP_ROBOT_ALIGN);

/// The image bytes at `image`, or none for NULL or an empty length.
///
/// # Safety
/// `image..image + len` must be readable for as long as the robot runs.
unsafe fn image_of(image: *const u8, len: u16) -> &'static [u8] {
    if image.is_null() || len == 0 {
        &[]
    } else {
        // SAFETY: the caller's contract above.
        unsafe { std::slice::from_raw_parts(image, len as usize) }
    }
}

/// `size_t kp_robot_size(void)`: bytes of robot state this build uses (at most
/// `sizeof(kp_robot_t)`).
#[no_mangle]
pub extern "C" fn kp_robot_size() -> usize {
    std::mem::size_of::<HostController>()
}

/// `uint8_t kp_robot_init(kp_robot_t *robot, const uint8_t *image, uint16_t len,
/// const kp_config_t *config)`: starts the robot at `robot` (any bytes before the call)
/// with the image at `image`, as `kp_init`. Returns 0 when the policy runs, else the
/// fault's blink code; 0xFF for a NULL robot.
///
/// # Safety
/// `robot` must point to a writable, 8-byte aligned `kp_robot_t` or be NULL; the image must
/// stay readable while the robot runs; `config` a valid pointer or NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_init(
    robot: *mut HostController,
    image: *const u8,
    len: u16,
    config: *const KpConfig,
) -> u8 {
    if robot.is_null() {
        return 0xFF;
    }
    // SAFETY: the caller's contract above; the write makes the bytes a controller.
    unsafe {
        robot.write(HostController::empty(ControllerConfig::ZERO));
        let c = &mut *robot;
        api::init(c, image_of(image, len), config.as_ref());
        api::status(c)
    }
}

/// `uint8_t kp_robot_status(const kp_robot_t *robot)`: 0 while the policy runs, else the
/// fault's blink code; 0xFF for NULL.
///
/// # Safety
/// `robot` must have been started by [`kp_robot_init`] or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_status(robot: *const HostController) -> u8 {
    // SAFETY: the caller's contract above.
    unsafe { robot.as_ref() }.map_or(0xFF, api::status)
}

/// `uint8_t kp_robot_neighbours(const kp_robot_t *robot)`: neighbours the robot knows
/// (what the simulator shows; a Kilobot has no call for it, it shows its LED).
///
/// # Safety
/// As [`kp_robot_status`].
#[no_mangle]
pub unsafe extern "C" fn kp_robot_neighbours(robot: *const HostController) -> u8 {
    // SAFETY: the caller's contract above.
    unsafe { robot.as_ref() }.map_or(0, api::neighbours)
}

/// `uint8_t kp_robot_message_rx(kp_robot_t *robot, const kp_message_t *msg,
/// uint16_t distance_mm)`: a message the robot received; 1 when it was a valid neighbour
/// message, 0 when ignored.
///
/// # Safety
/// As [`kp_robot_status`]; `msg` must point to 12 readable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_message_rx(
    robot: *mut HostController,
    msg: *const [u8; MESSAGE_LEN],
    distance_mm: u16,
) -> u8 {
    // SAFETY: the caller's contract above.
    match unsafe { robot.as_mut() } {
        Some(c) => api::message_rx(c, unsafe { msg.as_ref() }, distance_mm),
        None => 0,
    }
}

/// `void kp_robot_step(kp_robot_t *robot, uint32_t kilo_ticks, kp_output_t *out)`: one
/// pass of the robot's main loop.
///
/// # Safety
/// As [`kp_robot_status`]; `out` must point to a writable `kp_output_t` or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_step(
    robot: *mut HostController,
    kilo_ticks: u32,
    out: *mut KpOutput,
) {
    // SAFETY: the caller's contract above.
    if let Some(c) = unsafe { robot.as_mut() } {
        api::step(c, kilo_ticks, unsafe { out.as_mut() })
    }
}

/// `void kp_robot_message_tx(const kp_robot_t *robot, kp_message_t *out)`: the message the
/// robot transmits, CRC filled.
///
/// # Safety
/// As [`kp_robot_status`]; `out` must point to 12 writable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_message_tx(
    robot: *const HostController,
    out: *mut [u8; MESSAGE_LEN],
) {
    // SAFETY: the caller's contract above.
    if let Some(c) = unsafe { robot.as_ref() } {
        api::message_tx(c, unsafe { out.as_mut() })
    }
}

/// `void kp_robot_set_rates(kp_robot_t *robot, uint8_t turn_rate_deg_s, uint8_t
/// forward_speed_tenth_mm_s)`: sizes the robot's motion schedule for its own speeds (a
/// simulator's turn rate and forward speed); 0 or 0xFF leaves a rate as it is.
///
/// # Safety
/// As [`kp_robot_status`].
#[no_mangle]
pub unsafe extern "C" fn kp_robot_set_rates(
    robot: *mut HostController,
    turn_rate_deg_s: u8,
    forward_speed_tenth_mm_s: u8,
) {
    // SAFETY: the caller's contract above.
    if let Some(c) = unsafe { robot.as_mut() } {
        api::set_rates(c, turn_rate_deg_s, forward_speed_tenth_mm_s)
    }
}

/// `KP_CALIBRATOR_SIZE` in the header (host builds): bytes of a `kp_calibrator_t`.
pub const KP_CALIBRATOR_SIZE: usize = 1024;
const _: () = assert!(std::mem::size_of::<Calibrator>() <= KP_CALIBRATOR_SIZE);
const _: () = assert!(std::mem::align_of::<Calibrator>() <= KP_ROBOT_ALIGN);

/// `void kp_robot_calibrate_init(kp_calibrator_t *cal, const kp_config_t *config)`: starts
/// the turn-rate self-calibration in `cal` (any bytes before the call), as the AVR
/// library's `kp_calibrate_init`.
///
/// # Safety
/// `cal` must point to a writable, 8-byte aligned `kp_calibrator_t` or be NULL; `config` a
/// valid pointer or NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_calibrate_init(cal: *mut Calibrator, config: *const KpConfig) {
    if cal.is_null() {
        return;
    }
    // SAFETY: the caller's contract above; the write makes the bytes a calibrator.
    unsafe {
        cal.write(Calibrator::new(
            0,
            firmware::calibration::CalibrationConfig::ZERO,
        ));
        api::calibrate_init(&mut *cal, config.as_ref());
    }
}

/// `void kp_robot_calibrate_message_rx(kp_calibrator_t *cal, const kp_message_t *msg,
/// uint16_t distance_mm, uint32_t kilo_ticks)`.
///
/// # Safety
/// `cal` must have been started by [`kp_robot_calibrate_init`] or be NULL; `msg` must point
/// to 12 readable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_calibrate_message_rx(
    cal: *mut Calibrator,
    msg: *const [u8; MESSAGE_LEN],
    distance_mm: u16,
    kilo_ticks: u32,
) {
    // SAFETY: the caller's contract above.
    if let Some(c) = unsafe { cal.as_mut() } {
        api::calibrate_message_rx(c, unsafe { msg.as_ref() }, distance_mm, kilo_ticks)
    }
}

/// `uint8_t kp_robot_calibrate_step(kp_calibrator_t *cal, uint32_t kilo_ticks, kp_output_t
/// *out)`: 0 while running, then 1 measured, 2 reference, 3 failed; 0xFF for NULL.
///
/// # Safety
/// As [`kp_robot_calibrate_message_rx`]; `out` must point to a writable `kp_output_t` or
/// be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_calibrate_step(
    cal: *mut Calibrator,
    kilo_ticks: u32,
    out: *mut KpOutput,
) -> u8 {
    // SAFETY: the caller's contract above.
    match unsafe { cal.as_mut() } {
        Some(c) => api::calibrate_step(c, kilo_ticks, unsafe { out.as_mut() }),
        None => 0xFF,
    }
}

/// `uint8_t kp_robot_calibrate_rate(const kp_calibrator_t *cal)`: the measured turn rate,
/// °/s; 0xFF until measured (or for NULL).
///
/// # Safety
/// As [`kp_robot_calibrate_message_rx`].
#[no_mangle]
pub unsafe extern "C" fn kp_robot_calibrate_rate(cal: *const Calibrator) -> u8 {
    // SAFETY: the caller's contract above.
    unsafe { cal.as_ref() }.map_or(0xFF, api::calibrate_rate)
}

/// `uint8_t kp_robot_calibrate_message_tx(const kp_calibrator_t *cal, kp_message_t *out)`:
/// 1 and the message to send once done; 0 while running (or for NULL).
///
/// # Safety
/// As [`kp_robot_calibrate_message_rx`]; `out` must point to 12 writable bytes or be NULL.
#[no_mangle]
pub unsafe extern "C" fn kp_robot_calibrate_message_tx(
    cal: *const Calibrator,
    out: *mut [u8; MESSAGE_LEN],
) -> u8 {
    // SAFETY: the caller's contract above.
    match unsafe { cal.as_ref() } {
        Some(c) => api::calibrate_message_tx(c, unsafe { out.as_mut() }),
        None => 0,
    }
}

/// The single robot of the `kp_*` calls.
static mut ROBOT: HostController = HostController::empty(ControllerConfig::ZERO);

fn robot() -> *mut HostController {
    addr_of_mut!(ROBOT)
}

/// `uint8_t kp_init(const uint8_t *image, uint16_t len, const kp_config_t *config)`:
/// [`kp_robot_init`] for the one static robot.
///
/// # Safety
/// As [`kp_robot_init`]; the `kp_*` calls must not run concurrently.
#[no_mangle]
pub unsafe extern "C" fn kp_init(image: *const u8, len: u16, config: *const KpConfig) -> u8 {
    // SAFETY: the caller's contract above.
    unsafe { kp_robot_init(robot(), image, len, config) }
}

/// `uint8_t kp_status(void)`: [`kp_robot_status`] of the static robot.
#[no_mangle]
pub extern "C" fn kp_status() -> u8 {
    // SAFETY: the static robot is always a valid controller.
    unsafe { kp_robot_status(robot()) }
}

/// `uint8_t kp_neighbours(void)`: [`kp_robot_neighbours`] of the static robot.
#[no_mangle]
pub extern "C" fn kp_neighbours() -> u8 {
    // SAFETY: the static robot is always a valid controller.
    unsafe { kp_robot_neighbours(robot()) }
}

/// `uint8_t kp_message_rx(const kp_message_t *msg, uint16_t distance_mm)`.
///
/// # Safety
/// As [`kp_robot_message_rx`].
#[no_mangle]
pub unsafe extern "C" fn kp_message_rx(msg: *const [u8; MESSAGE_LEN], distance_mm: u16) -> u8 {
    // SAFETY: the caller's contract above.
    unsafe { kp_robot_message_rx(robot(), msg, distance_mm) }
}

/// `void kp_step(uint32_t kilo_ticks, kp_output_t *out)`.
///
/// # Safety
/// As [`kp_robot_step`].
#[no_mangle]
pub unsafe extern "C" fn kp_step(kilo_ticks: u32, out: *mut KpOutput) {
    // SAFETY: the caller's contract above.
    unsafe { kp_robot_step(robot(), kilo_ticks, out) }
}

/// `void kp_message_tx(kp_message_t *out)`.
///
/// # Safety
/// As [`kp_robot_message_tx`].
#[no_mangle]
pub unsafe extern "C" fn kp_message_tx(out: *mut [u8; MESSAGE_LEN]) {
    // SAFETY: the caller's contract above.
    unsafe { kp_robot_message_tx(robot(), out) }
}

/// `void kp_set_rates(uint8_t turn_rate_deg_s, uint8_t forward_speed_tenth_mm_s)`.
#[no_mangle]
pub extern "C" fn kp_set_rates(turn_rate_deg_s: u8, forward_speed_tenth_mm_s: u8) {
    // SAFETY: the static robot is always a valid controller.
    unsafe { kp_robot_set_rates(robot(), turn_rate_deg_s, forward_speed_tenth_mm_s) }
}
