//! The simavr check of the int8 kernel: `dot_selftest=PASS|FAIL` against a plain loop on random
//! vectors (lengths 0..=512, random flash offsets, all-extreme and random inputs; each whole
//! and split in two pieces at a random point; the one-row kernel, and the pair kernel on two
//! rows at random distances, the same row twice included; the flash store's pair and one-row
//! calls, rows reaching past its end included; the pair kernel on rows of -128 and of 127
//! with inputs that overflow its 16-bit partial sums, upwards and downwards), then
//! `kernel n=... cycles=...` for one row and `two_rows n=... cycles=...` for a pair of rows,
//! each one call over a few lengths, and `two_rows_worst n=... cycles=...` for a pair on the
//! overflowing inputs.
#![no_std]
#![no_main]
#![feature(abi_avr_interrupt)]

use firmware::WeightStore;
use robot_avr::{cycles, dot, reg, requant, stack, two_row_dot, uart};

robot_avr::cycle_counter_vector!();

robot_avr::progmem!(static IMAGE = robot_avr::DEFAULT_IMAGE;);

/// Rows of the extreme weights: 256 of -128, then 256 of 127.
const EXTREME_WEIGHTS: [u8; 512] = {
    let mut w = [0x7Fu8; 512];
    let mut i = 0;
    while i < 256 {
        w[i] = 0x80;
        i += 1;
    }
    w
};
robot_avr::progmem!(static EXTREMES = &EXTREME_WEIGHTS;);

/// Inputs that make every 16-bit partial sum of a -128 row overflow, upwards and downwards
/// in turn (-128, -128, then 127 and -128 alternating): the pair kernel's slowest input.
fn overflowing_inputs(x: &mut [i8]) {
    for (i, v) in x.iter_mut().enumerate() {
        *v = if i < 2 || i % 2 == 1 { -128 } else { 127 };
    }
}

/// The pair kernel on the extreme rows (each -128 row, each 127 row, and one reaching from
/// the -128s into the 127s) over extreme, overflowing and random inputs, whole and split;
/// returns the failures.
#[inline(never)]
fn extremes_selftest(x: &mut [i8; 512], next: &mut impl FnMut() -> u32) -> u32 {
    let store = EXTREMES.store();
    let mut fails = 0u32;
    for case in 0..64u32 {
        let n = match case % 4 {
            0 => 256 - (case / 4) as usize % 3,
            1 => (case / 4) as usize,
            _ => (next() % 257) as usize,
        };
        match case % 8 {
            0 | 1 => x.fill(-128),
            2 | 3 => x.fill(127),
            4 | 5 => overflowing_inputs(x),
            _ => x.iter_mut().for_each(|v| *v = next() as i8),
        }
        let xs = x.get(..n).unwrap_or(&[]);
        let split = (next() as usize) % (n + 1);
        let (a, b) = xs.split_at_checked(split).unwrap_or((xs, &[]));
        let (first, stride) = match case % 3 {
            0 => (0usize, 0usize),
            1 => (0, 256),
            _ => (128, 256 - n.min(128)),
        };
        let want = [
            dot::dot_reference(store.addr(first), xs),
            dot::dot_reference(store.addr(first + stride), xs),
        ];
        if two_row_dot::dot2_two_rows_fitting(store.addr(first), stride as u16, a, b) != want {
            fails += 1;
        }
    }
    fails
}

