//! A layer's per-channel arithmetic, hand-written: the flash reads of a channel's bias and
//! multiplier, and its requantization into int8. LLVM's AVR code for the portable version
//! (`firmware::inference::requantize`, then the zero point and the int8 clamp) costs about
//! 900 cycles per channel in libgcc's 32-bit multiplies, variable shifts and spills; a whole
//! channel here is about 200 (the store's call and range checks included), for the same int8
//! on every input: the `kernel` binary checks it against the portable code in simavr. Both
//! robot builds use it, so neither links the 32-bit requantization.
//!
//! Why one formula serves: [`requantize`](firmware::inference::requantize) is
//! `round(P / 2^R)` (half up) with `P = acc * m16` (48 bits, `m16 = round(multiplier / 2^16)
//! <= 2^15`) and `R = max(15 - shift, 0)`, and each of its saturations lands on the same
//! int8 as the exact quotient after the zero point and the clamp. For `shift < 0` (every
//! channel of a trained hidden layer) `R >= 16`, so with `P15 = floor(P / 2^15)` (exact in
//! 32 bits, as `|P| <= 2^46`) and `x = P15 >> (R - 16)` the quotient is `floor((x + 1) / 2)`;
//! from `R - 16 = 31` on it is 0. For `shift >= 0` (large multipliers: the action layer at
//! most) `R < 16`, and the quotient is `floor((x + 1) / 2)` with `x = P >> (R - 1)` over all
//! 48 bits (`P` itself for `R = 0`). Either quotient is then saturated into [-256, 255],
//! which changes no int8 after the zero point and the clamp.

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

/// The requantization itself, for `asm!`: acc r25:r24:r23:r22, multiplier r21:r20:r19:r18,
/// the shift in r16, zp in r17; the int8 out in r24. A negative multiplier gives zp
/// (a zero one, or one below 2^15, does through m16 = 0). Registers: m16 r27:r26, P's bytes
/// 0..5 in r15, r18..r21 and r30, zero r31, the shift count r26 once m16 is spent; r15 is
/// declared clobbered (LLVM saves it), the rest are call-clobbered; r1 is cleared again at
/// the end.
macro_rules! requantize_asm {
    () => {
        concat!(
            "sbrc r21, 7\n",
            "rjmp 8f\n",
            // m16 = round(multiplier / 2^16): the high half plus bit 15.
            "movw r26, r20\n",
            "sbrc r19, 7\n",
            "adiw r26, 1\n",
            "clr r31\n",
            // P = acc * m16 with acc unsigned, by columns of 8×8-bit products.
            "mul r22, r26\n",
            "mov r15, r0\n",
            "mov r18, r1\n",
            "clr r19\n",
            "clr r20\n",
            "clr r21\n",
            "clr r30\n",
            "mul r22, r27\n",
            "add r18, r0\n",
            "adc r19, r1\n",
            "adc r20, r31\n",
            "mul r23, r26\n",
            "add r18, r0\n",
            "adc r19, r1\n",
            "adc r20, r31\n",
            "mul r23, r27\n",
            "add r19, r0\n",
            "adc r20, r1\n",
            "adc r21, r31\n",
            "mul r24, r26\n",
            "add r19, r0\n",
            "adc r20, r1\n",
            "adc r21, r31\n",
            "mul r24, r27\n",
            "add r20, r0\n",
            "adc r21, r1\n",
            "adc r30, r31\n",
            "mul r25, r26\n",
            "add r20, r0\n",
            "adc r21, r1\n",
            "adc r30, r31\n",
            "mul r25, r27\n",
            "add r21, r0\n",
            "adc r30, r1\n",
            // A negative acc is its unsigned value minus 2^32: P -= m16 * 2^32.
            "sbrs r25, 7\n",
            "rjmp 1f\n",
            "sub r21, r26\n",
            "sbc r30, r27\n",
            "1:\n",
            // shift >= 0: R = max(15 - shift, 0) < 16, the whole 48-bit P in
            // r30:r21:r20:r19:r18:r15. For R = 0 v = P; else v = floor((x + 1) / 2) with
            // x = P >> (R - 1), a byte and bits.
            "sbrc r16, 7\n",
            "rjmp 20f\n",
            "cpi r16, 15\n",
            "brsh 14f\n",
            "ldi r26, 14\n",
            "sub r26, r16\n",
            "sbrs r26, 3\n",
            "rjmp 10f\n",
            "mov r15, r18\n",
            "mov r18, r19\n",
            "mov r19, r20\n",
            "mov r20, r21\n",
            "mov r21, r30\n",
            "lsl r30\n",
            "sbc r30, r30\n",
            "10:\n",
            "andi r26, 7\n",
            "breq 12f\n",
            "11:\n",
            "asr r30\n",
            "ror r21\n",
            "ror r20\n",
            "ror r19\n",
            "ror r18\n",
            "ror r15\n",
            "dec r26\n",
            "brne 11b\n",
            "12:\n",
            "asr r30\n",
            "ror r21\n",
            "ror r20\n",
            "ror r19\n",
            "ror r18\n",
            "ror r15\n",
            "adc r15, r31\n",
            "adc r18, r31\n",
            "adc r19, r31\n",
            "adc r20, r31\n",
            "adc r21, r31\n",
            "adc r30, r31\n",
            // v (48 bits) into [-256, 255] as r20:r19, then the common end.
            "14:\n",
            "sbrc r30, 7\n",
            "rjmp 16f\n",
            "or r30, r21\n",
            "or r30, r20\n",
            "or r30, r19\n",
            "or r30, r18\n",
            "breq 15f\n",
            "ldi r19, 0xFF\n",
            "clr r20\n",
            "rjmp 7f\n",
            "15:\n",
            "mov r19, r15\n",
            "clr r20\n",
            "rjmp 7f\n",
            "16:\n",
            "and r30, r21\n",
            "and r30, r20\n",
            "and r30, r19\n",
            "and r30, r18\n",
            "cpi r30, 0xFF\n",
            "breq 17f\n",
            "clr r19\n",
            "ldi r20, 0xFF\n",
            "rjmp 7f\n",
            "17:\n",
            "mov r19, r15\n",
            "ldi r20, 0xFF\n",
            "rjmp 7f\n",
            "20:\n",
            // P15 = P >> 15 into r30:r21:r20:r19 (bit 7 of P's byte 1 shifted in).
            "lsl r18\n",
            "rol r19\n",
            "rol r20\n",
            "rol r21\n",
            "rol r30\n",
            // s = R - 16 = -1 - shift = !shift; from 31 on the quotient is 0.
            "mov r26, r16\n",
            "com r26\n",
            "cpi r26, 31\n",
            "brcc 8f\n",
            // x = P15 >> s: two bytes, a byte, then bits.
            "sbrs r26, 4\n",
            "rjmp 2f\n",
            "mov r19, r21\n",
            "mov r20, r30\n",
            "mov r21, r30\n",
            "lsl r21\n",
            "sbc r21, r21\n",
            "mov r30, r21\n",
            "2:\n",
            "sbrs r26, 3\n",
            "rjmp 3f\n",
            "mov r19, r20\n",
            "mov r20, r21\n",
            "mov r21, r30\n",
            "lsl r30\n",
            "sbc r30, r30\n",
            "3:\n",
            "andi r26, 7\n",
            "breq 5f\n",
            "4:\n",
            "asr r30\n",
            "ror r21\n",
            "ror r20\n",
            "ror r19\n",
            "dec r26\n",
            "brne 4b\n",
            "5:\n",
            // v = floor((x + 1) / 2): x >> 1 plus the bit shifted out.
            "asr r30\n",
            "ror r21\n",
            "ror r20\n",
            "ror r19\n",
            "adc r19, r31\n",
            "adc r20, r31\n",
            "adc r21, r31\n",
            "adc r30, r31\n",
            // v into [-256, 255] (r20:r19): further out, the clamp below gives the same.
            "sbrc r30, 7\n",
            "rjmp 6f\n",
            "or r30, r21\n",
            "or r30, r20\n",
            "breq 7f\n",
            "ldi r19, 0xFF\n",
            "clr r20\n",
            "rjmp 7f\n",
            "6:\n",
            "and r30, r21\n",
            "and r30, r20\n",
            "cpi r30, 0xFF\n",
            "breq 7f\n",
            "clr r19\n",
            "ldi r20, 0xFF\n",
            "7:\n",
            // v + zp, clamped to int8: it fits when the high byte is the low one's sign.
            "mov r26, r17\n",
            "mov r27, r17\n",
            "lsl r27\n",
            "sbc r27, r27\n",
            "add r19, r26\n",
            "adc r20, r27\n",
            "mov r24, r19\n",
            "lsl r19\n",
            "sbc r19, r19\n",
            "cp r19, r20\n",
            "breq 9f\n",
            "ldi r24, 0x7F\n",
            "sbrc r20, 7\n",
            "ldi r24, 0x80\n",
            "rjmp 9f\n",
            "8:\n",
            "mov r24, r17\n",
            "9:\n",
            "clr r1\n",
        )
    };
}

