//! The hardware boundary. The robot binary implements [`Hal`] over registers and kilolib; the
//! harness implements it over its simulated world. Logic above it is the same for both.

use crate::inference::{Actor, Int8Network, WeightStore};
use crate::message::KiloMessage;
use crate::{Controller, ControllerConfig};

/// An LED colour as kilolib's `RGB(r, g, b)`: each channel `0..=3`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Led {
    /// Red, 0..=3.
    pub r: u8,
    /// Green, 0..=3.
    pub g: u8,
    /// Blue, 0..=3.
    pub b: u8,
}

impl Led {
    /// Off.
    pub const OFF: Led = Led { r: 0, g: 0, b: 0 };
    /// Red: a fault (blinking) or, in localization, "not yet localized".
    pub const RED: Led = Led { r: 3, g: 0, b: 0 };
    /// Green: localized, or in the graph task, someone in range.
    pub const GREEN: Led = Led { r: 0, g: 3, b: 0 };
    /// Blue: running, nobody in range.
    pub const BLUE: Led = Led { r: 0, g: 0, b: 3 };

    /// kilolib's packed colour byte (`r | g << 2 | b << 4`).
    pub fn packed(self) -> u8 {
        (self.r & 3) | (self.g & 3) << 2 | (self.b & 3) << 4
    }
}

/// What the robot should do right now.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MotorCommand {
    /// Left motor duty (0..=255).
    pub left: u8,
    /// Right motor duty (0..=255).
    pub right: u8,
    /// LED colour.
    pub led: Led,
}

/// The few things the controller needs from a robot.
pub trait Hal {
    /// kilo_ticks since boot (about 31 per second).
    fn ticks(&mut self) -> u32;
    /// Sets the motor duties.
    fn set_motors(&mut self, left: u8, right: u8);
    /// Sets the LED.
    fn set_led(&mut self, led: Led);
    /// Sets the message the IR transmitter sends from now on (kilolib's `message_tx`).
    fn set_outgoing(&mut self, msg: &KiloMessage);
    /// A random byte (kilolib's `rand_hard`), used to desynchronise robots.
    fn random_u8(&mut self) -> u8;
}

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
    /// Validates the image and seeds the controller from the HAL's randomness.
    pub fn new(mut hal: H, image: S, mut config: ControllerConfig) -> Self {
        let seed = u16::from_le_bytes([hal.random_u8(), hal.random_u8()]);
        config.seed ^= seed;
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
