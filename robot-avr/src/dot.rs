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
//! Unrolled by 8 with a counted loop (3 cycles per 8 MACs), the remainder as straight-line
//! runs of 4, 2 and 1 picked by its bits. One call takes the input in two pieces (the history
//! ring's oldest-first halves, each up to 255 long), so a layer-0 row is one call. 24 bits
//! hold at least 511 products of magnitude ≤ 16384, so one call takes at most 504 inputs;
//! longer inputs are summed piece by piece in 32 bits.

use core::arch::asm;

/// Inputs per kernel call: 63 blocks of 8, so `|sum| <= 504 * 16384 < 2^23`.
pub const CHUNK: usize = 504;

/// `sum_j w[j] * x[j]` for `w` at flash byte address `w_addr`, `x.len()` elements.
#[inline(always)]
pub fn dot_progmem(w_addr: u16, x: &[i8]) -> i32 {
    dot2_progmem(w_addr, x, &[])
}

/// `sum_j w[j] * (a ++ b)[j]`: one weight row over an input in two pieces (the history ring),
/// in one kernel call when each piece is at most 255 long and both together fit a chunk.
#[inline(never)]
pub fn dot2_progmem(w_addr: u16, a: &[i8], b: &[i8]) -> i32 {
    if fits(a, b) {
        dot2_fitting(w_addr, a, b)
    } else {
        dot2_long(w_addr, a, b)
    }
}

/// True when one kernel call takes `a` then `b`: each at most [`PIECE`] long, together at
/// most [`CHUNK`].
#[inline(always)]
pub fn fits(a: &[i8], b: &[i8]) -> bool {
    a.len() <= PIECE && b.len() <= PIECE && a.len() + b.len() <= CHUNK
}

/// One kernel call: callers check [`fits`] first (otherwise lengths are cut to 8 bits and
/// the sum is wrong, though nothing is read outside `a`, `b` and flash).
#[inline(never)]
pub fn dot2_fitting(w_addr: u16, a: &[i8], b: &[i8]) -> i32 {
    kernel(w_addr, a, b)
}

/// The slow path out of line, so the fast one keeps no registers across calls (AVR
/// functions save callee-saved registers for all their paths in one prologue).
#[cold]
#[inline(never)]
fn dot2_long(w_addr: u16, a: &[i8], b: &[i8]) -> i32 {
    dot_long(w_addr, a).wrapping_add(dot_long(w_addr.wrapping_add(a.len() as u16), b))
}

/// Longest piece one kernel call takes (its element count is one register).
const PIECE: usize = 255;

/// Inputs of any length: summed piece by piece through the fast path.
fn dot_long(w_addr: u16, x: &[i8]) -> i32 {
    let mut acc = 0i32;
    let mut w = w_addr;
    let mut rest = x;
    while !rest.is_empty() {
        let n = if rest.len() < PIECE {
            rest.len()
        } else {
            PIECE
        };
        let (head, tail) = rest.split_at_checked(n).unwrap_or((rest, &[]));
        acc = acc.wrapping_add(dot2_progmem(w, head, &[]));
        w = w.wrapping_add(n as u16);
        rest = tail;
    }
    acc
}

// Registers: w = r18, x = r19, count = r20 (the piece's length, counted down by 8),
// accumulator r24:r23:r22, zero = r25, X = input, Z = weights: all call-clobbered, so the
// function saves nothing. The second piece's pointer (r19:r18 on entry) and length (r21) wait
// on the stack during the first (only when it is not empty); the T flag says there is no
// further piece. MULS needs its operands in r16..r31.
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

/// One kernel call over `a` then `b`: each at most [`PIECE`] long, together at most
/// [`CHUNK`]. Per piece: blocks of 8 (the count is biased by -8, so the low 3 bits stay the
/// remainder), then the remainder as runs of 4, 2 and 1 picked by those bits.
#[inline(always)]
fn kernel(w_addr: u16, a: &[i8], b: &[i8]) -> i32 {
    let (lo, hi): (u16, u16);
    // SAFETY: reads `a.len()` and `b.len()` bytes of SRAM from `a` and `b` and as many flash
    // bytes from `w_addr`; r0 is scratch and r1 is cleared again before the block ends, as
    // LLVM requires; the three bytes pushed are popped again.
    unsafe {
        asm!(
            "clr r25",
            "clr r24",
            "movw r22, r24",
            // No second piece: mark it started (T) and keep nothing on the stack for it.
            "set",
            "tst r21",
            "breq 1f",
            "clt",
            "push r18",
            "push r19",
            "push r21",
            "1:",
            "subi r20, 8",
            "brcs 3f",
            "2:",
            mac!(), mac!(), mac!(), mac!(), mac!(), mac!(), mac!(), mac!(),
            "subi r20, 8",
            "brcc 2b",
            "3:",
            "sbrs r20, 2",
            "rjmp 4f",
            mac!(), mac!(), mac!(), mac!(),
            "4:",
            "sbrs r20, 1",
            "rjmp 5f",
            mac!(), mac!(),
            "5:",
            "sbrs r20, 0",
            "rjmp 6f",
            mac!(),
            "6:",
            "brts 7f",
            "set",
            "pop r20",
            "pop r27",
            "pop r26",
            "rjmp 1b",
            "7:",
            "clr r1",
            // Sign-extend the 24-bit sum into r25.
            "mov r25, r24",
            "lsl r25",
            "sbc r25, r25",
            inout("r18") b.as_ptr() as u8 => _,
            inout("r19") (b.as_ptr() as u16 >> 8) as u8 => _,
            inout("r20") a.len() as u8 => _,
            in("r21") b.len() as u8,
            out("r23r22") lo,
            out("r25r24") hi,
            inout("Z") w_addr => _,
            inout("X") a.as_ptr() as u16 => _,
            options(readonly),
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
        let wi = crate::flash::read_byte(w) as i8;
        acc = acc.wrapping_add(wi as i32 * v as i32);
        w = w.wrapping_add(1);
    }
    acc
}
