//! Two weight rows over one input at once (the robot firmware's kernel; see [`crate::dot`]
//! for the one-row kernel the kilolib library keeps): each input byte is loaded once
//! (`ld x, X+`) for both rows, so a pair of MACs costs 20 cycles where one row at a time
//! takes 22.
//!
//! `lpm` reads flash only through Z, so Z has to move between the rows. Doing that per input
//! would cost more than the shared load saves; instead, a block reads 8 weights of one row
//! ahead into r16..r23, moves Z to the other row (two `movw`), and then streams that row
//! while using the weights read ahead. Inside the blocks a row's sum is a signed 16-bit sum
//! `a1:a0` and a high byte `a2` counting its overflows (the sum is `a2 · 65536 + a1:a0`), so
//! a product costs 3 cycles to add instead of the 4 of a plain 24-bit add:
//!
//! ```text
//! lpm  w, Z+      3   streamed row's weight
//! ld   x, X+      2   input, shared by both rows
//! muls w, x       2   r1:r0 = w * x
//! add  a0, r0     1
//! adc  a1, r1     1   16-bit sum += product
//! brvs stub       1   signed overflow (rare): the stub moves a2 by ±1 (C says which way),
//!                     5 or 6 cycles more, and jumps back
//! muls h, x       2   the row read ahead: the same 3-cycle add into its own sum
//! ```
//! 16 MACs take 24 (the `lpm`s ahead) + 8 × 15 + 2 (`movw`) = 146 cycles and 4 of loop
//! control, plus 5 or 6 per overflow; the next block swaps the rows' roles, so Z never has
//! to be moved back (a single block type moving Z back would save 218 B of flash for 0.14
//! cycles per MAC more, measured). Fewer than 8 inputs left, the sums go back to plain
//! 24-bit ones (`sbrc`/`dec`, and the other way at the next piece) and take runs of 4, 2
//! and 1 with the 4-cycle add (`muls` sets C to the product's sign; `sbc a2, zero` adds the
//! sign extension up front, `add`, `adc`, `adc a2, zero` the low 16 bits), Z moved there and
//! back once per run. One call takes the input in two pieces (the history ring's
//! oldest-first halves) of any lengths up to [`crate::dot::CHUNK`] together (the 24-bit
//! sums' limit).
//!
//! Cycles (simavr, `cargo xtask avr-report`; the call through `dot2_two_rows_fitting`
//! included):
//!
//! | inputs | one row ([`crate::dot`]) | two rows | two rows, every sum overflowing |
//! |-------:|-------------------------:|---------:|--------------------------------:|
//! |      8 |                      252 |      487 |                                 |
//! |     48 |                      707 |     1239 |                            1761 |
//! |    230 |                     2773 |     4720 |                            7123 |
//! |    504 |                     6248 |     9936 |                                 |
//!
//! The control step of the default-size policy (230-32-16-2): 10.15 cycles per MAC, the
//! flash store's range checks and call included (the plain 24-bit add measured 11.03). The
//! time depends on the data only through the overflows: an input built to overflow every
//! partial sum (the last column; trained weights and real inputs overflow a few times per
//! row) costs about 50% more.
//!
//! One row alone (the odd last row of a layer) is the pair kernel over that row twice: it
//! costs a pair's cycles, once per layer at most, and saves the one-row kernel's flash.

use core::arch::asm;

/// `[Σ w1·(a ++ b), Σ w2·(a ++ b)]` for the rows at flash byte addresses `w_addr` and
/// `w_addr + stride`, in one kernel call: callers check that `a` and `b` together are at most
/// [`crate::dot::CHUNK`] long (otherwise the 24-bit sums may wrap, though nothing is read
/// outside `a`, `b` and flash).
pub fn dot2_two_rows_fitting(w_addr: u16, stride: u16, a: &[i8], b: &[i8]) -> [i32; 2] {
    let (a_len, b_len) = (a.len() as u16, b.len() as u16);
    // SAFETY: two slices' addresses and lengths.
    let both = unsafe {
        two_rows(
            w_addr,
            stride,
            a.as_ptr() as u16,
            a_len,
            b.as_ptr() as u16,
            b_len,
        )
    };
    [(both >> 32) as i32, both as i32]
}

