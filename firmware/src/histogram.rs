//! The paper's distance histogram, in integers.
//!
//! `u_k = Σ_m 1[0,d](d_m) ψ_k(d_m) / Σ_k' Σ_m 1[0,d](d_m) ψ_k'(d_m)` with
//! `ψ_k(x) = exp(-(x - μ_k)² / 2σ²)` and `μ_0..μ_{K-1}` equally spaced over `[0, d]`.
//! Distances come in Q8.8 world units; bins go out Q7 (`127` = 1.0). All zeros when nobody
//! is in range.
//!
//! One lookup table holds `exp(-t²/2)` for `t = |x - μ| / σ` in steps of 1/8 up to 4.5
//! (beyond it the kernel is below 4e-5, under half a Q7 step even summed over every bin),
//! linearly interpolated. Against an f64 reference each bin is within 1.5/127 (see tests).

use policy_format::ObservationSpec;

/// Most bins this build supports.
pub const MAX_BINS: usize = 24;

/// `round(65535 * exp(-(i/8)² / 2))`, i = 0..=36.
const GAUSSIAN_Q16: [u16; 37] = [
    65535, 65025, 63519, 61085, 57834, 53908, 49468, 44691, 39749, 34805, 30004, 25464, 21276,
    17501, 14173, 11300, 8869, 6854, 5214, 3905, 2879, 2090, 1494, 1051, 728, 496, 333, 220, 143,
    92, 58, 36, 22, 13, 8, 5, 3,
];
/// Q8 steps of `t` per table entry (1/8).
const T_STEP_Q8: u32 = 32;
/// First `t` (Q8) past the table: the kernel counts as zero from here.
const T_END_Q8: u32 = (GAUSSIAN_Q16.len() as u32 - 1) * T_STEP_Q8;

/// `exp(-t²/2)` in Q16 for `t` in Q8, by the table.
pub fn gaussian_q16(t_q8: u32) -> u32 {
    if t_q8 >= T_END_Q8 {
        return 0;
    }
    gaussian16(t_q8 as u16) as u32
}

/// [`gaussian_q16`] in 16-bit arithmetic, bit for bit: `t_q8 < T_END_Q8` (1152) and table
/// steps below 2^13, so `(a - b) * frac` is split into `((a - b) >> 5) * frac` (< 2^13) and
/// the rounded `((a - b) & 31) * frac / 32`, which add up to the same rounded quotient.
fn gaussian16(t_q8: u16) -> u16 {
    let i = (t_q8 >> 5) as usize;
    let frac = t_q8 & 31;
    let (Some(&a), Some(&b)) = (GAUSSIAN_Q16.get(i), GAUSSIAN_Q16.get(i + 1)) else {
        return 0;
    };
    let step = a - b;
    a - ((step >> 5) * frac + (((step & 31) * frac + 16) >> 5))
}

/// The histogram's parameters, precomputed from an observation spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HistogramSpec {
    bins: u8,
    radius_q8: u16,
    /// `256 / σ` in Q8 (σ in world units), so `t_q8 = Δ_q8 * inv_sigma_q8 >> 8`.
    inv_sigma_q8: u32,
    /// Centre spacing `d / (K - 1)` in Q16 world units.
    spacing_q16: u32,
    /// The smallest `Δ_q8` whose `t_q8` is past the table (4.5σ), saturated to u16: bins
    /// this far from a distance get exactly zero and are skipped.
    reach_q8: u16,
    /// `1 + log2(inv_sigma_q8)` when `inv_sigma_q8` is a power of two (the paper's σ = 1/4
    /// gives 1024: 11), so `t_q8` is a shift; 0 otherwise (so that a controller's all-zero
    /// initial value stays all zeros, in `.bss`).
    pow2: u8,
}

impl HistogramSpec {
    /// A one-bin histogram of zero radius (everything out of range), for const initialization.
    pub const EMPTY: HistogramSpec = HistogramSpec {
        bins: 1,
        radius_q8: 0,
        inv_sigma_q8: 0,
        spacing_q16: 0,
        reach_q8: 0,
        pow2: 0,
    };

    /// All zeros (no bins): what a controller holds before its first image.
    pub(crate) const ZERO: HistogramSpec = HistogramSpec {
        bins: 0,
        radius_q8: 0,
        inv_sigma_q8: 0,
        spacing_q16: 0,
        reach_q8: 0,
        pow2: 0,
    };

    /// Parameters for `obs` (bins are clamped to [`MAX_BINS`]).
    pub fn new(obs: &ObservationSpec) -> Self {
        let bins = obs.bins.clamp(1, MAX_BINS as u8);
        let sigma = obs.sigma_q8 as u32;
        // checked_div: a zero divisor gives a defined value instead of a panic path.
        let spacing_q16 = (obs.comm_radius_q8 as u32 * 256)
            .checked_div(bins as u32 - 1)
            .unwrap_or(0);
        let inv_sigma_q8 = (65536 + sigma / 2)
            .checked_div(sigma)
            .unwrap_or(u32::MAX >> 16);
        // ceil(T_END * 256 / inv): the first Δ with (Δ * inv) >> 8 >= T_END.
        let reach = (T_END_Q8 * 256 + inv_sigma_q8 - 1)
            .checked_div(inv_sigma_q8)
            .unwrap_or(0);
        HistogramSpec {
            bins,
            radius_q8: obs.comm_radius_q8,
            inv_sigma_q8,
            spacing_q16,
            reach_q8: reach.min(u16::MAX as u32) as u16,
            pow2: if inv_sigma_q8.is_power_of_two() {
                inv_sigma_q8.trailing_zeros() as u8 + 1
            } else {
                0
            },
        }
    }

