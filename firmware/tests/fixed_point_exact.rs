//! The AVR-friendly fixed-point code (16-bit requantization operands, the histogram's skipped
//! out-of-reach bins and 16-bit table interpolation) against the straightforward 32-bit
//! formulas it replaced: bit for bit, so trained policies see the same numbers.
use firmware::inference::requantize;
/// `requantize` as first written (32-bit operands).
fn old_requantize(acc: i32, multiplier: i32, shift: i8) -> i32 {
    if multiplier <= 0 {
        return 0;
    }
    let m16 = ((multiplier as u32 + (1 << 15)) >> 16) as i32;
    let right = 15 - shift as i32;
    let hi = acc >> 16;
    let lo = (acc & 0xFFFF) as u32;
    let hi_part = hi * m16;
    let lo_part = lo * m16 as u32;
    if right >= 16 {
        let Some(extra) = u32::try_from(right - 16).ok().filter(|&e| e < 31) else {
            return 0;
        };
        let whole = hi_part + (lo_part >> 16) as i32;
        if extra == 0 {
            return whole + ((lo_part >> 15) & 1) as i32;
        }
        (whole + (1 << (extra - 1))) >> extra
    } else {
        let right = right.max(0) as u32;
        let up = 16 - right;
        let limit = 1i32 << (31 - up);
        if hi_part >= limit || hi_part < -limit {
            return if hi_part > 0 { i32::MAX } else { i32::MIN };
        }
        let low = if right > 0 {
            (lo_part + (1 << (right - 1))) >> right
        } else {
            lo_part
        };
        (hi_part << up).saturating_add(low as i32)
    }
}
#[test]
fn requantize_bit_exact() {
    let mut s = 0x1234_5678_9abc_def0u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    for i in 0..3_000_000u32 {
        let r = next();
        let acc = match i % 4 {
            0 => r as i32,
            1 => (r as i32) >> 8,
            2 => (r as i32) >> 16,
            _ => (r as i32) >> 24,
        };
        let m = (next() as i32).wrapping_abs() | if i % 3 == 0 { 0x4000_0000 } else { 0 };
        let m = if i % 97 == 0 { -(m.wrapping_abs()) } else { m };
        let sh = (next() % 256) as u8 as i8;
        assert_eq!(
            requantize(acc, m, sh),
            old_requantize(acc, m, sh),
            "{acc} {m} {sh}"
        );
    }
    for sh in -128i8..=127 {
        for &acc in &[i32::MIN, i32::MAX, 0, -1, 1, 65535, -65536] {
            for &m in &[1, i32::MAX, 1 << 30, i32::MAX - (1 << 15)] {
                assert_eq!(
                    requantize(acc, m, sh),
                    old_requantize(acc, m, sh),
                    "{acc} {m} {sh}"
                );
            }
        }
    }
}
use firmware::histogram::HistogramSpec;
use policy_format::{ObservationSpec, TaskKind};
const G: [u16; 37] = [
    65535, 65025, 63519, 61085, 57834, 53908, 49468, 44691, 39749, 34805, 30004, 25464, 21276,
    17501, 14173, 11300, 8869, 6854, 5214, 3905, 2879, 2090, 1494, 1051, 728, 496, 333, 220, 143,
    92, 58, 36, 22, 13, 8, 5, 3,
];
fn old_g(t: u32) -> u32 {
    if t >= 36 * 32 {
        return 0;
    }
    let i = (t / 32) as usize;
    let f = t % 32;
    let (a, b) = (G[i] as u32, G[i + 1] as u32);
    a - ((a - b) * f + 16) / 32
}
/// `HistogramSpec::fill` as first written: every bin, 32-bit arithmetic.
fn old_fill(obs: &ObservationSpec, ds: &[u16], out: &mut [i8]) {
    let bins = obs.bins.clamp(1, 24);
    let sigma = obs.sigma_q8 as u32;
    let spacing = (obs.comm_radius_q8 as u32 * 256)
        .checked_div(bins as u32 - 1)
        .unwrap_or(0);
    let inv = (65536 + sigma / 2)
        .checked_div(sigma)
        .unwrap_or(u32::MAX >> 16);
    let k = (bins as usize).min(out.len());
    let mut acc = [0u16; 24];
    let mut total = 0u32;
    for &d in ds {
        if d > obs.comm_radius_q8 {
            continue;
        }
        let d16 = (d as u32) << 8;
        let mut c = 0u32;
        for slot in acc.iter_mut().take(k) {
            let dq = (d16.abs_diff(c) + 128) >> 8;
            let t = (dq * inv) >> 8;
            let psi = (old_g(t) + 16) >> 5;
            *slot = slot.saturating_add(psi as u16);
            total = total.saturating_add(psi);
            c += spacing;
        }
    }
    let out = &mut out[..k];
    let Some(recip) = (127u32 << 24).checked_div(total) else {
        out.fill(0);
        return;
    };
    for (o, &a) in out.iter_mut().zip(acc.iter()) {
        *o = ((a as u32 * recip + (1 << 23)) >> 24).min(127) as i8;
    }
}
#[test]
fn histogram_bit_exact() {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    for i in 0..200_000u32 {
        let mut obs = ObservationSpec::paper(TaskKind::Graph);
        if i % 2 == 1 {
            obs.bins = (next() % 30) as u8 + 1;
            obs.sigma_q8 = (next() % 400) as u16 + 1;
            obs.comm_radius_q8 = (next() % 3000) as u16 + 1;
        }
        if i % 1000 == 7 {
            obs.sigma_q8 = 1;
        }
        let n = (next() % 10) as usize;
        let ds: Vec<u16> = (0..n)
            .map(|_| (next() % (obs.comm_radius_q8 as u64 * 3 / 2 + 2)) as u16)
            .collect();
        let mut a = vec![0i8; 24];
        let mut b = vec![0i8; 24];
        let len = if i % 5 == 0 {
            (next() % 24) as usize
        } else {
            24
        };
        HistogramSpec::new(&obs).fill(ds.iter().copied(), &mut a[..len]);
        old_fill(&obs, &ds, &mut b[..len]);
        assert_eq!(a, b, "{obs:?} {ds:?}");
    }
}
/// Every σ whose `256 / σ` (Q8) is a power of two, where the histogram shifts instead of
/// multiplying (both directions), and its neighbours, against the 32-bit reference.
#[test]
fn histogram_power_of_two_inverse_bit_exact() {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    for k in 0..=16u32 {
        let centre = (65536u32 >> k).max(1);
        for sigma in centre.saturating_sub(2).max(1)..=(centre + 2).min(65535) {
            for _ in 0..200 {
                let mut obs = ObservationSpec::paper(TaskKind::Graph);
                obs.sigma_q8 = sigma as u16;
                obs.bins = (next() % 24) as u8 + 1;
                obs.comm_radius_q8 = (next() % 3000) as u16 + 1;
                let n = (next() % 8) as usize;
                let ds: Vec<u16> = (0..n)
                    .map(|_| (next() % (obs.comm_radius_q8 as u64 + 2)) as u16)
                    .collect();
                let (mut a, mut b) = (vec![0i8; 24], vec![0i8; 24]);
                HistogramSpec::new(&obs).fill(ds.iter().copied(), &mut a);
                old_fill(&obs, &ds, &mut b);
                assert_eq!(a, b, "{obs:?} {ds:?}");
            }
        }
    }
}
