//! The simavr run of the turn-rate self-calibration (`firmware::calibration`), as compiled
//! for the robot: a robot turning at 19.9 °/s counter-clockwise and 24.0 °/s clockwise
//! (whole 1/65536 turns per tick) beside a reference whose distance follows a pivot circle
//! (52 mm from the leg, 15 mm leg offset; a 64-entry table), one message every 16 ticks.
//! Prints one `key=value` line over UART, then halts: the outcome, the stored rate (the
//! host's answer for the same inputs is 22 °/s; `cargo xtask avr-report` checks it), the
//! worst and mean cycles of a main-loop pass (`step`) and of a received sample, and the
//! stack peak.
#![no_std]
#![no_main]
#![feature(abi_avr_interrupt)]

use core::ptr::addr_of_mut;
use firmware::calibration::{CalibrationConfig, CalibrationStatus, Outcome, TurnCalibrator};
use firmware::message::{KiloMessage, Payload};
use robot_avr::{cycles, reg, stack, uart};

robot_avr::cycle_counter_vector!();

/// Distance (mm) from the reference at 1/64 turns of the pivot circle:
/// `√(52² + 15² − 2·52·15·cos θ)`, rounded.
const CIRCLE_MM: [u8; 64] = [
    37, 37, 37, 38, 39, 39, 40, 42, 43, 44, 45, 47, 48, 50, 51, 53, 54, 56, 57, 58, 59, 61, 62, 63,
    63, 64, 65, 66, 66, 66, 67, 67, 67, 67, 67, 66, 66, 66, 65, 64, 63, 63, 62, 61, 59, 58, 57, 56,
    54, 53, 51, 50, 48, 47, 45, 44, 43, 42, 40, 39, 39, 38, 37, 37,
];
/// Turn per tick in 1/65536 turns: 117 is 19.92 °/s, 141 is 24.01 °/s (31 ticks a second).
const CCW_PER_TICK: u16 = 117;
const CW_PER_TICK: u16 = 141;
/// Ticks simulated: listening, two spins and the turn between fit well inside.
const TICKS: u32 = 9_000;

static mut CALIBRATOR: TurnCalibrator<300> = TurnCalibrator::new(0, CalibrationConfig::ZERO);

#[no_mangle]
pub extern "C" fn main() -> ! {
    stack::paint();
    uart::init();
    cycles::start();
    reg::enable_interrupts();
    // SAFETY: the only reference to CALIBRATOR.
    let cal = unsafe { &mut *addr_of_mut!(CALIBRATOR) };
    cal.restart(1, CalibrationConfig::DEFAULT);
    let reference = KiloMessage::encode(Payload {
        sender: 7,
        flags: 0,
    });
    let mut angle: u16 = 0;
    let (mut worst, mut total, mut rx_worst) = (0u32, 0u32, 0u32);
    let mut now = 0u32;
    while now < TICKS {
        if now % 16 == 3 {
            let d = CIRCLE_MM[(angle >> 10) as usize & 63];
            let t0 = cycles::now();
            cal.on_message(&reference, d as u16, now);
            rx_worst = rx_worst.max(cycles::now().wrapping_sub(t0));
        }
        let t0 = cycles::now();
        let cmd = cal.step(now);
        let spent = cycles::now().wrapping_sub(t0);
        worst = worst.max(spent);
        total = total.wrapping_add(spent);
        match (cmd.left, cmd.right) {
            (l, 0) if l > 0 && l < 255 => angle = angle.wrapping_add(CCW_PER_TICK),
            (0, r) if r > 0 && r < 255 => angle = angle.wrapping_sub(CW_PER_TICK),
            _ => {}
        }
        if let CalibrationStatus::Done(_) = cal.status() {
            break;
        }
        now += 1;
    }
    let (status, rate) = match cal.status() {
        CalibrationStatus::Done(Outcome::Measured(r)) => (1, r as u32),
        CalibrationStatus::Done(Outcome::Reference) => (2, 0),
        CalibrationStatus::Done(Outcome::Failed) => (3, 0),
        _ => (0, 0),
    };
    uart::field("calibration_status", status);
    uart::field("calibration_rate", rate);
    uart::field("calibration_ticks", now);
    uart::field("calibration_step_cycles", worst);
    uart::field("calibration_step_cycles_mean", total / now.max(1));
    uart::field("calibration_rx_cycles", rx_worst);
    uart::field("calibration_stack_peak", stack::peak() as u32);
    uart::newline();
    uart::str("done\n");
    reg::halt()
}
