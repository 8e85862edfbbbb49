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

    /// One weight row over an input held in two pieces (the history ring, oldest first):
    /// `dot_i8(offset, a) + dot_i8(offset + a.len(), b)`, wrapping. The robot overrides it
    /// with one kernel call per row.
    fn dot2_i8(&self, offset: usize, a: &[i8], b: &[i8]) -> i32 {
        let acc = self.dot_i8(offset, a);
        if b.is_empty() {
            acc
        } else {
            acc.wrapping_add(self.dot_i8(offset + a.len(), b))
        }
    }

    /// True when [`dot2_i8_two_rows`](Self::dot2_i8_two_rows) is faster than two
    /// [`dot2_i8`](Self::dot2_i8) calls (a kernel that loads each input once for both rows):
    /// `run_layer` then takes rows in pairs. Off by default, where pairs would only cost code.
    const PAIRED_ROWS: bool = false;

    /// Two weight rows, `stride` apart, over the same two-piece input:
    /// `[dot2_i8(offset, a, b), dot2_i8(offset + stride, a, b)]`. The robot overrides it with
    /// a kernel that loads each input once for both rows.
    fn dot2_i8_two_rows(&self, offset: usize, stride: usize, a: &[i8], b: &[i8]) -> [i32; 2] {
        [
            self.dot2_i8(offset, a, b),
            self.dot2_i8(offset + stride, a, b),
        ]
    }

    /// The little-endian i32 at `at` (a bias or a multiplier), zero where any of its bytes
    /// lies outside the store (as [`ImageStore::read`] gives). The robot overrides it with
    /// four flash reads in a row.
    fn read_i32(&self, at: usize) -> i32 {
        let mut word = [0u8; 4];
        self.read(at, &mut word);
        i32::from_le_bytes(word)
    }

    /// One output channel from its inner product `dot`: plus the bias at `bias`, requantized
    /// by the multiplier at `multiplier` and the shift at `shift` with zero point `zp`
    /// ([`requantize_i8`](Self::requantize_i8)). The robot overrides it with one call
    /// for the three reads and the arithmetic.
    fn channel_i8(&self, dot: i32, bias: usize, multiplier: usize, shift: usize, zp: i8) -> i8 {
        let acc = dot.wrapping_add(self.read_i32(bias));
        self.requantize_i8(acc, self.read_i32(multiplier), self.byte(shift) as i8, zp)
    }

    /// One output channel's requantization into int8:
    /// `clamp(requantize(acc, multiplier, shift) + zp, -128, 127)`. The robot overrides it
    /// with hand-written arithmetic that gives the same int8 for every input.
    fn requantize_i8(&self, acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
        requantize(acc, multiplier, shift)
            .saturating_add(zp as i32)
            .clamp(-128, 127) as i8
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
    const PAIRED_ROWS: bool = S::PAIRED_ROWS;
    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        (**self).dot_i8(offset, x)
    }
    fn dot2_i8(&self, offset: usize, a: &[i8], b: &[i8]) -> i32 {
        (**self).dot2_i8(offset, a, b)
    }
    fn dot2_i8_two_rows(&self, offset: usize, stride: usize, a: &[i8], b: &[i8]) -> [i32; 2] {
        (**self).dot2_i8_two_rows(offset, stride, a, b)
    }
    fn read_i32(&self, at: usize) -> i32 {
        (**self).read_i32(at)
    }
    fn requantize_i8(&self, acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
        (**self).requantize_i8(acc, multiplier, shift, zp)
    }
    fn channel_i8(&self, dot: i32, bias: usize, multiplier: usize, shift: usize, zp: i8) -> i8 {
        (**self).channel_i8(dot, bias, multiplier, shift, zp)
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
/// error of 2^-15 is far below an int8 step. The host runs this function; the robot's
/// stores run hand-written code ([`WeightStore::channel_i8`]) that gives the same int8 after
/// the zero point and the clamp, for every input.
///
/// Ranges (why 16-bit operands suffice): `m16 = round(multiplier / 2^16)` is at most 2^15
/// (a u16); `acc = hi * 2^16 + lo` with `hi` an i16 and `lo` a u16, so `hi * m16` and
/// `lo * m16` are 16×16→32 products with `|hi * m16| <= 2^30` and `lo * m16 < 2^31`.
pub fn requantize(acc: i32, multiplier: i32, shift: i8) -> i32 {
    if multiplier <= 0 {
        return 0;
    }
    let m16 = ((multiplier as u32 + (1 << 15)) >> 16) as u16;
    let right = 15 - shift as i16; // y = acc * m16 / 2^right
    let hi = (acc >> 16) as i16;
    let lo = acc as u16;
    let hi_part = hi as i32 * m16 as i32;
    let lo_part = lo as u32 * m16 as u32;
    if right >= 16 {
        // acc * m16 / 2^16 = hi_part + lo_part / 2^16; then the rest of the shift, rounded.
        let extra = (right - 16) as u16;
        if extra >= 31 {
            return 0;
        }
        let whole = hi_part + (lo_part >> 16) as i32;
        if extra == 0 {
            return whole + ((lo_part >> 15) & 1) as i32;
        }
        (whole + (1 << (extra - 1))) >> extra
    } else {
        requantize_large(hi_part, lo_part, right)
    }
}

/// The `right < 16` half of [`requantize`]: large multipliers (the action layer), where only
/// small accumulators stay in range. Out of line: two channels per control step take it.
#[inline(never)]
fn requantize_large(hi_part: i32, lo_part: u32, right: i16) -> i32 {
    let right = right.max(0) as u32; // 0..=15
    let p = 1u32 << right;
    // hi_part << (16 - right) stays in i32 for |hi_part| below 2^(15 + right).
    let limit = (p << 15) as i32;
    if hi_part >= limit || hi_part < -limit {
        return if hi_part > 0 { i32::MAX } else { i32::MIN };
    }
    // Rounded lo_part >> right (half = 0 for right = 0); lo_part < 2^31 leaves room for it.
    let low = (lo_part + (p >> 1)) >> right;
    (hi_part << (16 - right)).saturating_add(low as i32)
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

/// A layer's per-channel arrays as running store offsets: computed once per layer, then
/// advanced by one channel at a time (no per-channel `o * inputs` or `4 * o` products).
struct Channels {
    row: usize,
    inputs: usize,
    bias: usize,
    multiplier: usize,
    shift: usize,
    acc_zp: i8,
    /// The ELU table's offset, for ELU layers.
    elu: Option<usize>,
}

impl Channels {
    /// Offsets as [`LayerRef::bias`], [`LayerRef::multiplier`] and [`LayerRef::shift`] give
    /// them, each from the previous one.
    fn new(layer: &LayerRef<'_>) -> Self {
        let outputs = layer.desc.outputs as usize;
        let inputs = layer.desc.inputs as usize;
        let bias = layer.weights + outputs * inputs;
        let multiplier = bias + 4 * outputs;
        let shift = multiplier + 4 * outputs;
        Channels {
            row: layer.weights,
            inputs,
            bias,
            multiplier,
            shift,
            acc_zp: layer.desc.acc_zp,
            // The ELU table follows the shifts.
            elu: (layer.desc.activation == Activation::Elu).then_some(shift + outputs),
        }
    }

    /// The next output channel from its inner product `dot`: bias, requantization,
    /// accumulator zero point, clamped to int8, then through the ELU table for ELU layers.
    fn next<S: WeightStore>(&mut self, store: &S, dot: i32) -> i8 {
        let q = store.channel_i8(dot, self.bias, self.multiplier, self.shift, self.acc_zp);
        self.row += self.inputs;
        self.bias += 4;
        self.multiplier += 4;
        self.shift += 1;
        match self.elu {
            Some(lut) => store.byte(lut + (q as u8 ^ 0x80) as usize) as i8,
            None => q,
        }
    }
}

/// One layer into `out[..outputs]`: each channel clamped to int8, then through the ELU table
/// for ELU layers. The last layer (linear, the action) goes through here too: clamping its
/// accumulators to int8 first changes nothing, as the action bounds lie inside int8.
#[inline(never)]
pub(crate) fn run_layer<S: WeightStore>(
    store: &S,
    layer: &LayerRef<'_>,
    x: (&[i8], &[i8]),
    out: &mut [i8],
) {
    let mut channels = Channels::new(layer);
    let outputs = layer.desc.outputs as usize;
    // With a pair kernel, rows two at a time (each input read once for both), the odd last
    // row alone; one call site of `Channels::next`, so it stays inline.
    let mut second = 0i32;
    for (o, slot) in out.iter_mut().take(outputs).enumerate() {
        let dot = if !S::PAIRED_ROWS {
            store.dot2_i8(channels.row, x.0, x.1)
        } else if o % 2 == 1 {
            second
        } else if o + 1 < outputs {
            let [first, next] = store.dot2_i8_two_rows(channels.row, channels.inputs, x.0, x.1);
            second = next;
            first
        } else {
            store.dot2_i8(channels.row, x.0, x.1)
        };
        *slot = channels.next(store, dot);
    }
}

/// What turns a robot's history into its action.
///
/// The robot runs [`Int8Network`], the image's own int8 network. A host can put a reference
/// implementation in its place (the simulation harness runs the float checkpoint this way)
/// while the neighbour table, histogram, history and motor schedule around it stay the
/// firmware's: the difference between the two is then the network's alone.
pub trait Actor<S> {
    /// The action for `history` (oldest frame first, as two slices that concatenate) under
    /// the dense image `view`; `scratch` is the controller's activation buffer, free to use.
    /// The controller sends a streaming image's steps to [`Actor::act_on_codes`] instead.
    fn act<const W: usize>(
        &mut self,
        view: &PolicyView<S>,
        history: (&[i8], &[i8]),
        scratch: &mut Scratch<W>,
    ) -> ActionQ;

    /// The action of a streaming image ([`crate::streaming`]): `codes` are the η codes the
    /// controller keeps (oldest first, the newest frame's already encoded), `frame` the
    /// newest frame, `first` true on the first step since the image was loaded. The default
    /// runs the image's layers over the codes; a host reference that needs the frames keeps
    /// them itself from `frame`.
    fn act_on_codes<const W: usize>(
        &mut self,
        view: &PolicyView<S>,
        codes: (&[i8], &[i8]),
        _frame: &[i8],
        _first: bool,
        scratch: &mut Scratch<W>,
    ) -> ActionQ
    where
        S: WeightStore,
    {
        crate::streaming::forward_codes(view, codes, scratch)
    }
}

/// The image's int8 network ([`forward`]): the robot's actor.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Int8Network;

impl<S: WeightStore> Actor<S> for Int8Network {
    /// A streaming image here gets the zero action (motors off): its steps belong to
    /// `act_on_codes`, and leaving [`forward`]'s whole-history path out keeps about 800 B of
    /// it off the robot, where this is the only call.
    #[inline(always)]
    fn act<const W: usize>(
        &mut self,
        view: &PolicyView<S>,
        history: (&[i8], &[i8]),
        scratch: &mut Scratch<W>,
    ) -> ActionQ {
        // Without the feature the reader refused streaming images: no check is compiled.
        if cfg!(feature = "streaming") && view.meta().layout != policy_format::ActorLayout::Dense {
            return ActionQ::default();
        }
        forward_layers(view, 0, history, scratch)
    }
}

/// Runs the network on `input` (the history, oldest first, as two slices that concatenate) and
/// returns the action clamped to its bounds.
///
/// The view must have passed `check_capacity` with `width <= W`; if it did not, missing
/// activations read as zero rather than panicking.
///
/// For a streaming image `input` is still the frame history: every frame is encoded, then
/// the layers over the codes run ([`crate::streaming::forward_history`]; a build without
/// the `streaming` feature never holds a view of one).
pub fn forward<S: WeightStore, const W: usize>(
    view: &PolicyView<S>,
    input: (&[i8], &[i8]),
    scratch: &mut Scratch<W>,
) -> ActionQ {
    // Without the feature the reader refuses streaming images: no branch is compiled.
    if cfg!(feature = "streaming") && view.meta().layout == policy_format::ActorLayout::Streaming {
        return crate::streaming::forward_history(view, input, scratch);
    }
    forward_from(view, 0, input, scratch)
}

/// [`forward_from`] where a build runs both layouts: out of line, so the dense step and the
/// streaming step share one copy of the layer loop (about 200 B of the robot's flash).
#[cfg_attr(feature = "streaming", inline(never))]
#[cfg_attr(not(feature = "streaming"), inline(always))]
pub(crate) fn forward_layers<S: WeightStore, const W: usize>(
    view: &PolicyView<S>,
    first: usize,
    input: (&[i8], &[i8]),
    scratch: &mut Scratch<W>,
) -> ActionQ {
    forward_from(view, first, input, scratch)
}

/// Layers `first..` of the image, layer `first` reading `input` (two slices that
/// concatenate), into the action clamped to its bounds.
#[inline(always)]
pub(crate) fn forward_from<S: WeightStore, const W: usize>(
    view: &PolicyView<S>,
    first: usize,
    input: (&[i8], &[i8]),
    scratch: &mut Scratch<W>,
) -> ActionQ {
    let store = view.store();
    let Scratch { a, b } = scratch;
    let (mut src, mut dst): (&mut [i8; W], &mut [i8; W]) = (a, b);
    for index in first..view.layer_count() {
        let Some(layer) = view.layer(index) else {
            break;
        };
        let x: (&[i8], &[i8]) = if index == first {
            input
        } else {
            (src.get(..layer.desc.inputs as usize).unwrap_or(&[]), &[])
        };
        run_layer(store, &layer, x, dst);
        core::mem::swap(&mut src, &mut dst);
    }
    // `src` now holds the last layer's output: the frame-encoded action.
    let out = |i: usize| src.get(i).copied().unwrap_or(0);
    ActionQ {
        r: out(0).max(0),
        phi: out(1).max(-127),
    }
}
