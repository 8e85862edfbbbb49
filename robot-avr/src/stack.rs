//! Stack high-water mark by painting: free SRAM is filled with a pattern at start-up, and the
//! lowest byte that no longer holds it marks how deep the stack has ever grown.

use crate::reg::Reg;
use core::ptr::addr_of;

/// Last SRAM address of the ATmega328P; the stack starts here and grows down.
pub const RAMEND: u16 = 0x08FF;
const PATTERN: u8 = 0xC5;
const SPL: Reg = Reg::new(0x5D);
const SPH: Reg = Reg::new(0x5E);

extern "C" {
    // Defined by avr-libc's linker script: the first byte after .data, .bss and .noinit.
    static __heap_start: u8;
}

fn heap_start() -> u16 {
    // Only the address is taken (no read), which needs no unsafe.
    addr_of!(__heap_start) as u16
}

fn stack_pointer() -> u16 {
    let lo = crate::reg::read(SPL) as u16;
    let hi = crate::reg::read(SPH) as u16;
    hi << 8 | lo
}

/// Fills every free byte below the current stack pointer with the pattern. Call first thing
/// in `main`, with interrupts off (an interrupt frame below SP would be overwritten).
#[inline(never)]
pub fn paint() {
    let end = stack_pointer();
    let mut p = heap_start();
    while p <= end {
        // SAFETY: [heap_start, SP] is SRAM nobody owns: above the statics, below the stack.
        unsafe { (p as *mut u8).write_volatile(PATTERN) };
        p += 1;
    }
}

/// Bytes of stack used at the deepest point so far (from RAMEND down to the lowest byte
/// that lost the pattern). Off by at most a byte or two if a stack slot happens to hold
/// the pattern value.
pub fn peak() -> u16 {
    let mut p = heap_start();
    // SAFETY: reads SRAM between the statics and the stack, all of it mapped.
    while p < RAMEND && unsafe { (p as *const u8).read_volatile() } == PATTERN {
        p += 1;
    }
    RAMEND + 1 - p
}

/// Bytes of SRAM taken by .data + .bss (+ .noinit), from the linker's symbols.
pub fn static_bytes() -> u16 {
    heap_start() - 0x0100
}
