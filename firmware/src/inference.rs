//! int8 inference over a policy image: dense layers with int32 accumulation, integer
//! requantization, ELU by the image's lookup table, and the output clamped into the action
//! bounds. No floats, no allocation; activations live in a caller-provided [`Scratch`].

use policy_format::{Activation, ImageStore, LayerRef, PolicyView};

/// Image storage that can also run the inner product of the network.
///
/// The robot binary implements this over program memory with a hand-scheduled loop; the
/// default here is the portable reference every implementation must match bit for bit.
pub trait WeightStore: ImageStore {
    /// `Σ_j w[offset + j] * x[j]` with the weights read as int8 from the store.
    /// Callers keep `x.len() <= 1024`, so a 24-bit accumulator cannot overflow.
    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        let mut acc = 0i32;
        let mut chunk = [0u8; 16];
        for (i, xs) in x.chunks(chunk.len()).enumerate() {
            let w = &mut chunk[..xs.len()];
            self.read(offset + i * 16, w);
            for (&wj, &xj) in w.iter().zip(xs) {
                acc += (wj as i8 as i32) * (xj as i32);
            }
        }
        acc
    }
}

impl WeightStore for &[u8] {
    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        let w = self.get(offset..offset + x.len()).unwrap_or(&[]);
        w.iter()
            .zip(x)
            .map(|(&wj, &xj)| (wj as i8 as i32) * (xj as i32))
            .sum()
    }
}

impl<S: WeightStore + ?Sized> WeightStore for &S {
    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        (**self).dot_i8(offset, x)
    }
}

/// An action in the frame encoding: `r` in `0..=127` (`127 = r_max`), `phi` in `-127..=127`
/// (`127 = phi_max`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ActionQ {
    /// Forward step.
    pub r: i8,
    /// Turn, positive counter-clockwise.
    pub phi: i8,
}

impl ActionQ {
    /// Encodes a real action (host side), clamped to the bounds.
    pub fn from_real(a_r: f32, a_phi: f32, bounds: &policy_format::ActionSpec) -> Self {
        let (r_max, phi_max) = (bounds.r_max(), bounds.phi_max());
        let round = |v: f32| if v >= 0.0 { v + 0.5 } else { v - 0.5 } as i32;
        ActionQ {
            r: round(a_r / r_max * 127.0).clamp(0, 127) as i8,
            phi: round(a_phi / phi_max * 127.0).clamp(-127, 127) as i8,
        }
    }

    /// The real action `[a_r, a_phi]` this encodes (host side).
    pub fn to_real(self, bounds: &policy_format::ActionSpec) -> [f32; 2] {
        let (r_max, phi_max) = (bounds.r_max(), bounds.phi_max());
        [
            self.r as f32 * r_max / 127.0,
            self.phi as f32 * phi_max / 127.0,
        ]
    }
}

/// `acc * multiplier * 2^(shift - 31)`, rounded, saturated to i32.
///
/// The multiplier is stored Q31 (TFLM style); this uses its 16 most significant bits (rounded),
/// so the whole computation is two 16×16→32 multiplies instead of a 64-bit product, which on
/// the AVR is a 268-byte libgcc routine and a few hundred cycles per channel. The relative
/// error of 2^-15 is far below an int8 step. Host and robot run this same function.
pub fn requantize(acc: i32, multiplier: i32, shift: i8) -> i32 {
    if multiplier <= 0 {
        return 0;
    }
    // Q15 mantissa in [2^14, 2^15]: fits u16, and hi * m16 fits i32.
    let m16 = ((multiplier as u32 + (1 << 15)) >> 16) as i32;
    let right = 15 - shift as i32; // y = acc * m16 / 2^right
    let hi = acc >> 16; // in [-2^15, 2^15)
    let lo = (acc & 0xFFFF) as u32;
    let hi_part = hi * m16; // |.| <= 2^30
    let lo_part = lo * m16 as u32; // < 2^31
    if right >= 16 {
        // acc * m16 / 2^16 = hi_part + lo_part / 2^16; then the rest of the shift, rounded.
        let Some(extra) = u32::try_from(right - 16).ok().filter(|&e| e < 31) else {
            return 0;
        };
        let whole = hi_part + (lo_part >> 16) as i32;
        if extra == 0 {
            return whole + ((lo_part >> 15) & 1) as i32;
        }
        (whole + (1 << (extra - 1))) >> extra
    } else {
        // Large multipliers (the action layer): only small accumulators stay in range.
        let right = right.max(0) as u32;
        let up = 16 - right; // 1..=16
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

/// Ping-pong activation buffers for layers up to `W` wide.
#[derive(Debug, Clone)]
pub struct Scratch<const W: usize> {
    a: [i8; W],
    b: [i8; W],
}

impl<const W: usize> Scratch<W> {
    /// Zeroed buffers.
    pub const fn new() -> Self {
        Scratch {
            a: [0; W],
            b: [0; W],
        }
    }
}

impl<const W: usize> Default for Scratch<W> {
    fn default() -> Self {
        Self::new()
    }
}

/// One output channel: inner product, bias, requantization, activation.
fn channel<S: WeightStore>(
    view: &PolicyView<S>,
    layer: &LayerRef<'_>,
    o: usize,
    input: (&[i8], &[i8]),
) -> i32 {
    let store = view.store();
    let row = layer.row(o);
    let mut acc = store.dot_i8(row, input.0);
    if !input.1.is_empty() {
        acc = acc.wrapping_add(store.dot_i8(row + input.0.len(), input.1));
    }
    acc = acc.wrapping_add(view.bias(layer, o));
    let scaled = requantize(acc, view.multiplier(layer, o), view.shift(layer, o));
    scaled.saturating_add(layer.desc.acc_zp as i32)
}

/// Runs the network on `input` (the history, oldest first, as two slices that concatenate) and
/// returns the action clamped to its bounds.
///
/// The view must have passed `check_capacity` with `width <= W`; if it did not, missing
/// activations read as zero rather than panicking.
pub fn forward<S: WeightStore, const W: usize>(
    view: &PolicyView<S>,
    input: (&[i8], &[i8]),
    scratch: &mut Scratch<W>,
) -> ActionQ {
    let Scratch { a, b } = scratch;
    let (mut src, mut dst): (&mut [i8; W], &mut [i8; W]) = (a, b);
    let mut out = [0i32; 2];
    let last = view.layer_count().saturating_sub(1);
    for layer in view.layers() {
        let outputs = layer.desc.outputs as usize;
        let inputs = layer.desc.inputs as usize;
        let x: (&[i8], &[i8]) = if layer.index == 0 {
            input
        } else {
            (src.get(..inputs).unwrap_or(&[]), &[])
        };
        if layer.index == last {
            for (o, slot) in out.iter_mut().enumerate().take(outputs) {
                *slot = channel(view, &layer, o, x);
            }
            break;
        }
        for (o, slot) in dst.iter_mut().enumerate().take(outputs) {
            let q = channel(view, &layer, o, x).clamp(-128, 127) as i8;
            *slot = match layer.desc.activation {
                Activation::Linear => q,
                Activation::Elu => view.lut(&layer, q),
            };
        }
        core::mem::swap(&mut src, &mut dst);
    }
    ActionQ {
        r: out[0].clamp(0, 127) as i8,
        phi: out[1].clamp(-127, 127) as i8,
    }
}
