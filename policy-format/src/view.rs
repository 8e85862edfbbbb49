//! A validated view of an image: parsing checks everything once, after which every accessor
//! is infallible and reads weights in place from the store.

use crate::meta::{
    Activation, ActorLayout, ImageMeta, LayerDesc, LayerScales, MAX_LAYERS, SCALES_LEN,
};
use crate::{
    crc32_of_store, FormatError, ImageStore, Limit, CRC_LEN, FORMAT_VERSION, HEADER_LEN, MAGIC,
    SUPPORTED_VERSIONS,
};

/// What a reader was built to hold. Images that need more are refused with
/// [`FormatError::CapacityExceeded`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capacity {
    /// Most layers.
    pub layers: usize,
    /// Most network inputs (η × frame length).
    pub input: usize,
    /// Most outputs of any layer (the activation buffers).
    pub width: usize,
    /// Most elements per frame.
    pub frame: usize,
}

/// A parsed, checked image over some [`ImageStore`].
///
/// Invariants, established by [`PolicyView::parse`]: the CRC matched; the metadata decoded;
/// there is at least one layer; layer 0 takes `obs.input_len()` inputs, each layer's outputs are
/// the next one's inputs, and the last layer is linear with `obs.action_features` outputs; the
/// layers' blob sizes add up to exactly the blob.
#[derive(Debug, Clone)]
#[repr(C)]
pub struct PolicyView<S> {
    store: S,
    meta: ImageMeta,
    layer_starts: [usize; MAX_LAYERS],
    scales_at: usize,
}

/// One layer of a view: its description and where its arrays start in the store.
#[derive(Debug, Clone, Copy)]
pub struct LayerRef<'v> {
    /// Position in the network, input first.
    pub index: usize,
    /// Shape and quantization.
    pub desc: &'v LayerDesc,
    /// Store offset of the weights (`outputs` rows of `inputs` int8, row-major).
    pub weights: usize,
}

impl LayerRef<'_> {
    /// Store offset of weight row `o`.
    pub fn row(&self, o: usize) -> usize {
        self.weights + o * self.desc.inputs as usize
    }
    /// Store offset of the int32 bias array.
    pub fn bias(&self) -> usize {
        self.row(self.desc.outputs as usize)
    }
    /// Store offset of the int32 multiplier array.
    pub fn multiplier(&self) -> usize {
        self.bias() + 4 * self.desc.outputs as usize
    }
    /// Store offset of the int8 shift array.
    pub fn shift(&self) -> usize {
        self.multiplier() + 4 * self.desc.outputs as usize
    }
    /// Store offset of the ELU table (meaningful for ELU layers only).
    pub fn lut(&self) -> usize {
        self.shift() + self.desc.outputs as usize
    }
}

fn read_u32<S: ImageStore + ?Sized>(s: &S, at: usize) -> u32 {
    let mut b = [0u8; 4];
    s.read(at, &mut b);
    u32::from_le_bytes(b)
}

/// Whether a reader accepts `version`: the supported versions are `1..=n`, so this is one
/// comparison rather than a search of the list (checked below, at compile time).
fn supported(version: u16) -> bool {
    version.wrapping_sub(1) < SUPPORTED_VERSIONS.len() as u16
}

const _: () = {
    let mut i = 0;
    while i < SUPPORTED_VERSIONS.len() {
        assert!(SUPPORTED_VERSIONS[i] as usize == i + 1);
        i += 1;
    }
};

/// The error constructors. Inlined: with the check inlined into the controller's load, each
/// `Err` becomes a few stores straight into the fault it ends up in, cheaper on the robot
/// than a call and a copy; only the shape error, built from three values at six sites, stays
/// a cold call.
#[inline(always)]
fn truncated(needed: usize, found: usize) -> FormatError {
    FormatError::Truncated { needed, found }
}

#[inline(always)]
fn malformed() -> FormatError {
    FormatError::MalformedMeta
}