/// The 24-bit accumulate of r1:r0 (C = its sign, from `muls`) into `lo`, `mid`, `hi`;
/// r8 holds zero.
macro_rules! accumulate {
    ($lo:literal, $mid:literal, $hi:literal) => {
        concat!(
            "sbc ", $hi, ", r8\n", "add ", $lo, ", r0\n", "adc ", $mid, ", r1\n", "adc ", $hi,
            ", r8\n",
        )
    };
}

/// Accumulator of the first row (r4:r3:r2) and of the second (r5:r7:r6).
macro_rules! acc_first {
    () => {
        accumulate!("r2", "r3", "r4")
    };
}
macro_rules! acc_second {
    () => {
        accumulate!("r6", "r7", "r5")
    };
}

/// One input of a run after the blocks (plain 24-bit sums): the streamed row's weight from Z
/// into r24, the input into r25, both products; `$ahead` holds the other row's weight for
/// this input.
macro_rules! unit {
    ($ahead:literal, $streamed_acc:ident, $ahead_acc:ident) => {
        concat!(
            "lpm r24, Z+\n",
            "ld r25, X+\n",
            "muls r24, r25\n",
            $streamed_acc!(),
            "muls ",
            $ahead,
            ", r25\n",
            $ahead_acc!(),
        )
    };
}

/// Eight weights from Z into r16..r23.
macro_rules! read_ahead {
    () => {
        concat!(
            "lpm r16, Z+\n",
            "lpm r17, Z+\n",
            "lpm r18, Z+\n",
            "lpm r19, Z+\n",
            "lpm r20, Z+\n",
            "lpm r21, Z+\n",
            "lpm r22, Z+\n",
            "lpm r23, Z+\n",
        )
    };
}

/// One input of a block in the fast form (see the module docs): the streamed row's weight from
/// Z into r24, the input into r25, both products, each added into its row's 16-bit sum with
/// the signed overflow sent to the unit's stubs ([`overflow_stubs`]). `$k` numbers the unit
/// in its block (labels 7k0/7k1 the stubs, 9k0/9k1 the way back), `$dir` says where its stubs
/// lie (`b` before the block, `f` after).
macro_rules! fast_unit {
    ($ahead:literal, $s_lo:literal, $s_mid:literal, $a_lo:literal, $a_mid:literal,
     $k:literal, $dir:literal) => {
        concat!(
            "lpm r24, Z+\n",
            "ld r25, X+\n",
            "muls r24, r25\n",
            "add ",
            $s_lo,
            ", r0\n",
            "adc ",
            $s_mid,
            ", r1\n",
            "brvs 7",
            $k,
            "0",
            $dir,
            "\n",
            "9",
            $k,
            "0:\n",
            "muls ",
            $ahead,
            ", r25\n",
            "add ",
            $a_lo,
            ", r0\n",
            "adc ",
            $a_mid,
            ", r1\n",
            "brvs 7",
            $k,
            "1",
            $dir,
            "\n",
            "9",
            $k,
            "1:\n",
        )
    };
}

/// Unit `$k`'s two stubs: its 16-bit sum overflowed, upwards when C is clear (both addends
/// were non-negative), downwards when set (both negative), so that row's high byte moves by
/// one; then back into the unit (`$back`: `f` for stubs before the block, `b` after).
macro_rules! overflow_stubs {
    ($s_hi:literal, $a_hi:literal, $k:literal, $back:literal) => {
        concat!(
            "7", $k, "0:\n", "brcs 8", $k, "0f\n", "inc ", $s_hi, "\n", "rjmp 9", $k, "0", $back,
            "\n", "8", $k, "0:\n", "dec ", $s_hi, "\n", "rjmp 9", $k, "0", $back, "\n", "7", $k,
            "1:\n", "brcs 8", $k, "1f\n", "inc ", $a_hi, "\n", "rjmp 9", $k, "1", $back, "\n", "8",
            $k, "1:\n", "dec ", $a_hi, "\n", "rjmp 9", $k, "1", $back, "\n",
        )
    };
}

