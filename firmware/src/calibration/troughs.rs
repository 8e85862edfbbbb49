//! The period estimate behind [`super::TurnCalibrator`]: the troughs of the distance a
//! spinning robot hears from a stationary one, and the turn they give.
//!
//! This module owns only arithmetic on a finished series (no state, no time): it cannot
//! panic (iterators and patterns, no indices or bare divisions), so the robot build links no
//! panic path.

use crate::motion::StoredRates;

/// kilo_ticks per second the rate is expressed in (the schedule's constant, see
/// [`crate::motion::turn_ticks_q8`]; using the same one makes a measured rate give back the
/// measured period whatever the clock's true rate).
pub const TICKS_PER_SECOND: u32 = 31;

/// Smallest mean absolute deviation (mm) of the smoothed distance that counts as the pivot's
/// signal: the centre circles a rear leg 17 mm away, so a spinning robot's distance swings
/// by about ±17 mm (deviation about 10 mm); noise alone (σ ≈ 3 mm, smoothed over three samples)
/// deviates by under 2 mm.
pub const MIN_DEVIATION_MM: u8 = 2;

/// Troughs of a distance series: how many, when, and how many turns lie between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Troughs {
    /// Troughs of the smoothed series (see [`rotation_period_ticks`]).
    pub count: u8,
    /// Time of the first trough, ticks × 16.
    pub first_q4: u32,
    /// Time of the last trough, ticks × 16.
    pub last_q4: u32,
    /// Whole turns between the first and the last trough: each spacing in multiples of the
    /// shortest, so a trough lost to a burst of dropped messages counts its turn.
    pub turns: u16,
    /// Whether every spacing is within a quarter period of one or two turns.
    pub regular: bool,
    /// Times of the series' first and last sample, ticks × 16.
    pub span_q4: (u32, u32),
    /// The least smoothed distance at the last trough, mm: how near the centre came.
    pub last_depth_mm: u8,
}

impl Troughs {
    /// Ticks per full turn (×16): the time from the first to the last trough over the turns
    /// between them. `None` unless they look like a turn rather than noise or a reference
    /// that moved: at least three troughs, [`regular`](Self::regular) spacings, and no
    /// stretch longer than two and a half turns without a trough at either end (one lost
    /// there, as [`turns`](Self::turns) allows one between two).
    pub fn period_ticks_q4(&self) -> Option<u32> {
        if self.count < 3 || !self.regular || self.turns == 0 {
            return None;
        }
        let p = (self.last_q4 - self.first_q4).checked_div(self.turns as u32)?;
        let (start, end) = self.span_q4;
        let quiet = (self.first_q4 - start).max(end - self.last_q4);
        (p > 0 && 2 * quiet <= 5 * p).then_some(p)
    }

    /// The turn rate, °/s, if it is one a Kilobot can have
    /// ([`StoredRates::TURN_RANGE`]).
    pub fn rate_deg_s(&self) -> Option<u8> {
        self.rate_q4().map(|q| ((q + 8) / 16) as u8)
    }

    /// The turn rate in 1/16 °/s, if [`rate_deg_s`](Self::rate_deg_s) is one a Kilobot can
    /// have ([`StoredRates::TURN_RANGE`]).
    pub fn rate_q4(&self) -> Option<u32> {
        let p = self.period_ticks_q4()?;
        let rate = (360 * TICKS_PER_SECOND * 256 + p / 2).checked_div(p)?;
        let r = StoredRates::TURN_RANGE;
        let whole = (rate + 8) / 16;
        (whole >= *r.start() as u32 && whole <= *r.end() as u32).then_some(rate)
    }
}

/// Ticks per full turn (×16) in a series of distance samples taken while spinning: the
/// spacing of the troughs of its three-sample running mean, a trough being a dip below
/// `mean − dev/2` between two swings above `mean + dev/2` (`dev`: the mean absolute
/// deviation), timed at the midpoint of its mean crossings. `None` without a turn in the series (see
/// [`Troughs::period_ticks_q4`]) or with a deviation under [`MIN_DEVIATION_MM`].
pub fn rotation_period_ticks(at: &[u16], distance: &[u8]) -> Option<u32> {
    troughs_of(at, distance).period_ticks_q4()
}

