//! The Kilobot world: M firmware robots (and, for localization, a target beacon) in an arena,
//! advanced one kilo_tick at a time.
//!
//! Each tick: (1) the IR channel runs and hands receptions to the firmware
//! (`Robot::on_message`), (2) every robot's firmware runs one main-loop pass
//! (`Robot::tick`), (3) the motor model moves each body by its duties, (4) collisions are
//! resolved and walls applied, (5) ground truth (the paper's localization bit) is updated.
//! [`World::tick`] does all five; [`World::step_firmware`] and [`World::step_physics`] split it
//! so an observer can sample the state the firmware acted on.

use super::actor::{Baseline, FloatActor, StandIn};
use super::arena::{Arena, Body, Point};
use super::calibrate::run_calibration;
use super::channel::{Channel, ChannelStats, Node};
use super::config::{KilobotConfig, Units, BEACON_ID, BODY_DIAMETER_MM};
use super::external::{ExternalFirmware, ExternalStats, Externals};
use super::hal::{SharedImage, SimFirmware, SimHal};
pub use super::layout::{random_layout, Layout, WorldError};
use super::motion::{MotorState, Pose, RobotTraits};
use super::neighbors::Neighbors;
use super::pairs::{neighbor_reach, NEIGHBOR_SKIN_MM};
pub use super::threads::StepTimes;
use crate::rng::{stream, WorldRng};
use firmware::calibration::Outcome;
use firmware::message::{KiloMessage, Payload, FLAG_TARGET_BEACON};
use firmware::motion::StoredRates;
use firmware::{ControllerConfig, MotorCommand};
use policy_format::{ObservationSpec, PolicyView, TaskKind};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// Fewest robots a thread takes at a time (smaller shares cost more to hand out than to run).
const PAR_MIN_ROBOTS: usize = 64;
/// Generator streams of a world (robots add their index; placement is stream 1).
const STREAM_CHANNEL: u64 = 2;
const STREAM_TRAITS: u64 = 3;
const STREAM_MOTION: u64 = 1_000;
const STREAM_HAL: u64 = 100_000;
const STREAM_BASELINE: u64 = 4;
const STREAM_CALIBRATION: u64 = 200_000;

/// The seed of robot `i`'s calibration scene.
fn stream_seed(seed: u64, i: usize) -> u64 {
    use rand_core::RngCore;
    stream(seed, STREAM_CALIBRATION + i as u64).next_u64()
}

/// The paper's edge band in world units: a pair at distance in `[1.5, 3]` is an edge.
pub const EDGE_BAND_UNITS: (f64, f64) = (1.5, 3.0);

/// One simulated robot: the unchanged firmware over its HAL, plus its body.
pub struct SimRobot {
    /// Firmware and HAL, boxed: the firmware's buffers are kilobytes, and keeping them out of
    /// line keeps the bodies the physics sweeps over packed together (a 10,000-robot world
    /// would otherwise miss the cache and TLB on every robot of every pass).
    pub firmware: Box<SimFirmware>,
    /// Body pose.
    pub pose: Pose,
    /// Motor differences from the nominal robot.
    pub traits: RobotTraits,
    /// The last motor command the firmware returned.
    pub command: MotorCommand,
    motors: MotorState,
    rng: WorldRng,
    pub(super) on_wall: bool,
}

/// The localization target: a fixed emitter of `FLAG_TARGET_BEACON` messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beacon {
    /// Position, mm.
    pub pos: Point,
    /// What it broadcasts.
    pub message: KiloMessage,
}

/// The world.
pub struct World {
    pub(super) config: KilobotConfig,
    pub(super) task: TaskKind,
    pub(super) units: Units,
    pub(super) obs: ObservationSpec,
    pub(super) arena: Arena,
    pub(super) robots: Vec<SimRobot>,
    pub(super) beacon: Option<Beacon>,
    pub(super) channel: Channel,
    pub(super) now: u32,
    /// Body pairs `(i, j)`, `i < j`, in contact after the last tick, ascending.
    pub(super) touching: Vec<(u32, u32)>,
    pub(super) touching_next: Vec<(u32, u32)>,
    pub(super) collisions: u64,
    pub(super) wall_contacts: u64,
    pub(super) max_overlap_mm: f64,
    pub(super) localized: Vec<bool>,
    pub(super) nodes: Vec<Node>,
    pub(super) bodies: Vec<Body>,
    /// Robots, then the beacon: who is near whom (the channel, collisions, contacts, edges).
    pub(super) neighbors: Neighbors,
    pub(super) points: Vec<Point>,
    /// Whether the index is known to hold for the robots where they are (false once
    /// [`World::robots_mut`] handed them out).
    pub(super) index_fresh: bool,
    pub(super) externals: Externals,
    /// What acts in the int8 network's place, if anything (a float network or a baseline).
    pub(super) stand_in: Option<StandIn>,
    seed: u64,
    /// Threads over robots for the firmware and motor steps (`None`: this thread).
    pub(super) pool: Option<Arc<rayon::ThreadPool>>,
    pub(super) step_times: Option<StepTimes>,
}

