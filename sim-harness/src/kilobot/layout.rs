//! Where a Kilobot world's robots (and beacon) start: the [`Layout`] a world is built from,
//! and the seeded random start the evaluations use.
//!
//! Random placement is rejection sampling against the bodies placed so far, looked up in a
//! grid of body-sized cells ([`PointGrid`]) so a 10,000-robot start costs linear time; it
//! draws exactly what the all-pairs check drew (a candidate is refused when it overlaps any
//! placed body, whichever one).

use super::arena::{Arena, Point};
use super::config::{KilobotConfig, BODY_DIAMETER_MM, BODY_RADIUS_MM};
use super::motion::Pose;
use super::neighbors::PointGrid;
use crate::rng::{stream, unit_f32};
use policy_format::TaskKind;

/// Tries per body when placing a swarm at random.
const PLACEMENT_TRIES: usize = 20_000;
/// The placement generator's stream of a world seed.
const STREAM_PLACEMENT: u64 = 1;

/// Where things start.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Robot poses.
    pub robots: Vec<Pose>,
    /// Beacon position (localization).
    pub beacon: Option<Point>,
}

/// Why a world could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldError {
    /// No robots asked for.
    NoRobots,
    /// Random placement failed: the arena is too small for the swarm.
    ArenaTooSmall {
        /// Robots asked for.
        robots: usize,
        /// Arena side, mm.
        side_mm: f64,
    },
}

impl core::fmt::Display for WorldError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            WorldError::NoRobots => write!(f, "a world needs at least one robot"),
            WorldError::ArenaTooSmall { robots, side_mm } => write!(
                f,
                "cannot place {robots} robots without overlap in a {side_mm:.0} mm arena"
            ),
        }
    }
}

impl std::error::Error for WorldError {}

/// Random non-overlapping start: the beacon first (localization), then each robot by
/// rejection sampling; headings uniform.
pub fn random_layout(
    arena: &Arena,
    task: TaskKind,
    agents: usize,
    config: &KilobotConfig,
    seed: u64,
) -> Result<Layout, WorldError> {
    if agents == 0 {
        return Err(WorldError::NoRobots);
    }
    let mut rng = stream(seed, STREAM_PLACEMENT);
    let too_small = WorldError::ArenaTooSmall {
        robots: agents,
        side_mm: arena.side_mm,
    };
    let beacon = match task {
        TaskKind::Localization => Some(arena.random_point(BODY_RADIUS_MM, &mut rng)),
        TaskKind::Graph => None,
    };
    let mut placed: Vec<Point> = beacon
        .filter(|_| config.beacon.is_body)
        .into_iter()
        .collect();
    let mut grid = PointGrid::new(arena, BODY_DIAMETER_MM + 1.0, agents + 1);
    for (i, p) in placed.iter().enumerate() {
        grid.insert(i as u32, *p);
    }
    let mut robots = Vec::with_capacity(agents);
    for _ in 0..agents {
        let pos = (0..PLACEMENT_TRIES)
            .map(|_| arena.random_point(BODY_RADIUS_MM, &mut rng))
            .find(|p| {
                let mut free = true;
                grid.around(*p, |q| {
                    free &= arena.distance(*p, placed[q as usize]) >= BODY_DIAMETER_MM;
                });
                free
            })
            .ok_or(too_small.clone())?;
        grid.insert(placed.len() as u32, pos);
        placed.push(pos);
        let heading = (unit_f32(&mut rng) as f64 * 2.0 - 1.0) * core::f64::consts::PI;
        robots.push(Pose { pos, heading });
    }
    Ok(Layout { robots, beacon })
}

/// Robots per 350 mm × 350 mm in the paper's swarms (8 robots in the 20 u arena).
pub const PAPER_DENSITY: f64 = 8.0;

/// The arena side (mm) that holds `robots` at `per_square` robots per 350 mm × 350 mm.
pub fn side_for_density(robots: usize, per_square: f64) -> f64 {
    350.0 * (robots as f64 / per_square.max(1e-9)).sqrt()
}

/// A hexagonal block as labs place swarms: rows `spacing_mm` apart centre to centre (33 mm
/// is touching), alternate rows offset by half a spacing, as square as the count allows,
/// centred in the arena; headings uniform from `seed`. Localization's beacon sits at the
/// arena's centre-left, clear of the block where the arena allows.
pub fn hex_layout(
    arena: &Arena,
    task: TaskKind,
    robots: usize,
    spacing_mm: f64,
    seed: u64,
) -> Result<Layout, WorldError> {
    if robots == 0 {
        return Err(WorldError::NoRobots);
    }
    let too_small = WorldError::ArenaTooSmall {
        robots,
        side_mm: arena.side_mm,
    };
    if spacing_mm.is_nan() || spacing_mm < BODY_DIAMETER_MM {
        return Err(too_small);
    }
    let row_pitch = spacing_mm * 3f64.sqrt() / 2.0;
    let cols = ((robots as f64 * 3f64.sqrt() / 2.0).sqrt().ceil() as usize).max(1);
    let rows = robots.div_ceil(cols);
    let width = (cols as f64 - 1.0 + if rows > 1 { 0.5 } else { 0.0 }) * spacing_mm;
    let height = (rows as f64 - 1.0) * row_pitch;
    let origin = Point::new(
        (arena.side_mm - width) / 2.0,
        (arena.side_mm - height) / 2.0,
    );
    let mut rng = stream(seed, STREAM_PLACEMENT);
    let mut poses = Vec::with_capacity(robots);
    for k in 0..robots {
        let (row, col) = (k / cols, k % cols);
        let shift = if row % 2 == 1 { spacing_mm / 2.0 } else { 0.0 };
        let pos = origin + Point::new(col as f64 * spacing_mm + shift, row as f64 * row_pitch);
        if !inside(arena, pos) {
            return Err(too_small);
        }
        let heading = (unit_f32(&mut rng) as f64 * 2.0 - 1.0) * core::f64::consts::PI;
        poses.push(Pose { pos, heading });
    }
    let beacon = (task == TaskKind::Localization)
        .then(|| Point::new((origin.x / 2.0).max(BODY_RADIUS_MM), arena.side_mm / 2.0));
    Ok(Layout {
        robots: poses,
        beacon,
    })
}

/// Whether a body centred at `p` lies inside the arena (walls and the open table's start
/// square: fully; torus: its centre in `0..side`).
pub fn inside(arena: &Arena, p: Point) -> bool {
    let side = arena.side_mm;
    let (lo, hi) = match arena.boundary {
        super::config::Boundary::Walls | super::config::Boundary::Open => {
            (BODY_RADIUS_MM - 1e-9, side - BODY_RADIUS_MM + 1e-9)
        }
        super::config::Boundary::Torus => (0.0, side),
    };
    p.x.is_finite() && p.y.is_finite() && p.x >= lo && p.y >= lo && p.x <= hi && p.y <= hi
}
