//! Large-swarm starts for a [`Scenario`]: a seeded random layout at a given density, a
//! hexagonal block as labs place Kilobots, and positions from a CSV file
//! ([`crate::kilobot::layout_csv`] for the format).

use super::scenario::Scenario;
use crate::kilobot::world::image_obs;
use crate::kilobot::{read_layout_csv, side_for_density, Arena, LayoutFileError, Units};
use std::path::Path;

impl Scenario {
    /// `n` robots at a seeded random layout in a walled box sized for `per_square` robots per
    /// 350 mm × 350 mm (the paper's density is [`crate::kilobot::PAPER_DENSITY`]).
    pub fn robots_at_density(self, n: usize, per_square: f64) -> Self {
        self.in_box(side_for_density(n, per_square)).robots(n)
    }

    /// `n` robots in a hexagonal block, `spacing_mm` centre to centre (33 mm: touching),
    /// centred in the arena as it is set when the scenario runs; headings from the seed.
    pub fn hex_block(mut self, n: usize, spacing_mm: f64) -> Self {
        self = self.robots(n);
        self.hex_spacing = Some(spacing_mm);
        self
    }

    /// The robots (and a `beacon` line's beacon) from a positions CSV file, checked against
    /// the arena as set so far (set the arena first). Refused with the file and line of the
    /// first bad entry.
    pub fn positions_csv(mut self, path: impl AsRef<Path>) -> Result<Self, LayoutFileError> {
        let units = Units::from_obs(&image_obs(&[], self.task));
        let arena = Arena {
            boundary: self.config.arena.boundary,
            side_mm: self.config.arena.side_for(self.task, &units, self.robots),
        };
        let layout = read_layout_csv(path.as_ref(), &arena)?;
        self.robots = layout.robots.len();
        self.poses = Some(layout.robots);
        self.hex_spacing = None;
        if layout.beacon.is_some() {
            self.beacon = layout.beacon;
        }
        Ok(self)
    }
}
