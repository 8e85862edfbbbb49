//! The Cortex-M0 robot firmware: validates the built-in policy image (in flash) and runs the
//! controller forever, as robot-avr's `robot` binary. A bad image leaves the controller in its
//! fault state (motors off, red blinks). With the `defmt` feature it logs the boot outcome and
//! every control step over RTT; without it there is no logging code at all.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::ControllerConfig;
use robot_cortexm::{M0Controller, M0Hal, RxSlot};

#[entry]
fn main() -> ! {
    // cortex-m-rt turns this into a `&'static mut` taken once: the controller lives in .bss
    // (counted in the static RAM figure), not in main's frame.
    static mut CONTROLLER: M0Controller = M0Controller::empty(ControllerConfig::ZERO);
    let controller: &'static mut M0Controller = CONTROLLER;

    let mut hal = M0Hal::new();
    let config = ControllerConfig {
        robot_id: robot_cortexm::robot_id(),
        ..ControllerConfig::default()
    };
    robot_cortexm::boot(controller, &mut hal, robot_cortexm::image(), config);
    #[cfg(feature = "defmt")]
    log::boot(controller);

    // SAFETY: the only handle to the core peripherals, taken once at start-up.
    let core = unsafe { cortex_m::Peripherals::steal() };
    robot_cortexm::start_ticks(core.SYST);

    #[cfg(feature = "defmt")]
    let mut logged = controller.control_steps();
    loop {
        while let Some((msg, distance_mm)) = RxSlot::take() {
            controller.on_raw_message(&msg, distance_mm);
        }
        #[cfg(not(feature = "defmt"))]
        robot_cortexm::tick(&mut hal, controller);
        #[cfg(feature = "defmt")]
        {
            let cmd = robot_cortexm::tick(&mut hal, controller);
            log::step(controller, cmd, &mut logged);
        }
    }
}

/// RTT logging (the `defmt` feature): timestamps are kilo_ticks.
#[cfg(feature = "defmt")]
mod log {
    use defmt_rtt as _;
    use firmware::{MotorCommand, Status};
    use robot_cortexm::M0Controller;

    defmt::timestamp!("{=u32}", robot_cortexm::ticks());

    /// Whether the built-in policy was accepted, or the fault code the LED blinks.
    pub fn boot(controller: &M0Controller) {
        match controller.status() {
            Status::Running => defmt::info!("boot: policy ok"),
            Status::Fault(f) => defmt::info!("boot: policy fault, code {=u8}", f.code()),
        }
    }

    /// One line per control step: the new action and the motor command it produced.
    pub fn step(controller: &M0Controller, cmd: MotorCommand, logged: &mut u32) {
        let steps = controller.control_steps();
        if steps != *logged {
            *logged = steps;
            let a = controller.action();
            defmt::info!(
                "step {=u32}: action r={=i8} phi={=i8} -> motors L={=u8} R={=u8}",
                steps,
                a.r,
                a.phi,
                cmd.left,
                cmd.right
            );
        }
    }
}
