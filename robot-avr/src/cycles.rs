//! A 32-bit CPU-cycle counter: Timer1 at prescaler 1 counts cycles in 16 bits, and its
//! overflow interrupt counts the high half. The interrupt costs a few dozen cycles per 65536,
//! which is below the figures' resolution.

use crate::reg;
use core::ptr::{addr_of, addr_of_mut};

const TCCR1A: *mut u8 = 0x80 as *mut u8;
const TCCR1B: *mut u8 = 0x81 as *mut u8;
const TCNT1L: *mut u8 = 0x84 as *mut u8;
const TCNT1H: *mut u8 = 0x85 as *mut u8;
const TIMSK1: *mut u8 = 0x6F as *mut u8;
const TIFR1: *mut u8 = 0x36 as *mut u8;
const TOV1: u8 = 1;

static mut OVERFLOWS: u16 = 0;

/// Timer1 overflow (vector 13 on the ATmega328P).
#[no_mangle]
pub extern "avr-interrupt" fn __vector_13() {
    // SAFETY: the main program reads OVERFLOWS only with interrupts masked.
    unsafe {
        let p = addr_of_mut!(OVERFLOWS);
        p.write_volatile(p.read_volatile().wrapping_add(1));
    }
}

/// Starts counting from zero. Needs interrupts enabled for spans over 65535 cycles.
pub fn start() {
    reg::write(TCCR1B, 0);
    reg::write(TCCR1A, 0);
    // 16-bit timer registers are written high byte first (through the shared TEMP latch).
    reg::write(TCNT1H, 0);
    reg::write(TCNT1L, 0);
    reg::write(TIFR1, TOV1);
    reg::critical(|| {
        // SAFETY: interrupts are masked, so the ISR cannot race this write.
        unsafe { addr_of_mut!(OVERFLOWS).write_volatile(0) }
    });
    reg::set_bits(TIMSK1, TOV1);
    reg::write(TCCR1B, 1);
}

/// Cycles since `start`.
#[inline(always)]
pub fn now() -> u32 {
    reg::critical(|| {
        // Low byte first: reading TCNT1L latches the high byte.
        let lo = reg::read(TCNT1L) as u32;
        let hi = reg::read(TCNT1H) as u32;
        let count = hi << 8 | lo;
        // SAFETY: interrupts are masked.
        let mut ovf = unsafe { addr_of!(OVERFLOWS).read_volatile() } as u32;
        // An overflow that happened after masking is still pending; count it only when the
        // sample was taken after it (a small count), not before (a count near 0xFFFF).
        if reg::read(TIFR1) & TOV1 != 0 && count < 0x8000 {
            ovf += 1;
        }
        ovf << 16 | count
    })
}

/// The cost of an empty `now(); now()` span, to subtract from measurements.
pub fn overhead() -> u32 {
    let a = now();
    let b = now();
    b.wrapping_sub(a)
}
