//! The one flash read primitive (`lpm`), below both the MAC kernel ([`crate::dot`]) and the
//! flash-resident weight store ([`crate::progmem`]), so neither needs the other for it.

use core::arch::asm;

/// One byte of flash at byte address `addr`.
#[inline(always)]
pub fn read_byte(addr: u16) -> u8 {
    let b: u8;
    // SAFETY: `lpm` reads flash, which is always mapped and never changes at run time.
    unsafe {
        asm!("lpm {b}, Z", b = out(reg) b, in("Z") addr,
             options(pure, nomem, nostack, preserves_flags));
    }
    b
}
