//! The Kilobot's hardware behind `firmware::Hal`, after kilolib's register usage:
//! Timer0 compare A at clk/1024 ticks `kilo_ticks` (about 30.5 Hz); the motors are Timer2's
//! fast-PWM outputs (OC2A = PB3 left, OC2B = PD3 right); the RGB LED is driven by switching
//! port pins between input and output (PD5/PD4 red, PC3/PC2 green, PC5/PC4 blue); the robot
//! id and motor calibration sit in EEPROM where kilolib's bootloader writes them.
//!
//! Not here (yet): the IR transceiver. Transmission is a cycle-timed bit-bang on the IR LED
//! and reception an analog-comparator + Timer1 decoder with an ADC distance estimate; until
//! that driver exists, [`RxSlot`] is the hand-over point it fills and [`KiloHal`] keeps the
//! outgoing message where it will read it.

use crate::reg::{self, Reg};
use core::ptr::{addr_of, addr_of_mut};
use firmware::message::{KiloMessage, MESSAGE_LEN};
use firmware::motion::{Calibration, StoredRates, EEPROM_FORWARD_SPEED, EEPROM_TURN_RATE};
use firmware::{Hal, Led};

const DDRB: Reg = Reg::new(0x24);
const DDRC: Reg = Reg::new(0x27);
const PORTC: Reg = Reg::new(0x28);
const DDRD: Reg = Reg::new(0x2A);
const PORTD: Reg = Reg::new(0x2B);
const TCCR0A: Reg = Reg::new(0x44);
const TCCR0B: Reg = Reg::new(0x45);
const OCR0A: Reg = Reg::new(0x47);
const TIMSK0: Reg = Reg::new(0x6E);
const TCCR2A: Reg = Reg::new(0xB0);
const TCCR2B: Reg = Reg::new(0xB1);
const OCR2A: Reg = Reg::new(0xB3);
const OCR2B: Reg = Reg::new(0xB4);
const ADMUX: Reg = Reg::new(0x7C);
const ADCSRA: Reg = Reg::new(0x7A);
const ADCL: Reg = Reg::new(0x78);
const ADCH: Reg = Reg::new(0x79);
const EECR: Reg = Reg::new(0x3F);
const EEDR: Reg = Reg::new(0x40);
const EEARL: Reg = Reg::new(0x41);
const EEARH: Reg = Reg::new(0x42);

// kilolib's EEPROM map.
const EEPROM_UID: u16 = 0xB0;
const EEPROM_LEFT_ROTATE: u16 = 0x05;
const EEPROM_RIGHT_ROTATE: u16 = 0x09;
const EEPROM_LEFT_STRAIGHT: u16 = 0x0C;
const EEPROM_RIGHT_STRAIGHT: u16 = 0x14;

static mut TICKS: u32 = 0;

/// The Timer0 compare A interrupt's body: one kilo_tick. The vector itself (`__vector_14`)
/// is defined by the robot binary with [`kilobot_tick_vector!`](crate::kilobot_tick_vector),
/// never by this library: whatever cargo's feature unification enables here, no program
/// linking the library (`libkilopolicy.a` beside kilolib's own Timer0 vector) gets it.
#[inline(always)]
pub fn on_tick() {
    // SAFETY: the main program reads TICKS only with interrupts masked.
    unsafe {
        let p = addr_of_mut!(TICKS);
        p.write_volatile(p.read_volatile().wrapping_add(1));
    }
}

/// Defines the Timer0 compare A vector (`__vector_14`) that drives [`KiloHal`]'s ticks:
/// expand it once in the binary that uses this module (`cargo xtask avr-report` checks the
/// robot ELF defines it).
#[macro_export]
macro_rules! kilobot_tick_vector {
    () => {
        #[no_mangle]
        pub extern "avr-interrupt" fn __vector_14() {
            $crate::kilobot::on_tick()
        }
    };
}

/// Sets up the tick timer, the motor PWM and the ADC. Interrupts stay off until the caller
/// enables them.
pub fn init() {
    // Ticks: normal mode, clk/1024, compare match A at 0xFF, as kilolib.
    reg::write(TCCR0A, 0);
    reg::write(OCR0A, 0xFF);
    reg::write(TCCR0B, 0b101);
    reg::write(TIMSK0, 0b010);
    // Motors: fast PWM on OC2A/OC2B (non-inverting), clk/8, both off.
    reg::write(OCR2A, 0);
    reg::write(OCR2B, 0);
    reg::write(TCCR2A, 0b1010_0011);
    reg::write(TCCR2B, 0b010);
    reg::set_bits(DDRB, 1 << 3);
    reg::set_bits(DDRD, 1 << 3);
    // LED pins are driven low when they are outputs; their colour bits switch DDR.
    reg::clear_bits(PORTD, (1 << 4) | (1 << 5));
    reg::clear_bits(PORTC, 0b0011_1100);
    // ADC on, clk/64 (125 kHz), AVcc reference.
    reg::write(ADMUX, 0b0100_0000);
    reg::write(ADCSRA, 0b1000_0110);
}

fn eeprom_byte(addr: u16) -> u8 {
    while reg::read(EECR) & (1 << 1) != 0 {}
    reg::write(EEARH, (addr >> 8) as u8);
    reg::write(EEARL, addr as u8);
    reg::set_bits(EECR, 1);
    reg::read(EEDR)
}

/// The robot id kilolib's bootloader stored (`kilo_uid`).
pub fn uid() -> u16 {
    u16::from_le_bytes([eeprom_byte(EEPROM_UID), eeprom_byte(EEPROM_UID + 1)])
}