/// The observation spec of an image, or the paper's when the image does not parse (a faulted
/// robot still needs a world to sit in).
pub fn image_obs(image: &[u8], task: TaskKind) -> ObservationSpec {
    PolicyView::parse(image)
        .map(|v| v.meta().obs)
        .unwrap_or(ObservationSpec::paper(task))
}

impl World {
    /// A world with `agents` robots placed uniformly at random without overlap, random
    /// headings, and (localization) a beacon at a random position; everything from `seed`.
    pub fn new(
        image: &SharedImage,
        config: &KilobotConfig,
        task: TaskKind,
        agents: usize,
        seed: u64,
    ) -> Result<World, WorldError> {
        let units = Units::from_obs(&image_obs(image.bytes(), task));
        let arena = Arena {
            boundary: config.arena.boundary,
            side_mm: config.arena.side_for(task, &units, agents),
        };
        let layout = random_layout(&arena, task, agents, config, seed)?;
        World::with_layout(image, config, task, &layout, seed)
    }

    /// A world with robots at given poses (tests, scripted scenes).
    pub fn with_layout(
        image: &SharedImage,
        config: &KilobotConfig,
        task: TaskKind,
        layout: &Layout,
        seed: u64,
    ) -> Result<World, WorldError> {
        if layout.robots.is_empty() {
            return Err(WorldError::NoRobots);
        }
        let obs = image_obs(image.bytes(), task);
        let units = Units::from_obs(&obs);
        let arena = Arena {
            boundary: config.arena.boundary,
            side_mm: config.arena.side_for(task, &units, layout.robots.len()),
        };
        let mut traits_rng = stream(seed, STREAM_TRAITS);
        let robots: Vec<SimRobot> = layout
            .robots
            .iter()
            .enumerate()
            .map(|(i, pose)| {
                let controller = ControllerConfig {
                    robot_id: i as u16 + 1,
                    ..config.controller
                };
                let stored = config.controller.motion.calibration;
                let mut traits = RobotTraits::draw(&config.motors, &stored, &mut traits_rng);
                if config.motors.self_calibrated {
                    let run = run_calibration(config, &traits, stream_seed(seed, i));
                    traits.stored_rates.turn_deg_s = match run.outcome {
                        Outcome::Measured(rate) => rate,
                        _ => StoredRates::BLANK.turn_deg_s,
                    };
                }
                let mut hal = SimHal::new(stream(seed, STREAM_HAL + i as u64));
                hal.stored_rates = traits.stored_rates;
                let firmware = Box::new(SimFirmware::new(hal, image.clone(), controller));
                SimRobot {
                    firmware,
                    pose: *pose,
                    traits,
                    command: MotorCommand::default(),
                    motors: MotorState::default(),
                    rng: stream(seed, STREAM_MOTION + i as u64),
                    on_wall: false,
                }
            })
            .collect();
        let beacon = match task {
            TaskKind::Localization => layout.beacon.map(|pos| Beacon {
                pos,
                message: KiloMessage::encode(Payload {
                    sender: BEACON_ID,
                    flags: FLAG_TARGET_BEACON,
                }),
            }),
            TaskKind::Graph => None,
        };
        let emitters = robots.len() + beacon.is_some() as usize;
        let bodies = emitters;
        let mut world = World {
            config: *config,
            task,
            units,
            obs,
            arena,
            localized: vec![false; robots.len()],
            robots,
            beacon,
            channel: Channel::new(config.channel, emitters, stream(seed, STREAM_CHANNEL)),
            now: 0,
            touching: Vec::with_capacity(bodies),
            touching_next: Vec::with_capacity(bodies),
            collisions: 0,
            wall_contacts: 0,
            max_overlap_mm: 0.0,
            nodes: Vec::with_capacity(emitters),
            bodies: Vec::with_capacity(bodies),
            neighbors: Neighbors::new(neighbor_reach(config, &units), NEIGHBOR_SKIN_MM)
                .with_close_reach(BODY_DIAMETER_MM + config.collision.contact_margin_mm.max(0.0)),
            points: Vec::with_capacity(emitters),
            index_fresh: false,
            externals: Externals::new(layout.robots.len()),
            stand_in: None,
            seed,
            pool: None,
            step_times: None,
        };
        world.sync_bodies();
        world.refresh_neighbors();
        world.index_fresh = true;
        world.update_truth();
        world.update_contacts(false);
        Ok(world)
    }