    /// Bins K.
    pub fn bins(&self) -> usize {
        self.bins as usize
    }

    /// Communication radius d in Q8 world units.
    pub fn radius_q8(&self) -> u16 {
        self.radius_q8
    }

    /// Fills `out[..K]` with the Q7 histogram of `distances_q8` (Q8 world units). Distances
    /// beyond the radius are ignored; with none in range the bins are all zero.
    ///
    /// Per distance, only the bins within 4.5σ get the kernel computed (the others get exactly
    /// zero from the table, so they are skipped after one compare).
    /// Ranges: `Δ_q8 <= 65535` (distance and centres are at most the radius), `t_q8 < 1152`
    /// in reach, kernel values are Q11 (`<= 2048`) in u16 bins.
    #[inline(never)]
    pub fn fill(&self, distances_q8: impl IntoIterator<Item = u16>, out: &mut [i8]) {
        let k = self.bins().min(out.len()).min(MAX_BINS);
        // u16 bins of Q11 kernel mass: 48 bytes of stack (AVR reaches frame slots past 63
        // bytes only expensively), and room for 32 neighbours on one bin centre.
        let mut acc = [0u16; MAX_BINS];
        let mut total: u32 = 0;
        for d in distances_q8 {
            if d <= self.radius_q8 {
                // Saturating adds of non-negative terms agree in any grouping.
                total = total.saturating_add(self.add_kernel(d, &mut acc[..k]) as u32);
            }
        }
        let out = out.get_mut(..k).unwrap_or(&mut []);
        // One division, then a multiply per bin: acc <= total keeps acc * recip < 2^32.
        let Some(recip) = (127u32 << 24).checked_div(total) else {
            out.fill(0);
            return;
        };
        for (o, &a) in out.iter_mut().zip(acc.iter()) {
            let v = (a as u32 * recip + (1 << 23)) >> 24;
            *o = v.min(127) as i8;
        }
    }
}

impl HistogramSpec {
    /// Adds one distance's kernel to the bins `acc` and returns its mass (at most
    /// 24 bins of 2048: a u16). Out of line, so the loop has the AVR's registers to itself.
    #[inline(never)]
    fn add_kernel(&self, d: u16, acc: &mut [u16]) -> u16 {
        let d_q16 = (d as u32) << 8;
        let mut centre_q16: u32 = 0;
        let mut mass = 0u16;
        for slot in acc.iter_mut() {
            let delta_q8 = ((d_q16.abs_diff(centre_q16) + 128) >> 8) as u16;
            centre_q16 += self.spacing_q16;
            if delta_q8 >= self.reach_q8 {
                continue;
            }
            // In reach, t_q8 < T_END_Q8: a power-of-two inverse shifts in 16 bits exactly
            // (a 32-bit product is a libgcc call of about 70 cycles on the AVR).
            // `pow2 - 1` is log2 of the inverse: shifted up by its excess over 8, or down.
            let t_q8 = match self.pow2 {
                0 => (delta_q8 as u32 * self.inv_sigma_q8) >> 8,
                p @ 9.. => (delta_q8 << (p - 9) as u32) as u32,
                p => (delta_q8 >> (9 - p) as u32) as u32,
            };
            let g = if t_q8 >= T_END_Q8 {
                0
            } else {
                gaussian16(t_q8 as u16)
            };
            // (g + 16) >> 5 without overflowing u16 at g = 65535.
            let psi = (g >> 5) + ((g & 31) >= 16) as u16;
            *slot = slot.saturating_add(psi);
            mass += psi;
        }
        mass
    }
}

/// Converts a physical distance (mm, centre to centre) into Q8 world units for `obs`
/// (`comm_radius_mm` maps onto `comm_radius_q8`), saturating.
pub fn mm_to_q8(distance_mm: u16, obs: &ObservationSpec) -> u16 {
    let mm = obs.comm_radius_mm as u32;
    let q = (distance_mm as u32 * obs.comm_radius_q8 as u32 + mm / 2)
        .checked_div(mm)
        .unwrap_or(u32::MAX);
    q.min(u16::MAX as u32) as u16
}

/// Converts a world distance (units) into Q8.8, saturating (host side: the paper world).
pub fn units_to_q8(distance: f32) -> u16 {
    let q = distance * 256.0 + 0.5;
    if q >= u16::MAX as f32 {
        u16::MAX
    } else if q > 0.0 {
        q as u16
    } else {
        0
    }
}
