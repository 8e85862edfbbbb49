//! A layer's per-channel arithmetic, hand-written: the four flash reads of a bias or a
//! multiplier, and the requantization of a channel into int8. LLVM's AVR code for the
//! portable requantization (`firmware::inference::requantize`, then the zero point and the
//! int8 clamp) costs about 900 cycles per channel in 32-bit libgcc multiplies, variable
//! shifts and spills; this is about 100, for the same int8 on every input (the `kernel`
//! binary checks it against the portable code in simavr).
//!
//! Why one formula serves: [`requantize`](firmware::inference::requantize) is
//! `round(P / 2^R)` (half up) with `P = acc * m16` (48 bits, `m16 = round(multiplier / 2^16)
//! <= 2^15`) and `R = max(15 - shift, 0)`, and each of its saturations lands on the same
//! int8 as the exact quotient after the zero point and the clamp. For `shift < 0` (every
//! channel of a trained hidden layer) `R >= 16`, so with `P15 = floor(P / 2^15)` (exact in
//! 32 bits, as `|P| <= 2^46`) and `x = P15 >> (R - 16)` the quotient is `floor((x + 1) / 2)`;
//! from `R - 16 = 31` on it is 0. The rest (`shift >= 0`: large multipliers, the action
//! layer at most) takes the portable code.

use core::arch::asm;

/// Four flash bytes from byte address `addr`, little-endian.
#[inline(always)]
pub fn read_u32(addr: u16) -> u32 {
    let (lo, hi): (u16, u16);
    // SAFETY: `lpm` only reads program memory; Z advances over the four bytes.
    unsafe {
        asm!(
            "lpm r22, Z+",
            "lpm r23, Z+",
            "lpm r24, Z+",
            "lpm r25, Z+",
            inout("Z") addr => _,
            out("r25r24") hi,
            out("r23r22") lo,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    (hi as u32) << 16 | lo as u32
}

/// `clamp(requantize(acc, multiplier, shift) + zp, -128, 127)` (see the module docs).
#[inline(always)]
pub fn requantize_i8(acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
    if shift >= 0 || multiplier <= 0 {
        return portable(acc, multiplier, shift, zp);
    }
    let out: u8;
    // Registers: acc r25:r24:r23:r22 (bytes a3..a0), m16 r27:r26, P's bytes 1..5 in
    // r18..r21 and r30 (byte 0 never carries into them), zero r31, the shift count r26
    // once m16 is spent. All call-clobbered; r1 is cleared again before the block ends.
    //
    // SAFETY: register arithmetic only.
    unsafe {
        asm!(
            // m16 = round(multiplier / 2^16): the high half plus bit 15.
            "movw r26, r20",
            "sbrc r19, 7",
            "adiw r26, 1",
            "clr r31",
            // P = acc * m16 with acc unsigned, by columns of 8×8-bit products.
            "mul r22, r26",
            "mov r18, r1",
            "clr r19",
            "clr r20",
            "clr r21",
            "clr r30",
            "mul r22, r27",
            "add r18, r0",
            "adc r19, r1",
            "adc r20, r31",
            "mul r23, r26",
            "add r18, r0",
            "adc r19, r1",
            "adc r20, r31",
            "mul r23, r27",
            "add r19, r0",
            "adc r20, r1",
            "adc r21, r31",
            "mul r24, r26",
            "add r19, r0",
            "adc r20, r1",
            "adc r21, r31",
            "mul r24, r27",
            "add r20, r0",
            "adc r21, r1",
            "adc r30, r31",
            "mul r25, r26",
            "add r20, r0",
            "adc r21, r1",
            "adc r30, r31",
            "mul r25, r27",
            "add r21, r0",
            "adc r30, r1",
            // A negative acc is its unsigned value minus 2^32: P -= m16 * 2^32.
            "sbrs r25, 7",
            "rjmp 1f",
            "sub r21, r26",
            "sbc r30, r27",
            "1:",
            // P15 = P >> 15 into r30:r21:r20:r19 (bit 7 of P's byte 1 shifted in).
            "lsl r18",
            "rol r19",
            "rol r20",
            "rol r21",
            "rol r30",
            // s = R - 16 = -1 - shift = !shift; from 31 on the quotient is 0.
            "mov r26, r16",
            "com r26",
            "cpi r26, 31",
            "brcc 8f",
            // x = P15 >> s: two bytes, a byte, then bits.
            "sbrs r26, 4",
            "rjmp 2f",
            "mov r19, r21",
            "mov r20, r30",
            "mov r21, r30",
            "lsl r21",
            "sbc r21, r21",
            "mov r30, r21",
            "2:",
            "sbrs r26, 3",
            "rjmp 3f",
            "mov r19, r20",
            "mov r20, r21",
            "mov r21, r30",
            "lsl r30",
            "sbc r30, r30",
            "3:",
            "andi r26, 7",
            "breq 5f",
            "4:",
            "asr r30",
            "ror r21",
            "ror r20",
            "ror r19",
            "dec r26",
            "brne 4b",
            "5:",
            // v = floor((x + 1) / 2): x >> 1 plus the bit shifted out.
            "asr r30",
            "ror r21",
            "ror r20",
            "ror r19",
            "adc r19, r31",
            "adc r20, r31",
            "adc r21, r31",
            "adc r30, r31",
            // v into [-256, 255] (r20:r19): further out, the clamp below gives the same.
            "sbrc r30, 7",
            "rjmp 6f",
            "or r30, r21",
            "or r30, r20",
            "breq 7f",
            "ldi r19, 0xFF",
            "clr r20",
            "rjmp 7f",
            "6:",
            "and r30, r21",
            "and r30, r20",
            "cpi r30, 0xFF",
            "breq 7f",
            "clr r19",
            "ldi r20, 0xFF",
            "7:",
            // v + zp, clamped to int8: it fits when the high byte is the low one's sign.
            "mov r26, r17",
            "mov r27, r17",
            "lsl r27",
            "sbc r27, r27",
            "add r19, r26",
            "adc r20, r27",
            "mov r24, r19",
            "lsl r19",
            "sbc r19, r19",
            "cp r19, r20",
            "breq 9f",
            "ldi r24, 0x7F",
            "sbrc r20, 7",
            "ldi r24, 0x80",
            "rjmp 9f",
            "8:",
            "mov r24, r17",
            "9:",
            "clr r1",
            inout("r22") acc as u8 => _,
            inout("r23") (acc >> 8) as u8 => _,
            inout("r24") (acc >> 16) as u8 => out,
            inout("r25") (acc >> 24) as u8 => _,
            inout("r18") multiplier as u8 => _,
            inout("r19") (multiplier >> 8) as u8 => _,
            inout("r20") (multiplier >> 16) as u8 => _,
            inout("r21") (multiplier >> 24) as u8 => _,
            in("r16") shift as u8,
            in("r17") zp as u8,
            out("r26") _,
            out("r27") _,
            out("r30") _,
            out("r31") _,
            options(pure, nomem, nostack),
        );
    }
    out as i8
}

/// The portable channel arithmetic, as `firmware`'s `WeightStore` default computes it: the
/// path for `shift >= 0` and non-positive multipliers, and the reference the `kernel`
/// binary checks [`requantize_i8`] against.
#[inline(never)]
pub fn portable(acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
    firmware::inference::requantize(acc, multiplier, shift)
        .saturating_add(zp as i32)
        .clamp(-128, 127) as i8
}
