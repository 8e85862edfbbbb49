//! The robot firmware: validates the built-in policy image (in flash) and runs the controller
//! forever. A bad image leaves the controller in its fault state (motors off, red blinks).
#![no_std]
#![no_main]

use core::ptr::addr_of_mut;
use firmware::motion::MotionConfig;
use firmware::ControllerConfig;
use robot_avr::kilobot::{self, KiloHal, RxSlot};
use robot_avr::{reg, KiloController};

robot_avr::progmem!(static IMAGE = robot_avr::DEFAULT_IMAGE;);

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
    robot_avr::boot(slot, &mut hal, IMAGE.store(), config);
    let controller = slot;
    reg::enable_interrupts();
    loop {
        while let Some((msg, distance_mm)) = RxSlot::take() {
            controller.on_raw_message(&msg, distance_mm);
        }
        robot_avr::tick(&mut hal, controller);
    }
}