#[inline(never)]
fn selftest() {
    let store = IMAGE.store();
    let mut x = [0i8; 512];
    let mut seed = 0x1234_5678u32;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed
    };
    let (cases, mut fails) = (400u32, 0u32);
    let extreme_fails = extremes_selftest(&mut x, &mut next);
    for case in 0..cases {
        // Every length near the kernel's limit and the block edges comes up, besides random.
        let n = match case % 8 {
            0 => 504 - (case / 8) as usize % 9,
            1 => (case / 8) as usize % 24,
            _ => (next() % (x.len() as u32 + 1)) as usize,
        };
        let off = (next() as usize) % (store.len() - n);
        for v in x.iter_mut() {
            *v = match case % 4 {
                0 => -128,
                1 => 127,
                _ => next() as i8,
            };
        }
        let xs = x.get(..n).unwrap_or(&[]);
        let want = dot::dot_reference(store.addr(off), xs);
        // Whole, and in two pieces (as the history ring hands it over).
        let split = (next() as usize) % (n + 1);
        let (a, b) = xs.split_at_checked(split).unwrap_or((xs, &[]));
        if dot::dot_progmem(store.addr(off), xs) != want {
            fails += 1;
        }
        if dot::dot2_progmem(store.addr(off), a, b) != want {
            fails += 1;
        }
        // Two rows `stride` apart (0: the same row twice), the second anywhere after.
        let stride = match case % 5 {
            0 => 0,
            1 => n,
            _ => (next() as usize & 0x1FFF).min(store.len() - n - off),
        };
        let second = dot::dot_reference(store.addr(off + stride), xs);
        if n <= dot::CHUNK
            && two_row_dot::dot2_two_rows_fitting(store.addr(off), stride as u16, a, b)
                != [want, second]
        {
            fails += 1;
        }
        // The flash store's pair and single-row calls, rows reaching past its end included
        // (those weights read as zero; inputs past the kernel's limit take the plain loop).
        let tail = store.len() - (next() as usize % 600);
        let (row_off, row_stride) = match case % 3 {
            0 => (off, stride),
            _ => (tail, next() as usize % 700),
        };
        let clipped = |at: usize| -> i32 {
            let mut acc = 0i32;
            for (j, &v) in xs.iter().enumerate() {
                acc = acc.wrapping_add(store.get(at + j) as i8 as i32 * v as i32);
            }
            acc
        };
        let want_pair = [clipped(row_off), clipped(row_off + row_stride)];
        if store.dot2_i8_two_rows(row_off, row_stride, a, b) != want_pair
            || store.dot2_i8(row_off, a, b) != want_pair[0]
        {
            fails += 1;
        }
    }
    uart::str(if fails == 0 && extreme_fails == 0 {
        "dot_selftest=PASS "
    } else {
        "dot_selftest=FAIL "
    });
    uart::field("cases", cases);
    uart::field("fails", fails);
    uart::field("extreme_fails", extreme_fails);
    uart::newline();
    requant_selftest(&mut next);
    let o = cycles::overhead();
    for n in [8usize, 48, 230, 504] {
        let xs = x.get(..n).unwrap_or(&[]);
        let t0 = cycles::now();
        core::hint::black_box(dot::dot_progmem(store.addr(0), core::hint::black_box(xs)));
        let t1 = cycles::now();
        uart::str("kernel ");
        uart::field("n", n as u32);
        uart::field("cycles", t1.wrapping_sub(t0).wrapping_sub(o));
        uart::newline();
        let t0 = cycles::now();
        core::hint::black_box(two_row_dot::dot2_two_rows_fitting(
            store.addr(0),
            n as u16,
            core::hint::black_box(xs),
            &[],
        ));
        let t1 = cycles::now();
        uart::str("two_rows ");
        uart::field("n", n as u32);
        uart::field("cycles", t1.wrapping_sub(t0).wrapping_sub(o));
        uart::newline();
    }
    // The slowest input: every partial sum of both rows overflows its 16 bits.
    let extremes = EXTREMES.store();
    overflowing_inputs(&mut x);
    for n in [48usize, 230] {
        let xs = x.get(..n).unwrap_or(&[]);
        let t0 = cycles::now();
        core::hint::black_box(two_row_dot::dot2_two_rows_fitting(
            extremes.addr(0),
            0,
            core::hint::black_box(xs),
            &[],
        ));
        let t1 = cycles::now();
        uart::str("two_rows_worst ");
        uart::field("n", n as u32);
        uart::field("cycles", t1.wrapping_sub(t0).wrapping_sub(o));
        uart::newline();
    }
}

