//! A reader for the postcard encoding of [`ImageMeta`], straight from an [`ImageStore`].
//!
//! postcard + serde write the metadata on the host. On the robot, serde's generic visitors
//! cost several KB of flash and a RAM copy of the bytes, so this module decodes the same wire
//! format by hand: unsigned integers as LEB128 varints (at most 3 bytes for u16, no overlong
//! high bits), u8/i8 as one byte, enums as a varint variant index, sequences as a varint
//! length then the elements. Variant indices and the layer count are small, so only their
//! one-byte (canonical) encodings are accepted: stricter than postcard, never looser. Property
//! tests hold it equal to postcard's own decoder on every image and never accepting bytes
//! postcard would decode differently.

#[cfg(feature = "std")]
use crate::meta::{ActionSpec, ObservationSpec};
use crate::meta::{Activation, ActorLayout, ImageMeta, LayerDesc, TaskKind};
use crate::ImageStore;

/// A position in a store, bounded by `end`. A read past `end` or a refused value clears `ok`
/// and yields 0 (a value every field can hold), so the decoder checks once, at the end,
/// instead of after every field: on the robot that is one test instead of twenty, and the
/// fields are written in place rather than gathered into temporaries first.
struct Cursor<'s, S: ?Sized> {
    store: &'s S,
    at: usize,
    end: usize,
    ok: bool,
}

impl<S: ImageStore + ?Sized> Cursor<'_, S> {
    #[inline(never)]
    fn u8(&mut self) -> u8 {
        if self.at >= self.end {
            self.ok = false;
            return 0;
        }
        let b = self.store.byte(self.at);
        self.at += 1;
        b
    }

    /// A u16 varint: up to 3 bytes, the third carrying at most 2 bits (what postcard accepts,
    /// overlong forms included).
    #[inline(never)]
    fn u16(&mut self) -> u16 {
        let mut value: u16 = 0;
        let mut shift = 0u8;
        loop {
            // Past the end this is 0, which ends the loop.
            let b = self.u8();
            if shift == 14 && b > 3 {
                self.ok = false;
                return 0;
            }
            value |= ((b & 0x7F) as u16) << shift;
            if b & 0x80 == 0 {
                return value;
            }
            shift += 7;
        }
    }

    /// A varint that must be a single byte below `limit` (enum variants, the layer count):
    /// stricter than postcard, which also takes overlong encodings no writer produces.
    #[inline(always)]
    fn small(&mut self, limit: u8) -> u8 {
        let b = self.u8();
        if b >= limit {
            self.ok = false;
            return 0;
        }
        b
    }
}

/// Decodes the metadata at `start..end` of `store`; returns it and the bytes it used.
#[cfg(feature = "std")]
pub(crate) fn decode_meta<S: ImageStore + ?Sized>(
    store: &S,
    start: usize,
    end: usize,
) -> Option<(ImageMeta, usize)> {
    let mut meta = ImageMeta {
        task: TaskKind::Graph,
        obs: ObservationSpec::paper(TaskKind::Graph),
        action: ActionSpec::PAPER,
        layers: heapless::Vec::new(),
        layout: ActorLayout::Dense,
    };
    let used = decode_meta_into(store, start, end, 1, &mut meta)?;
    Some((meta, used))
}

/// The zero layer the layer list is first filled with (each field is then decoded in place).
const BLANK_LAYER: LayerDesc = LayerDesc {
    inputs: 0,
    outputs: 0,
    activation: Activation::Linear,
    in_zp: 0,
    acc_zp: 0,
    out_zp: 0,
};

/// Decodes the metadata of a `version` image at `start..end` of `store` into `meta` (for
/// version 2, the layout byte after the struct too); returns the bytes it used.
/// On `None`, `meta` holds whatever was decoded so far (zeros where a read failed).
pub(crate) fn decode_meta_into<S: ImageStore + ?Sized>(
    store: &S,
    start: usize,
    end: usize,
    version: u16,
    meta: &mut ImageMeta,
) -> Option<usize> {
    let mut c = Cursor {
        store,
        at: start,
        end,
        ok: true,
    };
    meta.task = match c.small(2) {
        0 => TaskKind::Graph,
        _ => TaskKind::Localization,
    };
    let obs = &mut meta.obs;
    obs.bins = c.u8();
    obs.history = c.u8();
    obs.task_features = c.u8();
    obs.action_features = c.u8();
    obs.comm_radius_q8 = c.u16();
    obs.sigma_q8 = c.u16();
    obs.comm_radius_mm = c.u16();
    meta.action.r_max_q8 = c.u16();
    meta.action.phi_max_mrad = c.u16();
    let count = c.small(crate::MAX_LAYERS as u8 + 1);
    meta.layers.clear();
    // `small` keeps the count within the capacity, so this never fails.
    meta.layers.resize(count as usize, BLANK_LAYER).ok()?;
    for layer in meta.layers.iter_mut() {
        layer.inputs = c.u16();
        layer.outputs = c.u16();
        layer.activation = match c.small(2) {
            0 => Activation::Linear,
            _ => Activation::Elu,
        };
        layer.in_zp = c.u8() as i8;
        layer.acc_zp = c.u8() as i8;
        layer.out_zp = c.u8() as i8;
    }
    meta.layout = if cfg!(feature = "streaming") && version >= 2 {
        match c.small(2) {
            0 => ActorLayout::Dense,
            _ => ActorLayout::Streaming,
        }
    } else {
        ActorLayout::Dense
    };
    c.ok.then_some(c.at - start)
}

/// `decode_meta` over a byte slice, for the property test against postcard.
#[cfg(feature = "std")]
pub fn decode_meta_for_tests(bytes: &[u8]) -> Option<(ImageMeta, usize)> {
    decode_meta(&bytes, 0, bytes.len())
}