/// Eight inputs: the second row read ahead, the first streamed (Z on the second row at the
/// start, on the first at the end; r11:r10 holds the first row's place on entry, r13:r12
/// the second's on exit). Units 1..4 have their stubs before the block, 5..8 after (`brvs`
/// reaches 64 words).
macro_rules! block_second_ahead {
    () => {
        concat!(
            read_ahead!(),
            "movw r12, r30\n",
            "movw r30, r10\n",
            fast_unit!("r16", "r2", "r3", "r6", "r7", "1", "b"),
            fast_unit!("r17", "r2", "r3", "r6", "r7", "2", "b"),
            fast_unit!("r18", "r2", "r3", "r6", "r7", "3", "b"),
            fast_unit!("r19", "r2", "r3", "r6", "r7", "4", "b"),
            fast_unit!("r20", "r2", "r3", "r6", "r7", "5", "f"),
            fast_unit!("r21", "r2", "r3", "r6", "r7", "6", "f"),
            fast_unit!("r22", "r2", "r3", "r6", "r7", "7", "f"),
            fast_unit!("r23", "r2", "r3", "r6", "r7", "8", "f"),
        )
    };
}

/// The same with the roles swapped (Z on the first row at the start, on the second at the
/// end; r13:r12 holds the second row's place on entry, r11:r10 the first's on exit).
macro_rules! block_first_ahead {
    () => {
        concat!(
            read_ahead!(),
            "movw r10, r30\n",
            "movw r30, r12\n",
            fast_unit!("r16", "r6", "r7", "r2", "r3", "1", "b"),
            fast_unit!("r17", "r6", "r7", "r2", "r3", "2", "b"),
            fast_unit!("r18", "r6", "r7", "r2", "r3", "3", "b"),
            fast_unit!("r19", "r6", "r7", "r2", "r3", "4", "b"),
            fast_unit!("r20", "r6", "r7", "r2", "r3", "5", "f"),
            fast_unit!("r21", "r6", "r7", "r2", "r3", "6", "f"),
            fast_unit!("r22", "r6", "r7", "r2", "r3", "7", "f"),
            fast_unit!("r23", "r6", "r7", "r2", "r3", "8", "f"),
        )
    };
}

/// The stubs of a block's units 1..4 (placed before it) or 5..8 (after it); `$s_hi` is the
/// streamed row's high byte, `$a_hi` the read-ahead row's.
macro_rules! stubs_before {
    ($s_hi:literal, $a_hi:literal) => {
        concat!(
            overflow_stubs!($s_hi, $a_hi, "1", "f"),
            overflow_stubs!($s_hi, $a_hi, "2", "f"),
            overflow_stubs!($s_hi, $a_hi, "3", "f"),
            overflow_stubs!($s_hi, $a_hi, "4", "f"),
        )
    };
}
macro_rules! stubs_after {
    ($s_hi:literal, $a_hi:literal) => {
        concat!(
            overflow_stubs!($s_hi, $a_hi, "5", "b"),
            overflow_stubs!($s_hi, $a_hi, "6", "b"),
            overflow_stubs!($s_hi, $a_hi, "7", "b"),
            overflow_stubs!($s_hi, $a_hi, "8", "b"),
        )
    };
}

