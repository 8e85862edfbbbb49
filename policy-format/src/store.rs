//! Where image bytes live. On the host that is a `&[u8]`; on the robot it is program memory,
//! which the CPU cannot read with ordinary loads, so everything that reads an image goes
//! through this trait.

/// Read-only byte storage holding one image.
///
/// Implementations must not panic: a read outside `0..len()` fills `out` with zeros (callers in
/// this crate never ask for one, but a wrong length from a corrupt header must stay harmless).
pub trait ImageStore {
    /// Bytes stored.
    fn len(&self) -> usize;

    /// True when no bytes are stored.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Copies `out.len()` bytes starting at `offset` into `out`.
    fn read(&self, offset: usize, out: &mut [u8]);

    /// One byte at `offset` (0 when out of range).
    fn byte(&self, offset: usize) -> u8 {
        let mut b = [0u8];
        self.read(offset, &mut b);
        b[0]
    }
}

impl ImageStore for &[u8] {
    fn len(&self) -> usize {
        <[u8]>::len(self)
    }

    fn read(&self, offset: usize, out: &mut [u8]) {
        let end = offset.saturating_add(out.len());
        match self.get(offset..end) {
            Some(src) => out.copy_from_slice(src),
            None => out.fill(0),
        }
    }

    fn byte(&self, offset: usize) -> u8 {
        self.get(offset).copied().unwrap_or(0)
    }
}

impl<S: ImageStore + ?Sized> ImageStore for &S {
    fn len(&self) -> usize {
        (**self).len()
    }
    fn read(&self, offset: usize, out: &mut [u8]) {
        (**self).read(offset, out)
    }
    fn byte(&self, offset: usize) -> u8 {
        (**self).byte(offset)
    }
}