/// The per-channel arithmetic ([`robot_avr::requant`]) against the portable code:
/// `requant_selftest=PASS|FAIL`. Random accumulators of every size, multipliers of every
/// kind (non-positive, tiny, Q31 mantissas, the largest), shifts mostly where trained layers
/// have them and sometimes anywhere, every zero point; then the corners. And the flash
/// store's word reads against `read`, at every offset near the store's end, and whole
/// channels (`WeightStore::channel_i8`) against the portable reads and arithmetic.
#[inline(never)]
fn requant_selftest(next: &mut impl FnMut() -> u32) {
    let mut fails = 0u32;
    let cases = 20_000u32;
    let check = |acc: i32, m: i32, sh: i8, zp: i8| {
        requant::requantize_i8(acc, m, sh, zp) != requant::portable(acc, m, sh, zp)
    };
    for i in 0..cases {
        let acc = (next() as i32) >> (next() % 32);
        let m = match i % 5 {
            0 => next() as i32,
            1 => (next() as i32 & i32::MAX) | 0x4000_0000,
            2 => (next() as i32) >> (next() % 31),
            3 => i32::MAX - (next() % 0x1_0000) as i32,
            _ => next() as i32 & i32::MAX,
        };
        let sh = if i % 2 == 0 {
            next() as i8
        } else {
            (next() % 24) as i8 - 16
        };
        fails += check(acc, m, sh, next() as i8) as u32;
    }
    let accs = [
        i32::MIN,
        i32::MIN + 1,
        i32::MAX,
        0,
        -1,
        1,
        65535,
        -65536,
        1 << 30,
    ];
    let ms = [
        0,
        -1,
        1,
        i32::MAX,
        1 << 30,
        i32::MAX - (1 << 15),
        1 << 15,
        (1 << 15) - 1,
    ];
    for sh in -128i8..=127 {
        for zp in [-128i8, 0, 127] {
            for &acc in &accs {
                for &m in &ms {
                    fails += check(acc, m, sh, zp) as u32;
                }
            }
        }
    }
    let store = IMAGE.store();
    // Whole channels from flash words, the store's range checks included.
    for i in 0..2_000u32 {
        let (mut bias, multiplier) = (next() as usize % store.len(), next() as usize % store.len());
        if i % 8 == 0 {
            bias = store.len() - (i as usize / 8) % 6;
        }
        // The shift is a flash byte too: of either sign.
        let at = next() as usize % (store.len() + 8);
        let dot = (next() as i32) >> (next() % 32);
        let zp = next() as i8;
        let want = requant::portable(
            dot.wrapping_add(store.read_i32(bias)),
            store.read_i32(multiplier),
            store.get(at) as i8,
            zp,
        );
        fails += (store.channel_i8(dot, bias, multiplier, at, zp) != want) as u32;
    }
    for back in 0..12usize {
        let at = store.len() + 4 - back;
        let mut w = [0u8; 4];
        store.copy_to(at, &mut w);
        fails += (store.read_i32(at) != i32::from_le_bytes(w)) as u32;
        let at = next() as usize % store.len();
        store.copy_to(at, &mut w);
        fails += (store.read_i32(at) != i32::from_le_bytes(w)) as u32;
    }
    uart::str(if fails == 0 {
        "requant_selftest=PASS "
    } else {
        "requant_selftest=FAIL "
    });
    uart::field("cases", cases);
    uart::field("fails", fails);
    uart::newline();
}

#[no_mangle]
pub extern "C" fn main() -> ! {
    stack::paint();
    uart::init();
    cycles::start();
    reg::enable_interrupts();
    selftest();
    uart::str("done\n");
    reg::halt()
}