/// The motor calibration from EEPROM; erased cells (0xFF, never calibrated) or zeros keep
/// the default, so an uncalibrated robot does not run its motors flat out.
pub fn calibration() -> Calibration {
    let d = Calibration::default();
    let pick = |addr, default| match eeprom_byte(addr) {
        0 | 0xFF => default,
        v => v,
    };
    Calibration {
        turn_left: pick(EEPROM_LEFT_ROTATE, d.turn_left),
        turn_right: pick(EEPROM_RIGHT_ROTATE, d.turn_right),
        straight_left: pick(EEPROM_LEFT_STRAIGHT, d.straight_left),
        straight_right: pick(EEPROM_RIGHT_STRAIGHT, d.straight_right),
    }
}

fn adc_sample(channel: u8) -> u16 {
    reg::write(ADMUX, 0b0100_0000 | (channel & 0x0F));
    reg::set_bits(ADCSRA, 1 << 6);
    // Bounded wait: a conversion takes 13 ADC clocks (~832 CPU cycles); never hang on it.
    let mut spins = 0u16;
    while reg::read(ADCSRA) & (1 << 6) != 0 && spins < 4000 {
        spins += 1;
    }
    let lo = reg::read(ADCL) as u16;
    let hi = reg::read(ADCH) as u16;
    hi << 8 | lo
}

/// A received message and its distance estimate, handed from the IR receiver to the main loop.
pub struct RxSlot;

static mut RX_FULL: bool = false;
static mut RX_MSG: [u8; MESSAGE_LEN] = [0; MESSAGE_LEN];
static mut RX_DIST_MM: u16 = 0;

impl RxSlot {
    /// Stores a message (called by the receiver, in its interrupt); a message not yet taken is
    /// overwritten, as kilolib's single receive buffer does.
    pub fn put(msg: &KiloMessage, distance_mm: u16) {
        reg::critical(|| {
            // SAFETY: interrupts are masked, so nothing else touches the slot meanwhile.
            unsafe {
                addr_of_mut!(RX_MSG).write_volatile(msg.0);
                addr_of_mut!(RX_DIST_MM).write_volatile(distance_mm);
                addr_of_mut!(RX_FULL).write_volatile(true);
            }
        })
    }

    /// Takes the pending message, if any.
    pub fn take() -> Option<(KiloMessage, u16)> {
        reg::critical(|| {
            // SAFETY: as in `put`.
            unsafe {
                if !addr_of!(RX_FULL).read_volatile() {
                    return None;
                }
                addr_of_mut!(RX_FULL).write_volatile(false);
                Some((
                    KiloMessage(addr_of!(RX_MSG).read_volatile()),
                    addr_of!(RX_DIST_MM).read_volatile(),
                ))
            }
        })
    }
}

/// The Kilobot as a `firmware::Hal`.
pub struct KiloHal {
    outgoing: KiloMessage,
    seed: u16,
}

impl KiloHal {
    /// Takes over the hardware set up by [`init`].
    pub fn new() -> Self {
        KiloHal {
            outgoing: KiloMessage([0; MESSAGE_LEN]),
            seed: 0xACE1,
        }
    }

    /// The message the IR transmitter should send.
    pub fn outgoing(&self) -> &KiloMessage {
        &self.outgoing
    }
}

impl Default for KiloHal {
    fn default() -> Self {
        Self::new()
    }
}

impl Hal for KiloHal {
    fn ticks(&mut self) -> u32 {
        // SAFETY: masked read of a value the tick interrupt writes.
        reg::critical(|| unsafe { addr_of!(TICKS).read_volatile() })
    }

    fn set_motors(&mut self, left: u8, right: u8) {
        reg::write(OCR2A, left);
        reg::write(OCR2B, right);
    }

    fn set_led(&mut self, led: Led) {
        let rgb = led.packed();
        let bit = |n: u8| rgb & (1 << n) != 0;
        let pins = |on: bool, mask: u8| if on { mask } else { 0 };
        let d = pins(bit(0), 1 << 5) | pins(bit(1), 1 << 4);
        let c = pins(bit(2), 1 << 3)
            | pins(bit(3), 1 << 2)
            | pins(bit(4), 1 << 5)
            | pins(bit(5), 1 << 4);
        reg::write(DDRD, (reg::read(DDRD) & !0b0011_0000) | d);
        reg::write(DDRC, (reg::read(DDRC) & !0b0011_1100) | c);
    }

    fn stored_rates(&mut self) -> StoredRates {
        // Raw bytes: the firmware treats blank (0xFF) or implausible cells as "none stored".
        StoredRates {
            turn_deg_s: eeprom_byte(EEPROM_TURN_RATE),
            forward_tenth_mm_s: eeprom_byte(EEPROM_FORWARD_SPEED),
        }
    }

    fn set_outgoing(&mut self, msg: &KiloMessage) {
        self.outgoing = *msg;
    }

    fn random_u8(&mut self) -> u8 {
        // kilolib's rand_hard takes ADC noise; here the noisy low bits of a few conversions of
        // the internal 1.1 V reference (channel 14) are stirred into an xorshift, so the byte
        // is still well mixed when the ADC is quiet (as in simulation).
        for _ in 0..4 {
            self.seed ^= adc_sample(14) & 0x3;
            self.seed ^= self.seed << 7;
            self.seed ^= self.seed >> 9;
            self.seed ^= self.seed << 8;
        }
        self.seed as u8
    }
}