    /// One kilo_tick: channel, firmware, motion, collisions, truth.
    pub fn tick(&mut self) {
        self.step_firmware();
        self.step_physics();
    }

    /// Channel and firmware for the current tick (the world does not move).
    pub fn step_firmware(&mut self) {
        let started = self.step_times.map(|_| Instant::now());
        let now = self.now;
        let mut nodes = core::mem::take(&mut self.nodes);
        nodes.clear();
        nodes.extend(self.robots.iter().map(|r| Node {
            pos: r.pose.pos,
            message: r.firmware.hal.outgoing,
            receives: true,
        }));
        if let Some(b) = &self.beacon {
            nodes.push(Node {
                pos: b.pos,
                message: b.message,
                receives: false,
            });
        }
        if !self.index_fresh {
            self.refresh_neighbors();
            self.index_fresh = true;
        }
        let robots = &mut self.robots;
        let externals = &mut self.externals;
        let near = &self.neighbors;
        self.channel
            .tick_among(now, &self.arena, &nodes, near, |rx| {
                let accepted = robots
                    .get_mut(rx.to)
                    .is_some_and(|r| r.firmware.on_message(&rx.message, rx.distance_mm));
                externals.record_rx(rx.to, rx.message, rx.distance_mm, accepted);
                accepted
            });
        self.nodes = nodes;
        let channel_done = started.map(|_| Instant::now());
        if let Some(pool) = self.pool.as_ref().filter(|_| self.runs_plain_firmware()) {
            pool.install(|| {
                self.robots
                    .par_iter_mut()
                    .with_min_len(PAR_MIN_ROBOTS)
                    .for_each(|r| {
                        r.firmware.hal.now = now;
                        r.command = r.firmware.tick();
                    })
            });
            self.add_times(started, channel_done, true);
            return;
        }
        for (i, r) in self.robots.iter_mut().enumerate() {
            r.firmware.hal.now = now;
            r.command = match &mut self.stand_in {
                Some(actor) => {
                    actor.select_robot(i);
                    r.firmware.tick_with(actor)
                }
                None => r.firmware.tick(),
            };
            let hal = &mut r.firmware.hal;
            if let Some((cmd, outgoing)) = self.externals.pass(i, now, &r.command, &hal.outgoing) {
                // The external firmware drives the body and the radio.
                r.command = cmd;
                (hal.left, hal.right, hal.led, hal.outgoing) =
                    (cmd.left, cmd.right, cmd.led, outgoing);
            }
        }
        self.add_times(started, channel_done, true);
    }

    /// Motion, collisions and ground truth for the current tick; then the clock advances.
    pub fn step_physics(&mut self) {
        let started = self.step_times.map(|_| Instant::now());
        let model = self.config.motors;
        let step = |r: &mut SimRobot| {
            let duties = (r.firmware.hal.left, r.firmware.hal.right);
            model.step(&r.traits, &mut r.motors, &mut r.pose, duties, &mut r.rng);
        };
        match &self.pool {
            Some(pool) => pool.install(|| {
                self.robots
                    .par_iter_mut()
                    .with_min_len(PAR_MIN_ROBOTS)
                    .for_each(step)
            }),
            None => self.robots.iter_mut().for_each(step),
        }
        self.sync_bodies();
        self.refresh_neighbors();
        let mut bodies = core::mem::take(&mut self.bodies);
        let res = self.arena.resolve_among(
            &mut bodies,
            BODY_DIAMETER_MM,
            &self.config.collision,
            &mut self.neighbors,
        );
        self.max_overlap_mm = self.max_overlap_mm.max(res.max_overlap_mm);
        for (r, b) in self.robots.iter_mut().zip(&bodies) {
            r.pose.pos = b.pos;
        }
        self.bodies = bodies;
        self.update_contacts(true);
        self.index_fresh = true;
        self.update_truth();
        self.now = self.now.wrapping_add(1);
        self.add_times(started, started, false);
    }

    /// Copies the robots' (and the beacon body's) positions into the collision bodies.
    fn sync_bodies(&mut self) {
        self.bodies.clear();
        self.bodies.extend(self.robots.iter().map(|r| Body {
            pos: r.pose.pos,
            fixed: false,
        }));
        if let Some(b) = self.beacon.filter(|_| self.config.beacon.is_body) {
            self.bodies.push(Body {
                pos: b.pos,
                fixed: true,
            });
        }
    }

    /// kilo_ticks elapsed.
    pub fn now(&self) -> u32 {
        self.now
    }

