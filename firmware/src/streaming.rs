//! The streaming actor's int8 path: a frame encoder (the image's layer 0) shared over the
//! history, whose int8 codes the robot keeps in its history ring, and the layers over the η
//! codes (layer 1 on), which run once per control step.
//!
//! Per control step only the newest frame is encoded ([`encode`]); the older frames' codes
//! are the ones computed when those frames were new, so the step costs one encoder pass
//! instead of η. Both are the same integers the full recomputation gives
//! ([`forward_history`], the reference: it encodes every frame of a frame history), because
//! encoding is a pure function of the frame.
//!
//! The start is defined: before η frames were seen, the float network and the trainer see
//! all-zero frames in the empty slots, so the empty slots hold the int8 code of the zero frame
//! ([`fill_with_zero_frame_code`]), exactly what encoding a zero frame gives.

use crate::inference::{forward_from, run_layer, ActionQ, Scratch, WeightStore};
use policy_format::{ActorLayout, PolicyView};

/// The longest frame a streaming image may have here (3 task features, 21 bins, 2 action
/// features, with room): the zero frame is built on the stack.
pub const MAX_FRAME: usize = 32;

/// The most code bytes (η × code width) [`forward_history`] encodes a frame history into.
pub const MAX_CODES: usize = 256;

/// Code values per frame of a streaming image (its layer 0's outputs); 0 for a dense image.
/// Always 0 without the `streaming` feature (such a build's reader refuses streaming images).
pub fn code_len<S: WeightStore>(view: &PolicyView<S>) -> usize {
    if !cfg!(feature = "streaming") {
        return 0;
    }
    match (view.meta().layout, view.layer(0)) {
        (ActorLayout::Streaming, Some(l)) => l.desc.outputs as usize,
        _ => 0,
    }
}

/// Encodes `frame` by the image's frame encoder into `code` (its first [`code_len`] bytes;
/// a shorter slot gets only what fits). Nothing happens for a dense image.
pub fn encode<S: WeightStore>(view: &PolicyView<S>, frame: &[i8], code: &mut [i8]) {
    if view.meta().layout != ActorLayout::Streaming {
        return;
    }
    if let Some(layer) = view.layer(0) {
        run_layer(view.store(), &layer, (frame, &[]), code);
    }
}

/// Writes the code of the all-zero frame into every `code_len`-byte slot of `ring`: what
/// the empty history is, in codes.
#[inline(never)]
pub fn fill_with_zero_frame_code<S: WeightStore>(view: &PolicyView<S>, ring: &mut [i8]) {
    let code = code_len(view);
    let frame_len = view.meta().obs.frame_len();
    let zero = [0i8; MAX_FRAME];
    let (Some(frame), Some(first)) = (zero.get(..frame_len), ring.get_mut(..code)) else {
        return;
    };
    encode(view, frame, first);
    // Every later byte copies the one a code earlier (no chunking: no zero-size panic path).
    for i in code..ring.len() {
        if let Some(&v) = ring.get(i - code) {
            if let Some(d) = ring.get_mut(i) {
                *d = v;
            }
        }
    }
}

/// The layers over the codes (layer 1 on) on `codes`, the η codes oldest first as two
/// slices that concatenate: the action of a control step.
#[inline(always)]
pub fn forward_codes<S: WeightStore, const W: usize>(
    view: &PolicyView<S>,
    codes: (&[i8], &[i8]),
    scratch: &mut Scratch<W>,
) -> ActionQ {
    forward_from(view, 1, codes, scratch)
}

/// A streaming image's action on a frame history (oldest first, two slices): every frame
/// encoded, then [`forward_codes`]. The reference the robot's incremental path matches; a
/// history of more than [`MAX_CODES`] code bytes or frames over [`MAX_FRAME`] gets the
/// zero action.
#[inline(never)]
pub fn forward_history<S: WeightStore, const W: usize>(
    view: &PolicyView<S>,
    (older, newer): (&[i8], &[i8]),
    scratch: &mut Scratch<W>,
) -> ActionQ {
    let code = code_len(view);
    let frame_len = view.meta().obs.frame_len();
    let frames = view.meta().obs.history as usize;
    let mut codes = [0i8; MAX_CODES];
    let mut frame = [0i8; MAX_FRAME];
    let used = code.saturating_mul(frames);
    if code == 0 || frame_len > MAX_FRAME || used > MAX_CODES {
        return ActionQ::default();
    }
    let mut elements = older.iter().chain(newer);
    let mut at = 0;
    while at < used {
        for v in frame.iter_mut().take(frame_len) {
            *v = elements.next().copied().unwrap_or(0);
        }
        let (Some(f), Some(slot)) = (frame.get(..frame_len), codes.get_mut(at..at + code)) else {
            break;
        };
        encode(view, f, slot);
        at += code;
    }
    forward_codes(view, (codes.get(..used).unwrap_or(&[]), &[]), scratch)
}
