//! Memory-mapped register access and the few whole-chip operations (interrupt masking,
//! stopping the chip) that every binary needs.

/// Reads an I/O register by its data-space address.
#[inline(always)]
pub fn read(addr: *mut u8) -> u8 {
    // SAFETY: callers pass ATmega328P register addresses, which are always mapped.
    unsafe { core::ptr::read_volatile(addr) }
}

/// Writes an I/O register by its data-space address.
#[inline(always)]
pub fn write(addr: *mut u8, v: u8) {
    // SAFETY: as for `read`.
    unsafe { core::ptr::write_volatile(addr, v) }
}

/// Sets bits in a register (read-modify-write; not atomic against interrupts).
#[inline(always)]
pub fn set_bits(addr: *mut u8, bits: u8) {
    write(addr, read(addr) | bits);
}

/// Clears bits in a register (read-modify-write; not atomic against interrupts).
#[inline(always)]
pub fn clear_bits(addr: *mut u8, bits: u8) {
    write(addr, read(addr) & !bits);
}

/// Enables interrupts.
#[inline(always)]
pub fn enable_interrupts() {
    // SAFETY: `sei` only sets the I flag; the memory clobber keeps shared statics in order.
    unsafe { core::arch::asm!("sei") }
}

/// Runs `f` with interrupts masked, restoring the previous I flag afterwards.
#[inline(always)]
pub fn critical<R>(f: impl FnOnce() -> R) -> R {
    const SREG: *mut u8 = 0x5F as *mut u8;
    let sreg = read(SREG);
    // SAFETY: `cli` only clears the I flag.
    unsafe { core::arch::asm!("cli") };
    let r = f();
    write(SREG, sreg);
    r
}

/// Stops the chip for good: with interrupts off, `sleep` never wakes, and simavr ends the
/// run ("sleeping with interrupts off, quitting").
pub fn halt() -> ! {
    const SMCR: *mut u8 = 0x53 as *mut u8;
    // Power-down mode with the sleep enable bit set, so a real chip also stops here.
    write(SMCR, 0b0000_0101);
    loop {
        // SAFETY: stops the CPU; nothing follows.
        unsafe { core::arch::asm!("cli", "sleep") }
    }
}
