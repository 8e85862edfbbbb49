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

use crate::history::History;
use crate::inference::{forward_layers, run_layer, ActionQ, Scratch, WeightStore};
use policy_format::{ActorLayout, PolicyView};

/// The longest frame [`forward_history`] encodes (3 task features, 21 bins, 2 action
/// features, with room): it builds each frame on the stack.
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

/// Writes the code of the all-zero frame into every slot of `history`, just reset (all
/// zeros, the bytes past the ring too): what the empty history is, in codes. Each slot is
/// encoded in turn from the zeros past the ring, so the ring ends where it began.
pub fn fill_with_zero_frame_code<S: WeightStore, const CAP: usize>(
    view: &PolicyView<S>,
    history: &mut History<CAP>,
) {
    let frame_len = view.meta().obs.frame_len();
    for _ in 0..history.frames() {
        let (next, spare) = history.next_and_spare_mut();
        encode(view, spare.get(..frame_len).unwrap_or(&[]), next);
        history.advance();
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
    forward_layers(view, 1, codes, scratch)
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