/// `clamp(requantize(acc, multiplier, shift) + zp, -128, 127)` (see the module docs).
#[inline(always)]
pub fn requantize_i8(acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
    let out: u8;
    // SAFETY: register arithmetic only.
    unsafe {
        asm!(
            requantize_asm!(),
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
            out("r15") _,
            out("r26") _,
            out("r27") _,
            out("r30") _,
            out("r31") _,
            options(pure, nomem, nostack),
        );
    }
    out as i8
}

/// A whole output channel: `requantize_i8(dot + the bias at flash address bias, the
/// multiplier at flash address multiplier, shift, zp)`, the eight flash reads and the
/// arithmetic in one block (callers check both words lie in the store).
#[inline(always)]
pub fn channel(dot: i32, bias: u16, multiplier: u16, shift: i8, zp: i8) -> i8 {
    let out: u8;
    // SAFETY: `lpm` only reads program memory; the rest is register arithmetic.
    unsafe {
        asm!(
            // acc = dot + bias; then the multiplier into r21:r20:r19:r18.
            "lpm r18, Z+",
            "lpm r19, Z+",
            "lpm r20, Z+",
            "lpm r21, Z+",
            "add r22, r18",
            "adc r23, r19",
            "adc r24, r20",
            "adc r25, r21",
            "movw r30, r26",
            "lpm r18, Z+",
            "lpm r19, Z+",
            "lpm r20, Z+",
            "lpm r21, Z+",
            requantize_asm!(),
            inout("r22") dot as u8 => _,
            inout("r23") (dot >> 8) as u8 => _,
            inout("r24") (dot >> 16) as u8 => out,
            inout("r25") (dot >> 24) as u8 => _,
            out("r18") _,
            out("r19") _,
            out("r20") _,
            out("r21") _,
            in("r16") shift as u8,
            in("r17") zp as u8,
            out("r15") _,
            inout("X") multiplier => _,
            inout("Z") bias => _,
            options(pure, readonly, nostack),
        );
    }
    out as i8
}

/// The portable channel arithmetic, as `firmware`'s `WeightStore` default computes it: the
/// reference the `kernel` binary checks [`requantize_i8`] and [`channel`] against.
#[inline(never)]
pub fn portable(acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
    firmware::inference::requantize(acc, multiplier, shift)
        .saturating_add(zp as i32)
        .clamp(-128, 127) as i8
}
