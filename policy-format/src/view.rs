//! A validated view of an image: parsing checks everything once, after which every accessor
//! is infallible and reads weights in place from the store.

use crate::meta::{Activation, ImageMeta, LayerDesc, LayerScales, MAX_LAYERS, SCALES_LEN};
use crate::{
    crc32_of_store, FormatError, ImageStore, CRC_LEN, FORMAT_VERSION, HEADER_LEN, MAGIC,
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

fn read_u16<S: ImageStore + ?Sized>(s: &S, at: usize) -> u16 {
    let mut b = [0u8; 2];
    s.read(at, &mut b);
    u16::from_le_bytes(b)
}

fn read_u32<S: ImageStore + ?Sized>(s: &S, at: usize) -> u32 {
    let mut b = [0u8; 4];
    s.read(at, &mut b);
    u32::from_le_bytes(b)
}

impl<S: ImageStore> PolicyView<S> {
    /// Checks an image and returns a view of it. Never panics, whatever the bytes.
    pub fn parse(store: S) -> Result<Self, FormatError> {
        let found = store.len();
        if found < HEADER_LEN + CRC_LEN {
            return Err(FormatError::Truncated {
                needed: HEADER_LEN + CRC_LEN,
                found,
            });
        }
        let mut magic = [0u8; 4];
        store.read(0, &mut magic);
        if magic != MAGIC {
            return Err(FormatError::BadMagic);
        }
        let version = read_u16(&store, 4);
        if !SUPPORTED_VERSIONS.contains(&version) {
            return Err(FormatError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let meta_len = read_u16(&store, 6) as usize;
        let blob_len = read_u32(&store, 8) as usize;
        let body_end = HEADER_LEN
            .checked_add(meta_len)
            .and_then(|n| n.checked_add(blob_len))
            .ok_or(FormatError::Truncated {
                needed: usize::MAX,
                found,
            })?;
        let total = body_end
            .checked_add(CRC_LEN)
            .ok_or(FormatError::Truncated {
                needed: usize::MAX,
                found,
            })?;
        if found < total {
            return Err(FormatError::Truncated {
                needed: total,
                found,
            });
        }
        if found > total {
            return Err(FormatError::TrailingBytes {
                expected: total,
                found,
            });
        }
        let stored = read_u32(&store, body_end);
        let computed = crc32_of_store(&store, 0, body_end);
        if stored != computed {
            return Err(FormatError::CrcMismatch { stored, computed });
        }
        // The layer scales after the metadata are fixed-size and only checked for length
        // (the robot never reads them).
        let Some((meta, used)) =
            crate::wire::decode_meta(&store, HEADER_LEN, HEADER_LEN + meta_len)
        else {
            return Err(FormatError::MalformedMeta);
        };
        if meta_len - used != SCALES_LEN * meta.layers.len() {
            return Err(FormatError::MalformedMeta);
        }
        let layer_starts = check_shapes(&meta, HEADER_LEN + meta_len, blob_len)?;
        let scales_at = HEADER_LEN + used;
        Ok(PolicyView {
            store,
            meta,
            layer_starts,
            scales_at,
        })
    }

    /// Refuses the image if it needs more room than `cap`.
    pub fn check_capacity(&self, cap: &Capacity) -> Result<(), FormatError> {
        let exceeded = |what, needed: usize, capacity: usize| {
            if needed > capacity {
                Err(FormatError::CapacityExceeded {
                    what,
                    needed: needed as u32,
                    capacity: capacity as u32,
                })
            } else {
                Ok(())
            }
        };
        exceeded("layers", self.meta.layers.len(), cap.layers)?;
        exceeded("network input", self.meta.obs.input_len(), cap.input)?;
        exceeded("frame length", self.meta.obs.frame_len(), cap.frame)?;
        let widest = self
            .meta
            .layers
            .iter()
            .map(|l| l.outputs as usize)
            .max()
            .unwrap_or(0);
        exceeded("layer width", widest, cap.width)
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

    /// Total MACs of one forward pass.
    pub fn macs(&self) -> usize {
        self.meta
            .layers
            .iter()
            .map(|l| l.inputs as usize * l.outputs as usize)
            .sum()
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

/// Checks the layer chain against the observation spec and the blob; returns layer offsets.
fn check_shapes(
    meta: &ImageMeta,
    blob_start: usize,
    blob_len: usize,
) -> Result<[usize; MAX_LAYERS], FormatError> {
    let obs = &meta.obs;
    let mismatch = |layer: usize, expected: usize, found: usize| FormatError::ShapeMismatch {
        layer: layer as u8,
        expected: expected as u32,
        found: found as u32,
    };
    if obs.bins == 0 || obs.history == 0 || obs.comm_radius_q8 == 0 || obs.sigma_q8 == 0 {
        return Err(FormatError::MalformedMeta);
    }
    if obs.task_features != meta.task.task_features() || obs.action_features != 2 {
        return Err(FormatError::MalformedMeta);
    }
    let Some(last) = meta.layers.last() else {
        return Err(mismatch(0, 1, 0));
    };
    let mut starts = [0usize; MAX_LAYERS];
    let mut expected_inputs = obs.input_len();
    let mut offset = 0usize;
    for (i, (layer, start)) in meta.layers.iter().zip(starts.iter_mut()).enumerate() {
        if layer.inputs as usize != expected_inputs {
            return Err(mismatch(i, expected_inputs, layer.inputs as usize));
        }
        if layer.outputs == 0 {
            return Err(mismatch(i, 1, 0));
        }
        *start = blob_start + offset;
        offset += layer.blob_len();
        expected_inputs = layer.outputs as usize;
    }
    let final_index = meta.layers.len() - 1;
    if last.outputs as usize != obs.action_features as usize {
        return Err(mismatch(
            final_index,
            obs.action_features as usize,
            last.outputs as usize,
        ));
    }
    if last.activation != Activation::Linear {
        return Err(FormatError::MalformedMeta);
    }
    if offset != blob_len {
        return Err(mismatch(u8::MAX as usize, offset, blob_len));
    }
    Ok(starts)
}