/// The kernel itself, inline, for a caller that wraps it in its own out-of-line function
/// (the flash store does, with its range checks): both sums in one `u64` (first row in the
/// high half). `a` and `b` are the pieces' SRAM addresses, `a_len` and `b_len` their
/// lengths; together at most [`crate::dot::CHUNK`], and both rows lie in flash.
///
/// # Safety
/// `a..a + a_len` and `b..b + b_len` must be readable SRAM (two slices).
#[inline(always)]
pub unsafe fn two_rows(w_addr: u16, stride: u16, a: u16, a_len: u16, b: u16, b_len: u16) -> u64 {
    let (first_lo, first_hi, second_lo, second_hi): (u16, u16, u16, u16);
    // Registers: accumulators r4:r3:r2 (first row) and r5:r7:r6 (second; in the blocks, the
    // high byte over a signed 16-bit sum, see the module docs), zero r8, blocks of 8
    // left r9, the rows' places r11:r10 (first) and r13:r12 (second) while Z is on the other,
    // inputs left after the blocks r14, read-ahead weights r16..r23, streamed weight r24,
    // input r25, X = input, Z = weights. The second piece's pointer and length wait on the
    // stack during the first (only when it is not empty); T says there is no further piece.
    // MULS needs its operands in r16..r31.
    //
    // SAFETY: `a` and `b` are two slices with their lengths (this function's contract), so the
    // kernel reads only their bytes of SRAM, and as many flash bytes from each row; r0 is scratch
    // and r1 is cleared again before the block ends, as LLVM requires; the four bytes pushed
    // are popped again.
    unsafe {
        asm!(
            "clr r2",
            "clr r3",
            "movw r4, r2",
            "movw r6, r2",
            "mov r8, r2",
            // Z on the second row, the first row's place in r11:r10.
            "movw r10, r30",
            "add r30, r20",
            "adc r31, r21",
            "set",
            "mov r9, r16",
            "or r9, r17",
            "breq 1f",
            "clt",
            "push r22",
            "push r23",
            "push r16",
            "push r17",
            // A piece of r25:r24 inputs from X: blocks of 8 into r9, the rest into r14.
            "1:",
            "mov r9, r24",
            "andi r24, 7",
            "mov r14, r24",
            "mov r24, r9",
            "lsr r25",
            "ror r24",
            "lsr r25",
            "ror r24",
            "lsr r25",
            "ror r24",
            "mov r9, r24",
            // The sums to the blocks' form: the high byte counts the 16-bit sum as signed.
            "sbrc r3, 7",
            "inc r4",
            "sbrc r7, 7",
            "inc r5",
            "tst r9",
            "brne 2f",
            "rjmp 4f",
            stubs_before!("r4", "r5"),
            "2:",
            block_second_ahead!(),
            "dec r9",
            "breq 5f",
            "rjmp 3f",
            // Back to Z on the second row for the rest.
            "5:",
            "movw r10, r30",
            "movw r30, r12",
            "rjmp 4f",
            stubs_after!("r4", "r5"),
            stubs_before!("r5", "r4"),
            "3:",
            block_first_ahead!(),
            "dec r9",
            "breq 4f",
            "rjmp 2b",
            stubs_after!("r5", "r4"),
            "4:",
            // The sums back to plain 24-bit ones for the rest.
            "sbrc r3, 7",
            "dec r4",
            "sbrc r7, 7",
            "dec r5",
            // The rest (r14 < 8 inputs) as runs of 4, 2 and 1 picked by its bits, each with
            // the second row read ahead: Z on the second row, the first's place in r11:r10.
            "sbrs r14, 2",
            "rjmp 8f",
            "lpm r16, Z+",
            "lpm r17, Z+",
            "lpm r18, Z+",
            "lpm r19, Z+",
            "movw r12, r30",
            "movw r30, r10",
            unit!("r16", acc_first, acc_second),
            unit!("r17", acc_first, acc_second),
            unit!("r18", acc_first, acc_second),
            unit!("r19", acc_first, acc_second),
            "movw r10, r30",
            "movw r30, r12",
            "8:",
            "sbrs r14, 1",
            "rjmp 9f",
            "lpm r16, Z+",
            "lpm r17, Z+",
            "movw r12, r30",
            "movw r30, r10",
            unit!("r16", acc_first, acc_second),
            unit!("r17", acc_first, acc_second),
            "movw r10, r30",
            "movw r30, r12",
            "9:",
            "sbrs r14, 0",
            "rjmp 6f",
            "lpm r16, Z+",
            "movw r12, r30",
            "movw r30, r10",
            unit!("r16", acc_first, acc_second),
            "movw r10, r30",
            "movw r30, r12",
            "6:",
            "brts 7f",
            "set",
            "pop r25",
            "pop r24",
            "pop r27",
            "pop r26",
            "rjmp 1b",
            "7:",
            "clr r1",
            // Both sums sign-extended to 32 bits.
            "movw r22, r2",
            "mov r24, r4",
            "mov r25, r4",
            "lsl r25",
            "sbc r25, r25",
            "movw r18, r6",
            "mov r20, r5",
            "mov r21, r5",
            "lsl r21",
            "sbc r21, r21",
            inout("Z") w_addr => _,
            inout("X") a => _,
            inout("r21r20") stride => second_hi,
            inout("r23r22") b => first_lo,
            inout("r25r24") a_len => first_hi,
            inout("r17r16") b_len => _,
            out("r19r18") second_lo,
            out("r2") _,
            out("r3") _,
            out("r4") _,
            out("r5") _,
            out("r6") _,
            out("r7") _,
            out("r8") _,
            out("r9") _,
            out("r10") _,
            out("r11") _,
            out("r12") _,
            out("r13") _,
            out("r14") _,
            options(readonly),
        );
    }
    (first_hi as u64) << 48 | (first_lo as u64) << 32 | (second_hi as u64) << 16 | second_lo as u64
}
