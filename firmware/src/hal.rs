//! The hardware boundary: what the controller needs from a robot ([`Hal`]) and the commands it
//! gives ([`MotorCommand`], [`Led`]). The robot binary implements [`Hal`] over registers and
//! kilolib; the harness implements it over its simulated world. [`crate::robot::Robot`] wires
//! a controller to one.

use crate::message::KiloMessage;
use crate::motion::StoredRates;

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
    /// The robot's own measured speeds, read once at boot (EEPROM at
    /// [`crate::motion::EEPROM_TURN_RATE`]); a robot without them reads blank cells, and the
    /// schedule keeps its nominal rates.
    fn stored_rates(&mut self) -> StoredRates {
        StoredRates::BLANK
    }
}
