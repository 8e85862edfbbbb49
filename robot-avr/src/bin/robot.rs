//! The robot firmware: validates the policy image flashed at the policy region
//! (`policy_format::KILOBOT_POLICY_ADDR`, written separately: see the exporter's `--hex`) and
//! runs the controller forever. The firmware is built once and runs any image that fits its
//! capacity; a bad or missing image leaves the controller in its fault state (motors off, red
//! blinks of the fault code).
#![no_std]
#![no_main]
#![feature(abi_avr_interrupt)]

use core::ptr::addr_of_mut;
use firmware::motion::MotionConfig;
use firmware::ControllerConfig;
use robot_avr::kilobot::{self, KiloHal, RxSlot};
use robot_avr::progmem::Progmem;
use robot_avr::{reg, KiloController};

robot_avr::kilobot_tick_vector!();

// The controller lives in .bss, not in main's frame: AVR reaches stack slots past 63 bytes
// only through long pointer arithmetic, and a by-value controller was copied several times
// over in the frame (2 KB of stack, more than the chip has).
static mut CONTROLLER: KiloController = KiloController::empty(ControllerConfig::ZERO);

#[no_mangle]
pub extern "C" fn main() -> ! {
    kilobot::init();
    let mut hal = KiloHal::new();
    let config = ControllerConfig {
        robot_id: kilobot::uid(),
        motion: MotionConfig {
            calibration: kilobot::calibration(),
            ..MotionConfig::default()
        },
        ..ControllerConfig::default()
    };
    // SAFETY: the only reference to CONTROLLER, taken once before interrupts are enabled.
    let slot = unsafe { &mut *addr_of_mut!(CONTROLLER) };
    robot_avr::boot(slot, &mut hal, Progmem::policy_region(), config);
    let controller = slot;
    reg::enable_interrupts();
    loop {
        while let Some((msg, distance_mm)) = RxSlot::take() {
            controller.on_raw_message(&msg, distance_mm);
        }
        robot_avr::tick(&mut hal, controller);
    }
}
