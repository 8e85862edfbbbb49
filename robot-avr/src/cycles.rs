//! A 32-bit CPU-cycle counter: Timer1 at prescaler 1 counts cycles in 16 bits, and its
//! overflow interrupt counts the high half. The interrupt costs a few dozen cycles per 65536,
//! which is below the figures' resolution.

use crate::reg::{self, Reg};
use core::ptr::{addr_of, addr_of_mut};

const TCCR1A: Reg = Reg::new(0x80);
const TCCR1B: Reg = Reg::new(0x81);
const TCNT1L: Reg = Reg::new(0x84);
const TCNT1H: Reg = Reg::new(0x85);
const TIMSK1: Reg = Reg::new(0x6F);
const TIFR1: Reg = Reg::new(0x36);
const TOV1: u8 = 1;

static mut OVERFLOWS: u16 = 0;

/// The Timer1 overflow interrupt's body. The vector itself (`__vector_13`) is defined by
/// the binaries that count cycles, with [`cycle_counter_vector!`](crate::cycle_counter_vector):
/// a library crate that defined it would put it into every program linking the library,
/// `libkilopolicy.a` included, where kilolib owns the timers.
#[inline(always)]
pub fn on_overflow() {
    // SAFETY: the main program reads OVERFLOWS only with interrupts masked.
    unsafe {
        let p = addr_of_mut!(OVERFLOWS);
        p.write_volatile(p.read_volatile().wrapping_add(1));
    }
}

/// Defines the Timer1 overflow vector (`__vector_13` on the ATmega328P) for [`now`]: expand
/// it once in a binary that uses this module (`cargo xtask avr-report` checks the bench and
/// kernel ELFs define it).
#[macro_export]
macro_rules! cycle_counter_vector {
    () => {
        #[no_mangle]
        pub extern "avr-interrupt" fn __vector_13() {
            $crate::cycles::on_overflow()
        }
    };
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
