//! A [`Controller`] wired to its hardware ([`Hal`]): the main loop's one pass and the receive
//! callback, the same on the robot and in the harness.

use crate::hal::{Hal, MotorCommand};
use crate::inference::{Actor, Int8Network, WeightStore};
use crate::message::KiloMessage;
use crate::{Controller, ControllerConfig};

/// A controller wired to its hardware.
pub struct Robot<H, S, const N: usize, const HIST: usize, const W: usize> {
    /// The hardware.
    pub hal: H,
    /// The logic.
    pub controller: Controller<S, N, HIST, W>,
}

impl<H: Hal, S: WeightStore, const N: usize, const HIST: usize, const W: usize>
    Robot<H, S, N, HIST, W>
{
    /// Validates the image, seeds the controller from the HAL's randomness and sizes the
    /// motor schedule for the robot's stored speeds (where it has them).
    pub fn new(mut hal: H, image: S, mut config: ControllerConfig) -> Self {
        let seed = u16::from_le_bytes([hal.random_u8(), hal.random_u8()]);
        config.seed ^= seed;
        config.motion = config.motion.with_stored_rates(hal.stored_rates());
        let controller = Controller::new(image, config);
        hal.set_outgoing(&controller.outgoing());
        Robot { hal, controller }
    }

    /// Feeds a received message (kilolib's `message_rx`); corrupted ones are ignored.
    pub fn on_message(&mut self, msg: &KiloMessage, distance_mm: u16) -> bool {
        self.controller.on_raw_message(msg, distance_mm)
    }

    /// One pass of the main loop: read the clock, step, drive the hardware.
    pub fn tick(&mut self) -> MotorCommand {
        self.tick_with(&mut Int8Network)
    }

    /// [`tick`](Self::tick) with `actor` in place of the image's int8 network (see
    /// [`Controller::step_with`]).
    pub fn tick_with<A: Actor<S>>(&mut self, actor: &mut A) -> MotorCommand {
        let now = self.hal.ticks();
        let cmd = self.controller.step_with(now, actor);
        self.hal.set_motors(cmd.left, cmd.right);
        self.hal.set_led(cmd.led);
        if self.controller.take_outgoing_changed() {
            self.hal.set_outgoing(&self.controller.outgoing());
        }
        cmd
    }
}
