//! The int8 dot product with weights in flash: the inner loop of every layer, so it is
//! hand-scheduled. One multiply-accumulate is 11 cycles:
//!
//! ```text
//! lpm  w, Z+      3   weight from flash
//! ld   x, X+      2   input from SRAM
//! muls w, x       2   r1:r0 = w * x, C = bit 15 (the product's sign)
//! sbc  a2, zero   1   a2 -= sign: the 0xFF.. of the sign extension, added up front
//! add  a0, r0     1
//! adc  a1, r1     1
//! adc  a2, zero   1   24-bit accumulator += low 16 bits
//! ```
//! Unrolled by 8 with a counted loop (3 cycles per 8 MACs). 24 bits hold at least 511
//! products of magnitude ≤ 16384, so the kernel runs on chunks of 504 and the chunks are
//! summed in 32 bits.

use core::arch::asm;

/// Inputs per kernel call: 63 blocks of 8, so `|sum| <= 504 * 16384 < 2^23`.
const CHUNK: usize = 504;

/// `sum_j w[j] * x[j]` for `w` at flash byte address `w_addr`, `x.len()` elements.
#[inline(never)]
pub fn dot_progmem(w_addr: u16, x: &[i8]) -> i32 {
    if x.len() <= CHUNK {
        chunk(w_addr, x)
    } else {
        dot_long(w_addr, x)
    }
}

/// Inputs longer than one chunk (none of the firmware-size layers): summed chunk by chunk.
#[cold]
#[inline(never)]
fn dot_long(w_addr: u16, x: &[i8]) -> i32 {
    let mut acc = 0i32;
    let mut w = w_addr;
    let mut rest = x;
    while !rest.is_empty() {
        let n = if rest.len() < CHUNK {
            rest.len()
        } else {
            CHUNK
        };
        let (head, tail) = rest.split_at_checked(n).unwrap_or((rest, &[]));
        acc = acc.wrapping_add(chunk(w, head));
        w = w.wrapping_add(n as u16);
        rest = tail;
    }
    acc
}

// Registers: w = r18, x = r19, blocks = r20, rem = r21, accumulator r24:r23:r22,
// zero = r25. All call-clobbered, so the function saves nothing on entry; MULS needs its
// operands in r16..r31.
macro_rules! mac {
    () => {
        concat!(
            "lpm r18, Z+\n",
            "ld r19, X+\n",
            "muls r18, r19\n",
            "sbc r24, r25\n",
            "add r22, r0\n",
            "adc r23, r1\n",
            "adc r24, r25\n",
        )
    };
}

/// One kernel call: `x.len() <= CHUNK`.
#[inline(always)]
fn chunk(w_addr: u16, x: &[i8]) -> i32 {
    let n = x.len();
    let blocks = (n / 8) as u8;
    let rem = (n % 8) as u8;
    let (lo, hi): (u16, u16);
    // SAFETY: reads `x.len()` bytes of SRAM from `x` and the same number of flash bytes
    // from `w_addr`; r0 is scratch and r1 is cleared again before the block ends, as LLVM
    // requires.
    unsafe {
        asm!(
            "clr r25",
            "clr r22",
            "clr r23",
            "clr r24",
            "tst r20",
            "breq 2f",
            "1:",
            mac!(), mac!(), mac!(), mac!(), mac!(), mac!(), mac!(), mac!(),
            "dec r20",
            "brne 1b",
            "2:",
            "tst r21",
            "breq 4f",
            "3:",
            mac!(),
            "dec r21",
            "brne 3b",
            "4:",
            "clr r1",
            // Sign-extend the 24-bit sum into r25.
            "mov r25, r24",
            "lsl r25",
            "sbc r25, r25",
            out("r18") _,
            out("r19") _,
            inout("r20") blocks => _,
            inout("r21") rem => _,
            out("r23r22") lo,
            out("r25r24") hi,
            inout("Z") w_addr => _,
            inout("X") x.as_ptr() as u16 => _,
            options(readonly, nostack),
        );
    }
    ((hi as u32) << 16 | lo as u32) as i32
}

/// The same sum by a plain loop over single flash reads: the reference the kernel is
/// checked against on the chip.
pub fn dot_reference(w_addr: u16, x: &[i8]) -> i32 {
    let mut acc = 0i32;
    let mut w = w_addr;
    for &v in x {
        let wi = crate::progmem::read_byte(w) as i8;
        acc = acc.wrapping_add(wi as i32 * v as i32);
        w = w.wrapping_add(1);
    }
    acc
}