/// The [`Troughs`] of a series (see [`rotation_period_ticks`]): three passes over the trough
/// times, for the shortest spacing, the turns counted against it, and each spacing checked
/// against the mean period.
pub fn troughs_of(at: &[u16], distance: &[u8]) -> Troughs {
    let n = at.len().min(distance.len());
    let (at, distance) = (at.get(..n).unwrap_or(&[]), distance.get(..n).unwrap_or(&[]));
    let (Some(&start), Some(&end)) = (at.first(), at.last()) else {
        return Troughs::default();
    };
    let mut times = [0u32; MAX_TROUGHS];
    let Some((count, depth)) = trough_times(at, distance, &mut times) else {
        return Troughs::default();
    };
    let times = times.get(..count).unwrap_or(&[]);
    let gaps = || {
        times.windows(2).map(|w| match *w {
            [a, b] => b.wrapping_sub(a),
            _ => 0,
        })
    };
    let (Some(&first), Some(&last)) = (times.first(), times.last()) else {
        return Troughs::default();
    };
    let mut troughs = Troughs {
        count: count as u8,
        first_q4: first,
        last_q4: last,
        span_q4: (start as u32 * 16, end as u32 * 16),
        regular: true,
        last_depth_mm: (depth / 3).clamp(0, 255) as u8,
        ..Troughs::default()
    };
    let shortest = gaps().min().unwrap_or(0);
    if shortest == 0 {
        return Troughs {
            regular: false,
            ..troughs
        };
    }
    // Turns between successive troughs, counted against the shortest spacing...
    for gap in gaps() {
        let k = (gap + shortest / 2)
            .checked_div(shortest)
            .unwrap_or(1)
            .max(1);
        troughs.turns = troughs.turns.saturating_add(k as u16);
    }
    // ...then each spacing checked against the mean period those turns give.
    let period = (last - first)
        .checked_div(troughs.turns as u32)
        .unwrap_or(0);
    for gap in gaps() {
        let k = (gap + period / 2).checked_div(period).unwrap_or(0).max(1);
        troughs.regular &= k <= 2 && 8 * gap.abs_diff(k * period) <= period;
    }
    troughs
}

/// Troughs [`troughs_of`] looks at: more than a spin ever needs (it stops at four).
const MAX_TROUGHS: usize = 16;

/// Writes each trough's time (ticks × 16) into `times` (the first [`MAX_TROUGHS`]) and
/// returns how many, with the last one's depth (the smoothed series' least value since the
/// previous trough, mm × 3); `None` when the series has no signal.
///
/// A trough is timed as the midpoint of the smoothed series' crossings of its mean on the
/// way down and on the way up, between a swing above `mean + dev/2` and the next. The near
/// side of the circle, not the far one: the far side may leave the IR range, the near side
/// stays in it. Unlike a single threshold crossing, the midpoint does not move when the mean
/// distance drifts (as it does when the pivot leg slips), so it keeps the turn's phase.
#[inline(never)]
fn trough_times(
    at: &[u16],
    distance: &[u8],
    times: &mut [u32; MAX_TROUGHS],
) -> Option<(usize, i32)> {
    // Three-sample sums (the running mean ×3), centred on samples 1..n-1, with their times
    // (ticks × 16). Iterators and patterns rather than indices: nothing here can panic.
    let smoothed = || {
        distance
            .windows(3)
            .map(|w| match *w {
                [a, b, c] => a as i32 + b as i32 + c as i32,
                _ => 0,
            })
            .zip(at.iter().skip(1).map(|&t| t as i32 * 16))
    };
    let (count, total) = smoothed().fold((0i32, 0i32), |(n, sum), (s, _)| (n + 1, sum + s));
    let mean = total.checked_div(count)?;
    let spread: i32 = smoothed().map(|(s, _)| (s - mean).abs()).sum();
    let dev = spread.checked_div(count).unwrap_or(0);
    if dev < 3 * MIN_DEVIATION_MM as i32 {
        return None;
    }
    let (low, high) = (mean - dev / 2, mean + dev / 2);
    let (mut found, mut last_depth) = (0usize, 0i32);
    let mut armed = false;
    let mut below = false;
    let mut down = None::<u32>;
    let mut up = None::<u32>;
    let mut deepest = i32::MAX;
    let mut previous = None::<(i32, i32)>;
    for (s, t1) in smoothed() {
        let Some((before, t0)) = previous.replace((s, t1)) else {
            continue;
        };
        deepest = deepest.min(s);
        // Where the series crosses the mean between the two samples.
        let crossing = || {
            let t = t0
                + ((t1 - t0) * (mean - before))
                    .checked_div(s - before)
                    .unwrap_or(0);
            // max/min, not `clamp`: `clamp` asserts its bounds (a panic path on the robot).
            t.max(t0).min(t1) as u32
        };
        if !below && armed && before > mean && s <= mean && down.is_none() {
            down = Some(crossing());
        }
        if below && before <= mean && s > mean {
            up = Some(crossing());
        }
        if s <= low && armed && down.is_some() {
            below = true;
        }
        if s >= high {
            if let (true, Some(d), Some(u)) = (below, down, up) {
                if let Some(slot) = times.get_mut(found) {
                    *slot = (d + u) / 2;
                    found += 1;
                    last_depth = deepest;
                }
            }
            deepest = i32::MAX;
            armed = true;
            below = false;
            down = None;
            up = None;
        }
    }
    Some((found, last_depth))
}
