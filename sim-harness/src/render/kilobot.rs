//! Rendering an episode of the Kilobot world: every robot is the unchanged firmware, the world
//! advances tick by tick exactly as [`kilobot::eval::run_episode`] does (episode 0 of the seed,
//! so the pictures are the first episode `sim-harness run` scores), and a frame is taken at each
//! scheduled swarm control step, in mm: the arena (walls or torus), 33 mm bodies to scale, the
//! comm radius and edge band of the image's unit bridge, and the beacon.
//!
//! A swarm control step `s` is complete once every robot has started step `s + 1` (robots start
//! with a jitter and their schedules differ in length); like the evaluator, the frame shows the
//! state the firmware acted on at that tick.

use super::scene::{Mark, Scene, Tint};
use super::{FrameStats, Recorder, RenderError, RenderOptions};
use crate::kilobot::config::{Boundary, Units, BODY_RADIUS_MM};
use crate::kilobot::eval::{check_image, tick_cap};
use crate::kilobot::world::{image_obs, EDGE_BAND_UNITS};
use crate::kilobot::{self, SharedImage, World};
use crate::paper::TaskKind;
use crate::rng::stream;
use rand_core::RngCore;

/// Drawn radius of a point-emitter beacon (when the beacon is not a body), mm.
pub(super) const POINT_BEACON_MM: f64 = 8.0;

/// The world's valid edges as segments (second end at the nearest image on a torus) and the
/// count, with the world's own distance test ([`World::edges`]).
pub fn edge_segments(world: &World) -> Vec<[(f64, f64); 2]> {
    let (lo, hi) = EDGE_BAND_UNITS;
    let robots = world.robots();
    let mut out = Vec::new();
    for i in 0..robots.len() {
        for j in i + 1..robots.len() {
            if (lo..=hi).contains(&world.distance_units(i, j)) {
                let a = robots[i].pose.pos;
                let b = a + world.arena().delta(a, robots[j].pose.pos);
                out.push([(a.x, a.y), (b.x, b.y)]);
            }
        }
    }
    out
}

/// What a frame needs besides the world.
#[derive(Clone, Copy)]
struct Look {
    units: Units,
    comm_mm: f64,
    agents: usize,
    beacon_body: bool,
    seed: u64,
}

fn scene(world: &World, look: &Look, step: usize) -> (Scene, FrameStats) {
    let Look {
        units,
        comm_mm,
        agents,
        beacon_body,
        seed,
    } = *look;
    let graph = world.task() == TaskKind::Graph;
    let edges = edge_segments(world);
    let truth = world.localized_truth();
    let localized = truth.iter().filter(|&&l| l).count();
    let robots = world
        .robots()
        .iter()
        .zip(truth)
        .map(|(r, &l)| Mark {
            pos: (r.pose.pos.x, r.pose.pos.y),
            heading: r.pose.heading,
            tint: match (graph, l) {
                (true, _) => Tint::Agent,
                (false, true) => Tint::Found,
                (false, false) => Tint::Searching,
            },
        })
        .collect();
    let arena = world.arena();
    let torus = arena.boundary == Boundary::Torus;
    let seconds = world.now() as f64 / kilobot::TICKS_PER_SECOND;
    let counts = if graph {
        format!("edges: {}", edges.len())
    } else {
        format!("localized: {localized}/{agents}")
    };
    // The open table has no edge: the frame holds the start square and every robot.
    let (lo, hi) = match arena.boundary {
        Boundary::Open => world
            .robots()
            .iter()
            .fold((0.0_f64, arena.side_mm), |(lo, hi), r| {
                let p = r.pose.pos;
                let m = BODY_RADIUS_MM * 2.0;
                (lo.min(p.x - m).min(p.y - m), hi.max(p.x + m).max(p.y + m))
            }),
        Boundary::Walls | Boundary::Torus => (0.0, arena.side_mm),
    };
    let s = Scene {
        lo,
        hi,
        torus,
        walls: arena.boundary == Boundary::Walls,
        unit: "mm",
        comm_radius: comm_mm,
        band: graph.then(|| {
            (
                units.to_mm(EDGE_BAND_UNITS.0),
                units.to_mm(EDGE_BAND_UNITS.1),
            )
        }),
        body_radius: BODY_RADIUS_MM,
        arrow_len: BODY_RADIUS_MM * 1.7,
        robots,
        edges: if graph { edges.clone() } else { Vec::new() },
        links: Vec::new(),
        target: world.beacon().map(|b| {
            let r = if beacon_body {
                BODY_RADIUS_MM
            } else {
                POINT_BEACON_MM
            };
            ((b.pos.x, b.pos.y), r)
        }),
        title: format!(
            "Kilobot {} {:.0} mm, {}, {agents} robots, seed {seed}",
            arena.boundary.name(),
            arena.side_mm,
            if graph { "graph" } else { "localization" },
        ),
        status: format!("step {step}  ({seconds:.1} s)   {counts}"),
        note: None,
    };
    let stats = FrameStats {
        step,
        edges: edges.len(),
        localized: (!graph).then_some(localized),
    };
    (s, stats)
}

/// Runs the episode and records its scheduled frames; returns the control steps rendered
/// (all of them unless the tick cap truncated the episode, whose last state then repeats).
pub fn run(
    bytes: &[u8],
    opts: &RenderOptions,
    rec: &mut Recorder,
    on_step: &mut dyn FnMut(),
) -> Result<usize, RenderError> {
    check_image(bytes, opts.task).map_err(|e| RenderError::Input(e.to_string()))?;
    let mut config = opts.kilobot;
    if let Some(steps) = opts.steps {
        config.episode_steps = u32::try_from(steps)
            .map_err(|_| RenderError::Input(format!("{steps} steps is too many")))?;
    }
    let steps = config.episode_steps as usize;
    rec.schedule(steps);
    let image = SharedImage::new(bytes);
    let episode_seed = stream(opts.seed, 0).next_u64();
    let mut world = World::new(&image, &config, opts.task, opts.agents, episode_seed)
        .map_err(|e| RenderError::Input(e.to_string()))?;
    let look = Look {
        units: world.units(),
        comm_mm: image_obs(bytes, opts.task).comm_radius_mm as f64,
        agents: opts.agents,
        beacon_body: config.beacon.is_body,
        seed: opts.seed,
    };
    if rec.wants(0) {
        let (s, st) = scene(&world, &look, 0);
        rec.record(&s, st)?;
    }
    let cap = tick_cap(&config);
    let mut done = 0usize;
    while done < steps && world.now() < cap {
        world.step_firmware();
        let completed = world
            .robots()
            .iter()
            .map(|r| r.firmware.controller.control_steps().saturating_sub(1))
            .min()
            .unwrap_or(0) as usize;
        while done < completed.min(steps) {
            done += 1;
            on_step();
            if rec.wants(done) {
                let (s, st) = scene(&world, &look, done);
                rec.record(&s, st)?;
            }
        }
        world.step_physics();
    }
    // Truncated by the tick cap: the remaining steps show the last state.
    while done < steps {
        done += 1;
        on_step();
        if rec.wants(done) {
            let (s, st) = scene(&world, &look, done);
            rec.record(&s, st)?;
        }
    }
    Ok(steps)
}
