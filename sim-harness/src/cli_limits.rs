//! The ranges of the command line's numbers and their parsers: every value is checked for
//! meaning before any work starts, and a refusal names the flag (clap adds it), the value
//! and the allowed range. The bounds are the sizes with a use; past them a run would take
//! hours or memory for nothing (or, for noise, leave no signal to measure).

/// Robots in a `run`, `check` or `render` episode.
pub(crate) const MAX_AGENTS: u16 = 10_000;
/// Episodes of a `run` or `check`.
pub(crate) const MAX_EPISODES: u32 = 100_000;
/// Control steps per episode (`--episode-steps`, `render --steps`).
pub(crate) const MAX_STEPS: u32 = 100_000;
/// Robot control steps of a whole `run` (agents × episodes × steps): some hours of work.
pub(crate) const MAX_ROBOT_STEPS: u64 = 1_000_000_000;
/// Arena side in mm: a few bodies (33 mm) to 100 m.
pub(crate) const ARENA_MM: (f64, f64) = (50.0, 100_000.0);
/// Distance-estimate noise σ in mm: at most the IR range (70 mm), beyond which a distance
/// says nothing.
pub(crate) const DISTANCE_NOISE_MM: (f64, f64) = (0.0, 70.0);
/// Neurons per hidden layer of `random-image` (the paper's widest is 1024) and layers.
pub(crate) const MAX_HIDDEN: usize = 1024;
/// Hidden layers of `random-image`.
pub(crate) const MAX_HIDDEN_LAYERS: usize = 8;
/// `bench`: simulated seconds per row (an hour).
pub(crate) const BENCH_SECONDS: (f64, f64) = (0.1, 3600.0);
/// `bench`: robots per 350 mm square (a hexagonal packing of 33 mm bodies holds about 110).
pub(crate) const BENCH_DENSITY: (f64, f64) = (0.01, 100.0);
/// `bench`: hexagonal block spacing, mm (no closer than a body's diameter).
pub(crate) const BENCH_HEX_SPACING_MM: (f64, f64) = (33.0, 1000.0);
/// A robot's actual turn rate, °/s (`--turn-rate`): a crawl to a full turn per second.
pub(crate) const TURN_RATE_DEG_S: (f64, f64) = (1.0, 360.0);
/// A robot's actual forward speed, mm/s (`--forward-rate`).
pub(crate) const FORWARD_RATE_MM_S: (f64, f64) = (0.5, 100.0);

/// A number in `[lo, hi]` (finite).
pub(crate) fn in_range(s: &str, (lo, hi): (f64, f64)) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (lo..=hi).contains(&v) => Ok(v),
        Ok(_) => Err(format!("`{s}` is outside {lo}..={hi}")),
        Err(_) => Err(format!("`{s}` is not a number (allowed {lo}..={hi})")),
    }
}

/// A probability, `[0, 1]`.
pub(crate) fn probability(s: &str) -> Result<f64, String> {
    in_range(s, (0.0, 1.0))
}

/// A finite number at least 0.
pub(crate) fn non_negative(s: &str) -> Result<f64, String> {
    in_range(s, (0.0, f64::MAX))
        .map_err(|_| format!("`{s}` is not a non-negative finite number (allowed 0..)"))
}

/// `--arena-mm`.
pub(crate) fn arena_mm(s: &str) -> Result<f64, String> {
    in_range(s, ARENA_MM)
}

/// `--distance-noise`.
pub(crate) fn distance_noise_mm(s: &str) -> Result<f64, String> {
    in_range(s, DISTANCE_NOISE_MM)
}

/// One `random-image --hidden` width.
pub(crate) fn hidden_width(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=MAX_HIDDEN).contains(&n) => Ok(n),
        _ => Err(format!("`{s}` is not a layer width in 1..={MAX_HIDDEN}")),
    }
}

/// `bench --seconds`.
pub(crate) fn bench_seconds(s: &str) -> Result<f64, String> {
    in_range(s, BENCH_SECONDS)
}

/// `bench --density`.
pub(crate) fn bench_density(s: &str) -> Result<f64, String> {
    in_range(s, BENCH_DENSITY)
}

/// `bench --hex-spacing-mm`.
pub(crate) fn bench_hex_spacing_mm(s: &str) -> Result<f64, String> {
    in_range(s, BENCH_HEX_SPACING_MM)
}

/// `V` or `LO..HI` with `LO <= HI`, both in `limits`.
pub(crate) fn rate_range(s: &str, limits: (f64, f64)) -> Result<(f64, f64), String> {
    let (lo, hi) = s.split_once("..").unwrap_or((s, s));
    let (lo, hi) = (in_range(lo, limits)?, in_range(hi, limits)?);
    if lo > hi {
        return Err(format!("`{s}` is not a range LO..HI with LO <= HI"));
    }
    Ok((lo, hi))
}

/// `--turn-rate`.
pub(crate) fn turn_rate_deg_s(s: &str) -> Result<(f64, f64), String> {
    rate_range(s, TURN_RATE_DEG_S)
}

/// `--forward-rate`.
pub(crate) fn forward_rate_mm_s(s: &str) -> Result<(f64, f64), String> {
    rate_range(s, FORWARD_RATE_MM_S)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_take_their_ends_and_refuse_past_them_with_the_range() {
        assert_eq!(arena_mm("50"), Ok(50.0));
        assert_eq!(arena_mm("100000"), Ok(100_000.0));
        for bad in ["0", "49.9", "1e300", "inf", "NaN", "-5"] {
            let e = arena_mm(bad).unwrap_err();
            assert!(e.contains("50..=100000"), "{bad}: {e}");
        }
        assert!(arena_mm("wide").unwrap_err().contains("not a number"));
        assert_eq!(distance_noise_mm("0"), Ok(0.0));
        assert!(distance_noise_mm("70.5").is_err());
        assert_eq!(probability("1"), Ok(1.0));
        assert!(probability("1.01").unwrap_err().contains("0..=1"));
        assert!(non_negative("-0.1").is_err());
        assert!(non_negative("inf").is_err());
        assert_eq!(hidden_width("1024"), Ok(1024));
        assert!(hidden_width("0").is_err());
        assert!(hidden_width("100000").unwrap_err().contains("1..=1024"));
        assert!(bench_seconds("0").is_err());
        assert!(bench_density("1e-9").is_err());
        assert!(bench_hex_spacing_mm("10")
            .unwrap_err()
            .contains("33..=1000"));
    }

    #[test]
    fn rates_take_a_value_or_an_ordered_range_within_their_limits() {
        assert_eq!(turn_rate_deg_s("13..45"), Ok((13.0, 45.0)));
        assert_eq!(turn_rate_deg_s("25"), Ok((25.0, 25.0)));
        assert_eq!(forward_rate_mm_s("5..12"), Ok((5.0, 12.0)));
        assert!(turn_rate_deg_s("45..13").unwrap_err().contains("LO <= HI"));
        assert!(turn_rate_deg_s("0").unwrap_err().contains("1..=360"));
        assert!(turn_rate_deg_s("13..1e9").unwrap_err().contains("1..=360"));
        assert!(forward_rate_mm_s("NaN").is_err());
        assert!(forward_rate_mm_s("fast")
            .unwrap_err()
            .contains("not a number"));
    }
}
