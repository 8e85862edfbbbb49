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
