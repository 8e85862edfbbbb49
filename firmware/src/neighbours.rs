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
    /// kilo_ticks when last heard.
    pub heard: u32,
}

/// At most `N` neighbours, one entry per sender id.
///
/// Invariants: ids are unique; `len() <= N`. When full, a new sender replaces the entry heard
/// longest ago, so the table never refuses news and never panics.
#[derive(Debug, Clone, Default)]
pub struct NeighbourTable<const N: usize> {
    entries: heapless::Vec<Neighbour, N>,
}

impl<const N: usize> NeighbourTable<N> {
    /// An empty table.
    pub const fn new() -> Self {
        NeighbourTable {
            entries: heapless::Vec::new(),
        }
    }

    /// Records a message from `id` heard at `now`.
    pub fn record(&mut self, id: u16, distance_mm: u16, flags: u8, now: u32) {
        let fresh = Neighbour {
            id,
            distance_mm,
            flags,
            heard: now,
        };
        if let Some(e) = self.entries.iter_mut().find(|e| e.id == id) {
            *e = fresh;
        } else if let Err(fresh) = self.entries.push(fresh) {
            let stalest = self
                .entries
                .iter_mut()
                .max_by_key(|e| now.wrapping_sub(e.heard));
            if let Some(slot) = stalest {
                *slot = fresh;
            }
        }
    }

    /// Drops entries not heard for more than `max_age` ticks (wrapping-safe).
    pub fn expire(&mut self, now: u32, max_age: u32) {
        self.entries
            .retain(|e| now.wrapping_sub(e.heard) <= max_age);
    }

    /// Current entries, in no particular order.
    pub fn iter(&self) -> core::slice::Iter<'_, Neighbour> {
        self.entries.iter()
    }

    /// Entries held.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Forgets everyone.
    pub fn clear(&mut self) {
        self.entries.clear();
    }
}
