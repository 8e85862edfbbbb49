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

/// The per-channel methods of both stores ([`crate::requant`]): hand-written, where the
/// portable defaults cost about 900 cycles per channel and, in the kilolib library, more
/// flash (the 32-bit requantization they replace is not linked).
macro_rules! channel_methods {
    () => {
        /// Four `lpm`s in a row (the default copies through `read`, about 140 cycles).
        #[inline(always)]
        fn read_i32(&self, at: usize) -> i32 {
            if self.contains(at, 4) {
                crate::requant::read_u32(self.addr(at)) as i32
            } else {
                0
            }
        }

        #[inline(always)]
        fn requantize_i8(&self, acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
            crate::requant::requantize_i8(acc, multiplier, shift, zp)
        }

        /// One call per channel from the layer loop: the reads and the arithmetic in one
        /// block when both words lie in the store (always, for a validated image).
        #[inline(never)]
        fn channel_i8(&self, dot: i32, bias: usize, multiplier: usize, shift: usize, zp: i8) -> i8 {
            // A word outside the store reads as zero: the flash zero word in its place.
            let word = |at: usize| {
                if self.contains(at, 4) {
                    self.addr(at)
                } else {
                    ZERO_WORD.store().addr(0)
                }
            };
            let shift = self.get(shift) as i8;
            crate::requant::channel(dot, word(bias), word(multiplier), shift, zp)
        }
    };
}

crate::progmem!(static ZERO_WORD = &[0u8; 4];);

/// The kilolib library's store: one row per kernel call, the one-row kernel ([`crate::dot`]),
/// pairs of rows by the portable default (two calls), as the flash budget beside kilolib
/// asks (the pair kernel costs 700 B more there).
#[cfg(not(feature = "two-row-dot"))]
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

    channel_methods!();
}

#[cfg(not(feature = "two-row-dot"))]
impl Progmem {
    /// Weights past the end read as zero, as the portable default does: only the part
    /// inside the range contributes. A validated image's layers lie inside the range, so
    /// this runs only for a piece longer than one kernel call takes (255: a localization
    /// history of 260 handed over in one piece, one control step in ten) and is the plain
    /// loop: small, slow and exact.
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

/// The robot firmware's store: rows two at a time through the pair kernel
/// ([`crate::two_row_dot`]), a single row as the pair kernel over that row twice.
#[cfg(feature = "two-row-dot")]
impl firmware::WeightStore for Progmem {
    const PAIRED_ROWS: bool = true;

    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        self.dot2_i8(offset, x, &[])
    }

    /// One row: the pair call over that row twice (one out-of-line copy serves both).
    #[inline(always)]
    fn dot2_i8(&self, offset: usize, a: &[i8], b: &[i8]) -> i32 {
        let [first, _] = self.dot2_i8_two_rows(offset, 0, a, b);
        first
    }

    #[inline(always)]
    fn dot2_i8_two_rows(&self, offset: usize, stride: usize, a: &[i8], b: &[i8]) -> [i32; 2] {
        // usize is 16 bits on the AVR, so the casts are exact.
        let both = two_rows_in(
            self.addr,
            self.len,
            offset as u16,
            stride as u16,
            a.as_ptr() as u16,
            a.len() as u16,
            b.as_ptr() as u16,
            b.len() as u16,
        );
        [(both >> 32) as i32, both as i32]
    }

    channel_methods!();
}

/// The rows at `offset` and `offset + stride` of the store `addr..addr + len` over the pieces
/// `a` and `b` (SRAM addresses and lengths), first row in the high half: the kernel when the
/// input fits one call and both rows lie inside the store, else [`clipped_rows`]. One
/// out-of-line copy with its range checks; `extern "C"` returns the `u64` in registers.
#[cfg(feature = "two-row-dot")]
#[allow(clippy::too_many_arguments)]
#[inline(never)]
extern "C" fn two_rows_in(
    addr: u16,
    len: u16,
    offset: u16,
    stride: u16,
    a: u16,
    a_len: u16,
    b: u16,
    b_len: u16,
) -> u64 {
    // Each piece is a slice of at most 2 KB (the SRAM), so the sum does not wrap.
    let n = a_len + b_len;
    let fits = n as usize <= crate::dot::CHUNK;
    let inside = match len.checked_sub(offset).and_then(|rest| rest.checked_sub(n)) {
        Some(rest) => rest >= stride,
        None => false,
    };
    if fits && inside {
        // SAFETY: `dot2_i8_two_rows` passes two slices' addresses and lengths.
        unsafe {
            crate::two_row_dot::two_rows(addr.wrapping_add(offset), stride, a, a_len, b, b_len)
        }
    } else {
        clipped_rows(addr, len, offset, stride, a, a_len, b, b_len)
    }
}

/// Both rows by [`clipped_row`], out of line (with `two_rows_in`'s arguments) so the fast
/// path keeps no stack frame.
#[cfg(feature = "two-row-dot")]
#[allow(clippy::too_many_arguments)]
#[cold]
#[inline(never)]
extern "C" fn clipped_rows(
    addr: u16,
    len: u16,
    offset: u16,
    stride: u16,
    a: u16,
    a_len: u16,
    b: u16,
    b_len: u16,
) -> u64 {
    let first = clipped_row(addr, len, offset, a, a_len, b, b_len) as u32;
    let second = clipped_row(addr, len, offset.saturating_add(stride), a, a_len, b, b_len);
    (first as u64) << 32 | second as u32 as u64
}

/// One row by the plain loop, weights past the end of the store read as zero (as the
/// portable default does); inputs of any length. Never reached with a validated image the
/// robot accepts (its layers lie inside it, its inputs fit one kernel call): small, slow and
/// exact.
#[cfg(feature = "two-row-dot")]
#[allow(clippy::too_many_arguments)]
#[cold]
#[inline(never)]
extern "C" fn clipped_row(
    addr: u16,
    len: u16,
    offset: u16,
    a: u16,
    a_len: u16,
    b: u16,
    b_len: u16,
) -> i32 {
    let inside = len.saturating_sub(offset);
    let a_len = a_len.min(inside);
    let b_len = b_len.min(inside - a_len);
    // SAFETY: `two_rows_in`'s caller passes two slices' addresses and lengths; these are
    // their first `a_len` and `b_len` elements.
    let (a, b) = unsafe {
        (
            core::slice::from_raw_parts(a as *const i8, a_len as usize),
            core::slice::from_raw_parts(b as *const i8, b_len as usize),
        )
    };
    let w = addr.wrapping_add(offset);
    crate::dot::dot_reference(w, a)
        .wrapping_add(crate::dot::dot_reference(w.wrapping_add(a_len), b))
}
