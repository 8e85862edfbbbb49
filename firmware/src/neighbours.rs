//! The neighbour table: the latest distance heard from each sender, aged out.

/// One neighbour as last heard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Neighbour {
    /// Sender id.
    pub id: u16,
    /// Latest distance estimate, mm centre to centre (what kilolib's `estimate_distance` gives).
    pub distance_mm: u16,
    /// Latest `message::FLAG_*` bits.
    pub flags: u8,
    /// kilo_ticks when last heard, modulo 2^16. Ages are taken wrapping in 16 bits, which is
    /// exact for ages below 65536 ticks (about 35 minutes at 31 ticks/s): far beyond any
    /// useful `max_age` (default 48), and the controller expires entries at every control step
    /// (at most a few hundred ticks apart), so no entry lives long enough to alias.
    pub heard: u16,
}

impl Neighbour {
    const NONE: Neighbour = Neighbour {
        id: 0,
        distance_mm: 0,
        flags: 0,
        heard: 0,
    };
}

/// At most `N` neighbours (`N <= 255`), one entry per sender id.
///
/// Invariants: ids are unique; `len() <= N`; `entries[..len]` are the live entries. When
/// full, a new sender replaces the entry heard longest ago, so the table never refuses news
/// and never panics. A new table is all zero bytes (a `static` of it lands in `.bss`).
#[derive(Debug, Clone)]
pub struct NeighbourTable<const N: usize> {
    entries: [Neighbour; N],
    len: u8,
}

impl<const N: usize> Default for NeighbourTable<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> NeighbourTable<N> {
    const FITS_U8: () = assert!(N <= u8::MAX as usize, "at most 255 neighbours");

    /// An empty table.
    pub const fn new() -> Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::FITS_U8;
        NeighbourTable {
            entries: [Neighbour::NONE; N],
            len: 0,
        }
    }

    fn live_mut(&mut self) -> &mut [Neighbour] {
        let n = self.len as usize;
        self.entries.get_mut(..n).unwrap_or(&mut [])
    }

    /// Records a message from `id` heard at `now`.
    pub fn record(&mut self, id: u16, distance_mm: u16, flags: u8, now: u32) {
        let now = now as u16;
        let fresh = Neighbour {
            id,
            distance_mm,
            flags,
            heard: now,
        };
        // One pass: update the entry with this id, else note the stalest (the last of equal
        // ages, as `max_by_key` picks) for when the table is full.
        let mut stalest_at = 0usize;
        let mut stalest = 0u16;
        for (i, e) in self.live_mut().iter_mut().enumerate() {
            if e.id == id {
                *e = fresh;
                return;
            }
            let age = now.wrapping_sub(e.heard);
            if age >= stalest {
                stalest = age;
                stalest_at = i;
            }
        }
        let len = self.len as usize;
        let at = if len < N {
            self.len += 1;
            len
        } else {
            stalest_at
        };
        if let Some(e) = self.entries.get_mut(at) {
            *e = fresh;
        }
    }

    /// Drops entries not heard for more than `max_age` ticks (wrapping-safe; ages over 65535
    /// ticks saturate `max_age` to 65535, see [`Neighbour::heard`]). Keeps the order.
    pub fn expire(&mut self, now: u32, max_age: u32) {
        let now = now as u16;
        let max_age = max_age.min(u16::MAX as u32) as u16;
        let mut kept = 0u8;
        let len = self.len as usize;
        for i in 0..len {
            let Some(&e) = self.entries.get(i) else {
                break;
            };
            if now.wrapping_sub(e.heard) <= max_age {
                if let Some(d) = self.entries.get_mut(kept as usize) {
                    *d = e;
                }
                kept += 1;
            }
        }
        self.len = kept;
    }

    /// Current entries, in no particular order.
    pub fn iter(&self) -> core::slice::Iter<'_, Neighbour> {
        self.entries.get(..self.len as usize).unwrap_or(&[]).iter()
    }

    /// Entries held.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets everyone.
    pub fn clear(&mut self) {
        self.len = 0;
    }
}