#[cold]
#[inline(never)]
fn mismatch(layer: usize, expected: usize, found: usize) -> FormatError {
    FormatError::ShapeMismatch {
        layer: layer as u8,
        expected: expected as u32,
        found: found as u32,
    }
}

#[inline(always)]
fn exceeded(what: Limit, needed: usize, capacity: usize) -> FormatError {
    FormatError::CapacityExceeded {
        what,
        needed: needed as u32,
        capacity: capacity as u32,
    }
}

impl<S: ImageStore> PolicyView<S> {
    /// Checks an image and returns a view of it. Never panics, whatever the bytes.
    pub fn parse(store: S) -> Result<Self, FormatError> {
        let mut slot = None;
        Self::parse_into(store, &mut slot)?;
        slot.ok_or(FormatError::MalformedMeta)
    }

    /// [`parse`](Self::parse) in place: the view is built inside `slot` and checked there, so
    /// it is never moved (on a 16-bit MCU every by-value move of the ~80-byte view is a copy
    /// through a small stack). On success `slot` holds the view; on an error it is `None`.
    pub fn parse_into(store: S, slot: &mut Option<Self>) -> Result<&mut Self, FormatError> {
        // Zeros until `check` decodes the metadata (never seen otherwise: a failed check
        // empties the slot); zeros cost the robot one clear instead of a store per field.
        let view = slot.insert(PolicyView {
            store,
            meta: ImageMeta {
                task: crate::TaskKind::Graph,
                obs: crate::ObservationSpec {
                    bins: 0,
                    history: 0,
                    task_features: 0,
                    action_features: 0,
                    comm_radius_q8: 0,
                    sigma_q8: 0,
                    comm_radius_mm: 0,
                },
                action: crate::ActionSpec {
                    r_max_q8: 0,
                    phi_max_mrad: 0,
                },
                layers: heapless::Vec::new(),
                layout: ActorLayout::Dense,
            },
            layer_starts: [0; MAX_LAYERS],
            scales_at: 0,
        });
        if let Err(e) = view.check() {
            *slot = None;
            return Err(e);
        }
        match slot {
            Some(view) => Ok(view),
            None => Err(malformed()),
        }
    }

