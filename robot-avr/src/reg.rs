//! Memory-mapped register access and the few whole-chip operations (interrupt masking,
//! stopping the chip) that every binary needs.

/// An I/O register by its data-space address: one of the ATmega328P's I/O and extended I/O
/// registers, 0x20..=0xFF, which are always mapped (below 0x20 lie the CPU's working
/// registers, which no code here may write behind the compiler's back).
///
/// Invariant: the address is at least 0x20. [`Reg::new`] checks it at compile time in the
/// `const` items it is written for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reg(u8);

impl Reg {
    /// The register at `addr` (0x20..=0xFF).
    pub const fn new(addr: u8) -> Reg {
        assert!(addr >= 0x20, "not an I/O register address");
        Reg(addr)
    }

    fn ptr(self) -> *mut u8 {
        self.0 as usize as *mut u8
    }
}

/// Reads an I/O register.
#[inline(always)]
pub fn read(reg: Reg) -> u8 {
    // SAFETY: a `Reg` is an I/O register address (its invariant), always mapped.
    unsafe { core::ptr::read_volatile(reg.ptr()) }
}

/// Writes an I/O register.
#[inline(always)]
pub fn write(reg: Reg, v: u8) {
    // SAFETY: as for `read`.
    unsafe { core::ptr::write_volatile(reg.ptr(), v) }
}

/// Sets bits in a register (read-modify-write; not atomic against interrupts).
#[inline(always)]
pub fn set_bits(reg: Reg, bits: u8) {
    write(reg, read(reg) | bits);
}

/// Clears bits in a register (read-modify-write; not atomic against interrupts).
#[inline(always)]
pub fn clear_bits(reg: Reg, bits: u8) {
    write(reg, read(reg) & !bits);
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
    const SREG: Reg = Reg::new(0x5F);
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
    const SMCR: Reg = Reg::new(0x53);
    // Power-down mode with the sleep enable bit set, so a real chip also stops here.
    write(SMCR, 0b0000_0101);
    loop {
        // SAFETY: stops the CPU; nothing follows.
        unsafe { core::arch::asm!("cli", "sleep") }
    }
}
