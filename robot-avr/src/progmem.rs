//! Program-memory (flash) storage. Ordinary statics are copied into the 2 KB of SRAM at
//! start-up, so anything large (the policy image) is placed in `.progmem.data` and read with
//! `lpm`, never through a Rust reference.

pub use crate::flash::read_byte;
use core::arch::asm;

/// Bytes in flash. Deliberately opaque: its contents are only reachable through
/// [`Flash::store`], because an ordinary load from its address would read SRAM instead.
#[repr(transparent)]
pub struct Flash<const N: usize>(pub [u8; N]);

/// Places bytes in flash: `progmem!(static NAME: N = EXPR);` with `EXPR: [u8; N]`.
#[macro_export]
macro_rules! progmem {
    (static $name:ident = $bytes:expr;) => {
        #[link_section = ".progmem.data"]
        static $name: $crate::progmem::Flash<{ $bytes.len() }> = $crate::progmem::Flash(*$bytes);
    };
}

impl<const N: usize> Flash<N> {
    /// A read handle over these bytes.
    pub fn store(&'static self) -> Progmem {
        Progmem {
            addr: self as *const Self as u16,
            len: N as u16,
        }
    }
}

/// A byte range of flash: its byte address and length (the ATmega328P's 32 KB of flash fit
/// a 16-bit address, so plain `lpm` reaches all of it).
#[derive(Debug, Clone, Copy)]
pub struct Progmem {
    addr: u16,
    len: u16,
}

impl Progmem {
    /// The image flashed at the policy region ([`policy_format::KILOBOT_POLICY_ADDR`]): its
    /// length comes from the header's metadata and blob lengths. An erased region (0xFF), or
    /// a header claiming more than the region holds, gives a range of the whole region, which
    /// `PolicyView::parse` then rejects (bad magic, bad CRC or trailing bytes): a defined fault,
    /// never a read past the bootloader.
    pub fn policy_region() -> Progmem {
        const ADDR: u16 = policy_format::KILOBOT_POLICY_ADDR as u16;
        const CAPACITY: u16 = policy_format::KILOBOT_POLICY_CAPACITY as u16;
        let word = |o: u16| u16::from_le_bytes([read_byte(ADDR + o), read_byte(ADDR + o + 1)]);
        // 16-bit sums (no 32-bit arithmetic on the AVR): a blob of 64 KB or more cannot fit.
        let fixed = (policy_format::HEADER_LEN + policy_format::CRC_LEN) as u16;
        let total = match word(10) {
            0 => word(6)
                .checked_add(word(8))
                .and_then(|n| n.checked_add(fixed)),
            _ => None,
        };
        let len = match total {
            Some(n) if n <= CAPACITY => n,
            _ => CAPACITY,
        };
        Progmem { addr: ADDR, len }
    }
}

impl Progmem {
    /// The `len` bytes of flash from byte address `addr` (a C caller's `PROGMEM` array).
    ///
    /// # Safety
    /// `addr..addr + len` must be program memory that holds the same bytes for as long as
    /// the handle is used (flash never changes at run time, so any flash range qualifies).
    pub const unsafe fn from_raw(addr: u16, len: u16) -> Progmem {
        Progmem { addr, len }
    }

    /// Flash address of byte `offset` (callers check the range).
    pub fn addr(&self, offset: usize) -> u16 {
        self.addr.wrapping_add(offset as u16)
    }

    /// Bytes stored.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when no bytes are stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True when `offset..offset + n` lies inside the range.
    pub fn contains(&self, offset: usize, n: usize) -> bool {
        offset <= self.len() && n <= self.len() - offset
    }

    /// Copies flash bytes into `out`; zeros when the range is outside (see `ImageStore`).
    pub fn copy_to(&self, offset: usize, out: &mut [u8]) {
        if !self.contains(offset, out.len()) {
            out.fill(0);
            return;
        }
        let mut z = self.addr(offset);
        for o in out.iter_mut() {
            let b: u8;
            // SAFETY: as in `flash::read_byte`; `Z+` advances the address.
            unsafe {
                asm!("lpm {b}, Z+", b = out(reg) b, inout("Z") z,
                     options(pure, nomem, nostack, preserves_flags));
            }
            *o = b;
        }
    }

    /// One byte (0 outside the range).
    pub fn get(&self, offset: usize) -> u8 {
        if offset < self.len() {
            read_byte(self.addr(offset))
        } else {
            0
        }
    }
}

impl policy_format::ImageStore for Progmem {
    fn len(&self) -> usize {
        Progmem::len(self)
    }

    fn read(&self, offset: usize, out: &mut [u8]) {
        self.copy_to(offset, out)
    }

    fn byte(&self, offset: usize) -> u8 {
        self.get(offset)
    }
}

impl firmware::WeightStore for Progmem {
    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        self.dot2_i8(offset, x, &[])
    }

    #[inline(always)]
    fn dot2_i8(&self, offset: usize, a: &[i8], b: &[i8]) -> i32 {
        // The usual case in one test: both pieces fit one kernel call and lie inside the range.
        let n = a.len() + b.len();
        match self.len.checked_sub(offset as u16) {
            // usize is 16 bits on the AVR, so `offset as u16` and `n as u16` are exact.
            Some(inside) if crate::dot::fits(a, b) && n as u16 <= inside => {
                crate::dot::dot2_fitting(self.addr(offset), a, b)
            }
            _ => self.dot2_clipped(offset, a, b),
        }
    }
}

impl Progmem {
    /// Weights past the end read as zero, as the portable default does: only the part
    /// inside the range contributes. Never reached with a validated image (its layers lie
    /// inside it), so this is the plain loop: small, slow and exact.
    #[cold]
    #[inline(never)]
    fn dot2_clipped(&self, offset: usize, a: &[i8], b: &[i8]) -> i32 {
        let inside = self.len().saturating_sub(offset);
        let a = a.get(..inside).unwrap_or(a);
        let b = b.get(..inside - a.len()).unwrap_or(b);
        let w = self.addr(offset);
        crate::dot::dot_reference(w, a)
            .wrapping_add(crate::dot::dot_reference(w.wrapping_add(a.len() as u16), b))
    }
}
