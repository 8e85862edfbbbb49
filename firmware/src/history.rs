//! The history ring: the last η frames, oldest first, as the network's input (for a streaming
//! actor, the last η frames' codes: see [`crate::streaming`]).

use policy_format::FormatError;

/// η frames of `frame_len` int8 in a fixed `CAP`-byte buffer.
///
/// Invariants: `frame_len * frames <= CAP`; `head < frames` is the slot the next frame
/// overwrites, which is also the oldest frame. Slots never written hold zeros, which is what
/// the network sees at the start of an episode (the trainer uses this same code).
#[derive(Debug, Clone)]
pub struct History<const CAP: usize> {
    buf: [i8; CAP],
    frame_len: usize,
    frames: usize,
    head: usize,
}

impl<const CAP: usize> History<CAP> {
    /// An all-zero history of `frames` frames of `frame_len`, or `CapacityExceeded`.
    pub fn new(frame_len: usize, frames: usize) -> Result<Self, FormatError> {
        let mut h = Self::empty();
        h.reset(frame_len, frames)?;
        Ok(h)
    }

    /// A history of no frames (all zero bytes, so a `static` holding it lands in `.bss`), for
    /// building in place (`static` on the robot) and [`reset`](Self::reset)ting later.
    pub const fn empty() -> Self {
        History {
            buf: [0; CAP],
            frame_len: 0,
            frames: 0,
            head: 0,
        }
    }

    /// Reshapes to `frames` frames of `frame_len`, all zero, in place; on `CapacityExceeded`
    /// the history is left as it was.
    pub fn reset(&mut self, frame_len: usize, frames: usize) -> Result<(), FormatError> {
        let needed = frame_len.saturating_mul(frames);
        if needed > CAP || frames == 0 || frame_len == 0 {
            return Err(FormatError::CapacityExceeded {
                what: policy_format::Limit::HistoryBytes,
                needed: needed as u32,
                capacity: CAP as u32,
            });
        }
        self.frame_len = frame_len;
        self.frames = frames;
        self.clear();
        Ok(())
    }

    /// Elements per frame.
    pub fn frame_len(&self) -> usize {
        self.frame_len
    }

    /// Frames held (η).
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Elements of the whole history (the network input length).
    pub fn len(&self) -> usize {
        self.frame_len * self.frames
    }

    /// True for a zero-length history (only [`History::empty`], before a `reset`).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Overwrites the oldest frame with `frame` (shorter input is zero-padded, longer cut).
    pub fn push(&mut self, frame: &[i8]) {
        let slot = self.next_frame_mut();
        slot.fill(0);
        // zip, not copy_from_slice: no length-mismatch panic path on the robot.
        for (d, &s) in slot.iter_mut().zip(frame) {
            *d = s;
        }
        self.advance();
    }

    /// The slot the next frame goes into (the oldest frame), to be filled in place and then
    /// made the newest by [`advance`](Self::advance).
    pub fn next_frame_mut(&mut self) -> &mut [i8] {
        let start = self.head * self.frame_len;
        self.buf
            .get_mut(start..start + self.frame_len)
            .unwrap_or(&mut [])
    }

    /// Makes the slot [`next_frame_mut`](Self::next_frame_mut) returned the newest frame.
    pub fn advance(&mut self) {
        // No `%`: a division would link a divide-by-zero panic path on the robot.
        self.head = if self.head + 1 >= self.frames {
            0
        } else {
            self.head + 1
        };
    }

    /// The history oldest-first as two slices (their concatenation is the network input).
    pub fn as_slices(&self) -> (&[i8], &[i8]) {
        let used = &self.buf[..self.len().min(CAP)];
        let split = (self.head * self.frame_len).min(used.len());
        let (newer, older) = used.split_at(split);
        (older, newer)
    }

    /// Copies the history oldest-first into `out` (host side: replay, batching).
    pub fn copy_to(&self, out: &mut [i8]) {
        let (a, b) = self.as_slices();
        let n = a.len().min(out.len());
        out[..n].copy_from_slice(&a[..n]);
        let m = b.len().min(out.len() - n);
        out[n..n + m].copy_from_slice(&b[..m]);
    }

    /// The newest frame.
    pub fn newest(&self) -> &[i8] {
        let slot = if self.head == 0 {
            self.frames.saturating_sub(1)
        } else {
            self.head - 1
        };
        let start = slot * self.frame_len;
        self.buf.get(start..start + self.frame_len).unwrap_or(&[])
    }

    /// The buffer past the ring (`CAP - len()` bytes): a streaming actor builds its newest
    /// frame there, beside the codes, so it needs no buffer of its own.
    pub fn spare(&self) -> &[i8] {
        self.buf.get(self.len()..).unwrap_or(&[])
    }

    /// The slot the next entry goes into and the spare bytes past the ring, both writable.
    pub fn next_and_spare_mut(&mut self) -> (&mut [i8], &mut [i8]) {
        let (start, len) = (self.head * self.frame_len, self.len().min(CAP));
        let (ring, spare) = self.buf.split_at_mut(len);
        let next = ring
            .get_mut(start..start + self.frame_len)
            .unwrap_or(&mut []);
        (next, spare)
    }

    /// Back to all zeros.
    pub fn clear(&mut self) {
        self.buf.fill(0);
        self.head = 0;
    }
}
