//! A reader for the postcard encoding of [`ImageMeta`], straight from an [`ImageStore`].
//!
//! postcard + serde write the metadata on the host. On the robot, serde's generic visitors
//! cost several KB of flash and a RAM copy of the bytes, so this module decodes the same wire
//! format by hand: unsigned integers as LEB128 varints (at most 3 bytes for u16, no overlong
//! high bits), u8/i8 as one byte, enums as a varint variant index, sequences as a varint
//! length then the elements. A property test holds it equal to postcard's own decoder on
//! arbitrary bytes.

use crate::meta::{ActionSpec, Activation, ImageMeta, LayerDesc, ObservationSpec, TaskKind};
use crate::ImageStore;

/// A position in a store, bounded by `end`.
struct Cursor<'s, S: ?Sized> {
    store: &'s S,
    at: usize,
    end: usize,
}

impl<S: ImageStore + ?Sized> Cursor<'_, S> {
    fn u8(&mut self) -> Option<u8> {
        if self.at >= self.end {
            return None;
        }
        let b = self.store.byte(self.at);
        self.at += 1;
        Some(b)
    }

    fn i8(&mut self) -> Option<i8> {
        self.u8().map(|b| b as i8)
    }

    /// LEB128 varint of at most `max_bytes` bytes whose value fits `bits` bits.
    fn varint(&mut self, max_bytes: u32, bits: u32) -> Option<u32> {
        let mut value: u32 = 0;
        for i in 0..max_bytes {
            let b = self.u8()?;
            value |= ((b & 0x7F) as u32) << (7 * i);
            if b & 0x80 == 0 {
                // postcard refuses a last byte carrying bits past the type's width.
                if i == max_bytes - 1 && (b as u32) >> (bits - 7 * i) != 0 {
                    return None;
                }
                return Some(value);
            }
        }
        None
    }

    fn u16(&mut self) -> Option<u16> {
        self.varint(3, 16).map(|v| v as u16)
    }

    fn variant(&mut self) -> Option<u32> {
        self.varint(5, 32)
    }
}

/// Decodes the metadata at `start..end` of `store`; returns it and the bytes it used.
pub(crate) fn decode_meta<S: ImageStore + ?Sized>(
    store: &S,
    start: usize,
    end: usize,
) -> Option<(ImageMeta, usize)> {
    let mut c = Cursor {
        store,
        at: start,
        end,
    };
    let task = match c.variant()? {
        0 => TaskKind::Graph,
        1 => TaskKind::Localization,
        _ => return None,
    };
    let obs = ObservationSpec {
        bins: c.u8()?,
        history: c.u8()?,
        task_features: c.u8()?,
        action_features: c.u8()?,
        comm_radius_q8: c.u16()?,
        sigma_q8: c.u16()?,
        comm_radius_mm: c.u16()?,
    };
    let action = ActionSpec {
        r_max_q8: c.u16()?,
        phi_max_mrad: c.u16()?,
    };
    let count = c.varint(5, 32)?;
    let mut layers = heapless::Vec::new();
    for _ in 0..count {
        let layer = LayerDesc {
            inputs: c.u16()?,
            outputs: c.u16()?,
            activation: match c.variant()? {
                0 => Activation::Linear,
                1 => Activation::Elu,
                _ => return None,
            },
            in_zp: c.i8()?,
            acc_zp: c.i8()?,
            out_zp: c.i8()?,
        };
        layers.push(layer).ok()?;
    }
    Some((
        ImageMeta {
            task,
            obs,
            action,
            layers,
        },
        c.at - start,
    ))
}

/// [`decode_meta`] over a byte slice, for the property test against postcard.
#[cfg(feature = "std")]
pub fn decode_meta_for_tests(bytes: &[u8]) -> Option<(ImageMeta, usize)> {
    decode_meta(&bytes, 0, bytes.len())
}