    /// The checks of [`parse`](Self::parse), filling `self.meta`, `self.layer_starts` and
    /// `self.scales_at` in place (no by-value metadata moves on a 16-bit target). Inlined
    /// into its one caller: on the robot a function of its own costs a prologue, a frame
    /// and a copy of every error (150 B of flash beside kilolib).
    #[inline(always)]
    fn check(&mut self) -> Result<(), FormatError> {
        let store = &self.store;
        let found = store.len();
        if found < HEADER_LEN + CRC_LEN {
            return Err(truncated(HEADER_LEN + CRC_LEN, found));
        }
        let mut h = [0u8; HEADER_LEN];
        store.read(0, &mut h);
        let [m0, m1, m2, m3, v0, v1, l0, l1, b0, b1, b2, b3] = h;
        if [m0, m1, m2, m3] != MAGIC {
            return Err(FormatError::BadMagic);
        }
        let version = u16::from_le_bytes([v0, v1]);
        if !supported(version) {
            return Err(FormatError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let meta_len = u16::from_le_bytes([l0, l1]) as usize;
        // A blob length past the address space (on a 16-bit target: 64 KB) cannot fit the store.
        let blob_len = usize::try_from(u32::from_le_bytes([b0, b1, b2, b3])).unwrap_or(usize::MAX);
        let Some(total) = (HEADER_LEN + CRC_LEN + meta_len).checked_add(blob_len) else {
            return Err(truncated(usize::MAX, found));
        };
        let body_end = total - CRC_LEN;
        if found < total {
            return Err(truncated(total, found));
        }
        if found > total {
            return Err(FormatError::TrailingBytes {
                expected: total,
                found,
            });
        }
        let mut c = [0u8; CRC_LEN];
        store.read(body_end, &mut c);
        let stored = u32::from_le_bytes(c);
        let computed = crc32_of_store(store, 0, body_end);
        if stored != computed {
            return Err(FormatError::CrcMismatch { stored, computed });
        }
        // The layer scales after the metadata are fixed-size and only checked for length
        // (the robot never reads them).
        let meta_end = HEADER_LEN + meta_len;
        let Some(used) =
            crate::wire::decode_meta_into(store, HEADER_LEN, meta_end, version, &mut self.meta)
        else {
            return Err(malformed());
        };
        if meta_len - used != SCALES_LEN * self.meta.layers.len() {
            return Err(malformed());
        }
        self.scales_at = HEADER_LEN + used;
        check_shapes(&self.meta, meta_end, blob_len, &mut self.layer_starts)
    }

    /// Refuses the image if it needs more room than `cap`.
    pub fn check_capacity(&self, cap: &Capacity) -> Result<(), FormatError> {
        let meta = &self.meta;
        let layers = meta.layers.len();
        if layers > cap.layers {
            return Err(exceeded(Limit::Layers, layers, cap.layers));
        }
        // The history ring: η frames, or η codes of a streaming actor.
        let input = meta.history_bytes();
        if input > cap.input {
            return Err(exceeded(Limit::NetworkInput, input, cap.input));
        }
        let frame = meta.obs.frame_len();
        if frame > cap.frame {
            return Err(exceeded(Limit::FrameLength, frame, cap.frame));
        }
        let mut widest = 0;
        for l in meta.layers.iter() {
            widest = widest.max(l.outputs as usize);
        }
        if widest > cap.width {
            return Err(exceeded(Limit::LayerWidth, widest, cap.width));
        }
        Ok(())
    }

    /// The decoded metadata.
    pub fn meta(&self) -> &ImageMeta {
        &self.meta
    }

    /// The underlying store.
    pub fn store(&self) -> &S {
        &self.store
    }

    /// Number of layers (at least 1).
    pub fn layer_count(&self) -> usize {
        self.meta.layers.len()
    }

    /// Layer `index`, or `None` past the last one.
    pub fn layer(&self, index: usize) -> Option<LayerRef<'_>> {
        let desc = self.meta.layers.get(index)?;
        Some(LayerRef {
            index,
            desc,
            weights: *self.layer_starts.get(index)?,
        })
    }

    /// All layers, input first.
    pub fn layers(&self) -> impl Iterator<Item = LayerRef<'_>> + '_ {
        (0..self.layer_count()).filter_map(move |i| self.layer(i))
    }

    /// The real quantization scales of layer `index` (host side: reports, float reference).
    pub fn scales(&self, index: usize) -> Option<LayerScales> {
        if index >= self.layer_count() {
            return None;
        }
        let mut b = [0u8; SCALES_LEN];
        self.store.read(self.scales_at + index * SCALES_LEN, &mut b);
        postcard::from_bytes(&b).ok()
    }

    /// Bias of output channel `o` of `layer`.
    pub fn bias(&self, layer: &LayerRef<'_>, o: usize) -> i32 {
        read_u32(&self.store, layer.bias() + 4 * o) as i32
    }

    /// Requantization multiplier (Q31) of output channel `o`.
    pub fn multiplier(&self, layer: &LayerRef<'_>, o: usize) -> i32 {
        read_u32(&self.store, layer.multiplier() + 4 * o) as i32
    }

    /// Requantization shift of output channel `o`.
    pub fn shift(&self, layer: &LayerRef<'_>, o: usize) -> i8 {
        self.store.byte(layer.shift() + o) as i8
    }

    /// ELU table entry for pre-activation `q`.
    pub fn lut(&self, layer: &LayerRef<'_>, q: i8) -> i8 {
        self.store.byte(layer.lut() + (q as u8 ^ 0x80) as usize) as i8
    }

    /// MACs of one control step ([`ImageMeta::macs_per_step`]; for a dense actor, one
    /// forward pass).
    pub fn macs(&self) -> usize {
        self.meta.macs_per_step()
    }
}

impl<'a> PolicyView<&'a [u8]> {
    /// Weights of `layer` as int8, in place (row-major, one row per output channel).
    pub fn weights(&self, layer: &LayerRef<'_>) -> &'a [i8] {
        let len = layer.desc.inputs as usize * layer.desc.outputs as usize;
        let bytes: &'a [u8] = self
            .store
            .get(layer.weights..layer.weights + len)
            .unwrap_or(&[]);
        // SAFETY: i8 and u8 have the same size, alignment and validity.
        unsafe { core::slice::from_raw_parts(bytes.as_ptr().cast::<i8>(), bytes.len()) }
    }

    /// The image bytes.
    pub fn bytes(&self) -> &'a [u8] {
        self.store
    }
}

/// Checks the layer chain against the observation spec and the blob; writes layer offsets.
fn check_shapes(
    meta: &ImageMeta,
    blob_start: usize,
    blob_len: usize,
    starts: &mut [usize; MAX_LAYERS],
) -> Result<(), FormatError> {
    let obs = &meta.obs;
    if obs.bins == 0 || obs.history == 0 || obs.comm_radius_q8 == 0 || obs.sigma_q8 == 0 {
        return Err(malformed());
    }
    if obs.task_features != meta.task.task_features() || obs.action_features != 2 {
        return Err(malformed());
    }
    if meta.layers.is_empty() {
        return Err(mismatch(0, 1, 0));
    }
    // Without the feature no version 2 image got this far.
    let streaming = cfg!(feature = "streaming") && meta.layout == ActorLayout::Streaming;
    // A streaming actor needs its encoder and at least one layer over the codes.
    if streaming && meta.layers.len() < 2 {
        return Err(mismatch(0, 2, meta.layers.len()));
    }
    let mut expected_inputs = if streaming {
        obs.frame_len()
    } else {
        obs.input_len()
    };
    // Blob bytes, checked: on a 16-bit target `usize` products of u16 shapes can overflow,
    // and a wrapped sum could match the blob length; an overflowing image cannot fit.
    let mut offset = 0usize;
    let mut linear = false;
    for (i, (layer, start)) in meta.layers.iter().zip(starts.iter_mut()).enumerate() {
        if layer.inputs as usize != expected_inputs {
            return Err(mismatch(i, expected_inputs, layer.inputs as usize));
        }
        if layer.outputs == 0 {
            return Err(mismatch(i, 1, 0));
        }
        *start = blob_start.wrapping_add(offset);
        linear = layer.activation == Activation::Linear;
        let lut = if linear { 0 } else { crate::LUT_LEN };
        // Per output: a weight row, bias and multiplier (4 bytes each), a shift byte.
        let len = (layer.inputs as usize)
            .checked_add(9)
            .and_then(|n| n.checked_mul(layer.outputs as usize))
            .and_then(|n| n.checked_add(lut))
            .and_then(|n| n.checked_add(offset));
        let Some(end) = len else {
            return Err(mismatch(u8::MAX as usize, usize::MAX, blob_len));
        };
        offset = end;
        expected_inputs = layer.outputs as usize;
        if streaming && i == 0 {
            // Layer 1 reads every frame's code (checked: on a 16-bit target the product of a
            // u8 and a u16 can wrap onto a plausible width).
            let Some(codes) = expected_inputs.checked_mul(obs.history as usize) else {
                return Err(mismatch(1, usize::MAX, 0));
            };
            expected_inputs = codes;
        }
    }
    // `expected_inputs` and `linear` are now the last layer's outputs and activation (a
    // streaming actor has two layers or more, so the codes' product never replaced them).
    if expected_inputs != obs.action_features as usize {
        return Err(mismatch(
            meta.layers.len() - 1,
            obs.action_features as usize,
            expected_inputs,
        ));
    }
    if !linear {
        return Err(malformed());
    }
    if offset != blob_len {
        return Err(mismatch(u8::MAX as usize, offset, blob_len));
    }
    Ok(())
}