    /// The task.
    pub fn task(&self) -> TaskKind {
        self.task
    }

    /// The unit bridge in use.
    pub fn units(&self) -> Units {
        self.units
    }

    /// The image's communication radius in mm (the localization bit latches within it).
    pub fn comm_radius_mm(&self) -> f64 {
        self.units.to_mm(self.obs.comm_radius_q8 as f64 / 256.0)
    }

    /// The configuration the world was built with.
    pub fn config(&self) -> &KilobotConfig {
        &self.config
    }

    /// The arena.
    pub fn arena(&self) -> &Arena {
        &self.arena
    }

    /// The robots, in id order (robot `i` has firmware id `i + 1`).
    pub fn robots(&self) -> &[SimRobot] {
        &self.robots
    }

    /// Mutable robots (tests: move bodies, inspect firmware).
    pub fn robots_mut(&mut self) -> &mut [SimRobot] {
        self.index_fresh = false;
        &mut self.robots
    }

    /// The beacon, if any.
    pub fn beacon(&self) -> Option<&Beacon> {
        self.beacon.as_ref()
    }

    /// The channel.
    pub fn channel(&self) -> &Channel {
        &self.channel
    }

    /// The channel, mutable (tests: synchronise senders).
    pub fn channel_mut(&mut self) -> &mut Channel {
        &mut self.channel
    }

    /// Message counters so far.
    pub fn channel_stats(&self) -> ChannelStats {
        *self.channel.stats()
    }

    /// Pairs (robots and beacon body) that started touching so far.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Times a robot started touching a wall so far.
    pub fn wall_contacts(&self) -> u64 {
        self.wall_contacts
    }

    /// Largest overlap left after any tick's resolution, mm.
    pub fn max_overlap_mm(&self) -> f64 {
        self.max_overlap_mm
    }

    /// Distance between robots `i` and `j` in world units.
    pub fn distance_units(&self, i: usize, j: usize) -> f64 {
        let (a, b) = (self.robots[i].pose.pos, self.robots[j].pose.pos);
        self.units.to_units(self.arena.distance(a, b))
    }

    /// The paper's localization bits (latched once the target was within the comm radius).
    pub fn localized_truth(&self) -> &[bool] {
        &self.localized
    }

    /// The configuration robot `i`'s firmware runs with (after boot's seeding): what an
    /// external firmware for that robot must be given.
    pub fn robot_config(&self, i: usize) -> Option<ControllerConfig> {
        self.robots.get(i).map(|r| *r.firmware.controller.config())
    }

    /// Runs robot `i` on `ext` from now on, its host firmware as the shadow it is compared
    /// with (see [`super::external`]). Fails if `i` does not exist or `ext` booted into a
    /// different state.
    pub fn attach_external(
        &mut self,
        i: usize,
        ext: Box<dyn ExternalFirmware>,
    ) -> Result<(), String> {
        let outgoing = self
            .robots
            .get(i)
            .map(|r| r.firmware.hal.outgoing)
            .ok_or_else(|| format!("no robot {i}"))?;
        self.externals.attach(i, ext, outgoing)
    }

    /// Every robot's firmware runs `actor` in place of the image's int8 network from now on
    /// (see [`super::actor`]). Refused if the robots have no valid image or `actor` does not
    /// fit it.
    pub fn use_float_actor(&mut self, mlp: policy_format::quant::FloatMlp) -> Result<(), String> {
        let meta = self
            .robots
            .first()
            .and_then(|r| r.firmware.controller.policy())
            .map(|view| view.meta().clone())
            .ok_or("the robots have no valid policy image")?;
        self.stand_in = Some(StandIn::Float(FloatActor::new(mlp, &meta)?));
        Ok(())
    }

    /// Whether the robots run a float actor ([`use_float_actor`](Self::use_float_actor)).
    pub fn runs_float_actor(&self) -> bool {
        matches!(self.stand_in, Some(StandIn::Float(_)))
    }

    /// Every robot's firmware acts as `baseline` in place of the image's network from now on
    /// (random draws from the world's own stream, so a seed gives the same run).
    pub fn use_baseline(&mut self, baseline: Baseline) {
        let rng = stream(self.seed, STREAM_BASELINE);
        self.stand_in = Some(StandIn::Baseline(baseline, rng));
    }

    /// Passes, receptions and mismatches of the external robots.
    pub fn external_stats(&self) -> &ExternalStats {
        self.externals.stats()
    }

    /// Robots whose firmware has latched "target found".
    pub fn localized_firmware(&self) -> usize {
        self.robots
            .iter()
            .filter(|r| r.firmware.controller.localized())
            .count()
    }
}
