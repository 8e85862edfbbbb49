//! UART0 output: the only way figures leave the simulated chip (simavr prints UDR0).
//! On a real Kilobot the same pins go to the serial debug header.

use crate::reg::{self, Reg};

const UCSR0A: Reg = Reg::new(0xC0);
const UCSR0B: Reg = Reg::new(0xC1);
const UCSR0C: Reg = Reg::new(0xC2);
const UBRR0L: Reg = Reg::new(0xC4);
const UBRR0H: Reg = Reg::new(0xC5);
const UDR0: Reg = Reg::new(0xC6);
const UDRE0: u8 = 1 << 5;
const TXEN0: u8 = 1 << 3;

/// Enables the transmitter at 38400 baud, 8N1 (UBRR = 8 MHz / (16 * 38400) - 1 = 12).
pub fn init() {
    reg::write(UBRR0H, 0);
    reg::write(UBRR0L, 12);
    reg::write(UCSR0C, 0b0000_0110);
    reg::write(UCSR0B, TXEN0);
}

/// Blocks until the data register is free, then sends one byte.
pub fn byte(b: u8) {
    while reg::read(UCSR0A) & UDRE0 == 0 {}
    reg::write(UDR0, b);
}

/// Sends a string.
pub fn str(s: &str) {
    for &b in s.as_bytes() {
        byte(b);
    }
}

/// Sends an unsigned number in decimal, without `core::fmt` (which would cost kilobytes).
pub fn u32(mut v: u32) {
    let mut digits = [0u8; 10];
    let mut n = 0usize;
    loop {
        if let Some(d) = digits.get_mut(n) {
            *d = b'0' + (v % 10) as u8;
        }
        n += 1;
        v /= 10;
        if v == 0 || n >= digits.len() {
            break;
        }
    }
    while n > 0 {
        n -= 1;
        if let Some(&d) = digits.get(n) {
            byte(d);
        }
    }
}

/// Sends a signed number in decimal.
pub fn i32(v: i32) {
    if v < 0 {
        byte(b'-');
    }
    u32(v.unsigned_abs());
}

/// Sends `key=value` followed by a space (the bench's machine-readable output format).
pub fn field(key: &str, value: u32) {
    str(key);
    byte(b'=');
    u32(value);
    byte(b' ');
}

/// Ends a line.
pub fn newline() {
    byte(b'\n');
}
