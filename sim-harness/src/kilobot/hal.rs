//! The harness side of the firmware's hardware boundary: a simulated [`Hal`] per robot and the
//! image store the robots read their policy from.
//!
//! The firmware code itself (`firmware::Robot`, `firmware::Controller`) runs unchanged on top.

use crate::rng::{RngCore, WorldRng};
use firmware::inference::WeightStore;
use firmware::message::KiloMessage;
use firmware::motion::StoredRates;
use firmware::{Controller, Hal, Led, Robot};
use policy_format::ImageStore;
use std::sync::Arc;

/// Neighbours a robot's table holds: the robot build's `NEIGHBOURS` (robot-avr/src/lib.rs, 8),
/// so table overflow in dense swarms behaves as on the robot.
pub const NEIGHBOURS: usize = 8;
/// History bytes. The robot build has 230 (η = 10 graph frames of 23); the harness allows more
/// so localization (260) and the trainer's larger presets run too.
pub const HISTORY_BYTES: usize = 1024;
/// Widest layer. The robot build has 48; the harness allows the paper preset's 1024.
pub const WIDTH: usize = 1024;

/// The firmware controller as the harness instantiates it.
pub type SimController = Controller<SharedImage, NEIGHBOURS, HISTORY_BYTES, WIDTH>;
/// A firmware robot over the simulated HAL.
pub type SimFirmware = Robot<SimHal, SharedImage, NEIGHBOURS, HISTORY_BYTES, WIDTH>;

/// Image bytes shared by every robot of a world (one flash image, many robots).
#[derive(Debug, Clone)]
pub struct SharedImage(pub Arc<[u8]>);

impl SharedImage {
    /// Copies `bytes` into a shared image.
    pub fn new(bytes: &[u8]) -> Self {
        SharedImage(Arc::from(bytes))
    }

    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.0
    }
}

impl ImageStore for SharedImage {
    fn len(&self) -> usize {
        self.0.len()
    }

    fn read(&self, offset: usize, out: &mut [u8]) {
        self.bytes().read(offset, out)
    }

    fn byte(&self, offset: usize) -> u8 {
        self.bytes().byte(offset)
    }
}

impl WeightStore for SharedImage {
    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        let w = self.bytes().get(offset..offset + x.len()).unwrap_or(&[]);
        dot_i8_lanes(w, x)
    }
}

/// `Σ w[k] · x[k]` (weights as `i8`), over the shorter of the two: the firmware's slice kernel
/// (`<&[u8] as WeightStore>::dot_i8`), written so the compiler vectorises it on any x86-64.
/// Each product fits an `i16` (at most 128 · 128), which SSE2 multiplies and pairs into `i32`
/// lanes; integer addition in any order gives the same sum, so the result is bit for bit the
/// firmware's (`tests/kilobot_dot.rs` checks it).
pub fn dot_i8_lanes(w: &[u8], x: &[i8]) -> i32 {
    const LANES: usize = 16;
    let n = w.len().min(x.len());
    let (w, x) = (&w[..n], &x[..n]);
    let mut acc = [0i32; LANES];
    let (wc, xc) = (w.chunks_exact(LANES), x.chunks_exact(LANES));
    let (wt, xt) = (wc.remainder(), xc.remainder());
    for (a, b) in wc.zip(xc) {
        for k in 0..LANES {
            let p = (a[k] as i8 as i16).wrapping_mul(b[k] as i16);
            acc[k] = acc[k].wrapping_add(p as i32);
        }
    }
    let mut sum = acc.iter().fold(0i32, |s, &v| s.wrapping_add(v));
    for (&a, &b) in wt.iter().zip(xt) {
        sum = sum.wrapping_add((a as i8 as i32) * (b as i32));
    }
    sum
}

/// One robot's simulated hardware: the clock the world sets, the motor duties and LED the
/// firmware sets, the message the IR transmitter sends, and `rand_hard`.
#[derive(Debug, Clone)]
pub struct SimHal {
    /// kilo_ticks, set by the world before each `tick`.
    pub now: u32,
    /// Left motor duty last set.
    pub left: u8,
    /// Right motor duty last set.
    pub right: u8,
    /// LED last set.
    pub led: Led,
    /// The message being broadcast.
    pub outgoing: KiloMessage,
    /// Times `set_outgoing` was called.
    pub outgoing_updates: u32,
    /// What the robot's EEPROM holds at the rate cells (blank unless the world stores them).
    pub stored_rates: StoredRates,
    rng: WorldRng,
}

impl SimHal {
    /// A HAL whose `random_u8` draws from `rng`.
    pub fn new(rng: WorldRng) -> Self {
        SimHal {
            now: 0,
            left: 0,
            right: 0,
            led: Led::OFF,
            outgoing: KiloMessage([0; firmware::message::MESSAGE_LEN]),
            outgoing_updates: 0,
            stored_rates: StoredRates::BLANK,
            rng,
        }
    }
}

impl Hal for SimHal {
    fn ticks(&mut self) -> u32 {
        self.now
    }

    fn set_motors(&mut self, left: u8, right: u8) {
        self.left = left;
        self.right = right;
    }

    fn set_led(&mut self, led: Led) {
        self.led = led;
    }

    fn set_outgoing(&mut self, msg: &KiloMessage) {
        self.outgoing = *msg;
        self.outgoing_updates += 1;
    }

    fn random_u8(&mut self) -> u8 {
        (self.rng.next_u32() >> 24) as u8
    }

    fn stored_rates(&mut self) -> StoredRates {
        self.stored_rates
    }
}
