//! The scenario builder: a Kilobot world, its robots, the policy image they run, the IR and
//! motor settings and the seed; run it for control steps or ticks and get a [`RunReport`].
//!
//! This module owns the builder and the recorder that turns a running world into the report's
//! rows and traces. The episode loop and its scoring are `kilobot::eval`'s
//! ([`drive_episode`], [`finish_episode`]), so a scenario measures steps exactly as `run` and
//! `check` do; with a random layout, `Scenario::seed(s)` builds the same world as episode seed
//! `s` of an evaluation.
//!
//! Chosen robots can run an [`ExternalFirmware`] instead of the host firmware
//! ([`Scenario::external`]; with feature `avr`, `Scenario::avr_robots` for the real AVR
//! binary in simavr): the world keeps each one's host firmware as a shadow and counts every
//! output where they differ, which the report carries ([`RunReport::external`]).

use super::report::{RobotTrace, RunReport, ScenarioSummary, StepRow, Stop, TracePoint};
use super::trace::TraceWriter;
use crate::kilobot::eval::{check_image, drive_episode, finish_episode, tick_cap, EpisodeObserver};
use crate::kilobot::world::{image_obs, random_layout};
use crate::kilobot::{hex_layout, BODY_DIAMETER_MM};
use crate::kilobot::{
    Arena, Boundary, ChannelConfig, EpisodeReport, EvalError, ExternalFirmware, KilobotConfig,
    Layout, MotorModel, Point, Pose, SharedImage, Units, World,
};
use policy_format::{FormatError, TaskKind};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What [`Scenario::external`] takes: builds the external firmware for robot `robot` of a
/// freshly built world (use `world.robot_config(robot)` for the configuration it must boot
/// with, so its first message matches the host firmware's).
pub type ExternalFactory =
    dyn Fn(&World, usize) -> Result<Box<dyn ExternalFirmware>, String> + Send + Sync;

/// Where an external robot's firmware comes from.
#[derive(Clone)]
enum ExternalSource {
    Factory(Arc<ExternalFactory>),
    #[cfg(feature = "avr")]
    Avr,
}

impl core::fmt::Debug for ExternalSource {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ExternalSource::Factory(_) => f.write_str("Factory(..)"),
            #[cfg(feature = "avr")]
            ExternalSource::Avr => f.write_str("Avr"),
        }
    }
}

/// Why a scenario could not run.
#[derive(Debug)]
pub enum ScenarioError {
    /// No policy image was given.
    NoPolicy,
    /// The built-in random image could not be built.
    RandomImage(FormatError),
    /// The image, the task or the world was refused.
    Eval(EvalError),
    /// The trace file could not be written.
    Trace(std::io::Error),
    /// An external firmware could not be built or attached.
    External {
        /// Robot index.
        robot: usize,
        /// Why.
        message: String,
    },
}

impl core::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ScenarioError::NoPolicy => write!(f, "the scenario has no policy image"),
            ScenarioError::RandomImage(e) => write!(f, "cannot build the random image: {e}"),
            ScenarioError::Eval(e) => write!(f, "{e}"),
            ScenarioError::Trace(e) => write!(f, "cannot write the trace: {e}"),
            ScenarioError::External { robot, message } => {
                write!(f, "robot {robot}'s external firmware: {message}")
            }
        }
    }
}

impl std::error::Error for ScenarioError {}

impl From<EvalError> for ScenarioError {
    fn from(e: EvalError) -> Self {
        ScenarioError::Eval(e)
    }
}

/// A firmware-in-the-loop test scenario (see the [module docs](super) for an example).
///
/// Defaults: the realistic [`KilobotConfig`] (walled box of the paper's side for the task),
/// 6 robots at a seeded random layout, seed 0, every tick sampled into the traces.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub(super) task: TaskKind,
    image: Option<Result<Vec<u8>, FormatError>>,
    pub(super) config: KilobotConfig,
    pub(super) robots: usize,
    pub(super) poses: Option<Vec<Pose>>,
    /// A hexagonal block of this spacing (mm) instead of the random layout.
    pub(super) hex_spacing: Option<f64>,
    pub(super) beacon: Option<Point>,
    pub(super) seed: u64,
    sample_every: u32,
    trace: Option<PathBuf>,
    externals: Vec<(usize, ExternalSource)>,
}

impl Scenario {
    /// A scenario for `task`.
    pub fn new(task: TaskKind) -> Self {
        Scenario {
            task,
            image: None,
            config: KilobotConfig::default(),
            robots: 6,
            poses: None,
            hex_spacing: None,
            beacon: None,
            seed: 0,
            sample_every: 1,
            trace: None,
            externals: Vec::new(),
        }
    }

    /// A graph-task scenario.
    pub fn graph() -> Self {
        Scenario::new(TaskKind::Graph)
    }

    /// A localization scenario.
    pub fn localization() -> Self {
        Scenario::new(TaskKind::Localization)
    }

    /// The policy image every robot runs (checked when the scenario runs).
    pub fn policy(mut self, image: impl Into<Vec<u8>>) -> Self {
        self.image = Some(Ok(image.into()));
        self
    }

    /// A seeded random (untrained) image for the task with `hidden` layer sizes.
    pub fn random_policy(mut self, hidden: &[usize], seed: u64) -> Self {
        self.image = Some(crate::kilobot::random_policy_image(self.task, hidden, seed));
        self
    }

    /// A walled box of side `side_mm` (`None`: the paper's side for the task).
    pub fn in_box(mut self, side_mm: impl Into<Option<f64>>) -> Self {
        self.config.arena.boundary = Boundary::Walls;
        self.config.arena.side_mm = side_mm.into();
        self
    }

    /// A torus of side `side_mm` (`None`: the paper's side for the task).
    pub fn on_torus(mut self, side_mm: impl Into<Option<f64>>) -> Self {
        self.config.arena.boundary = Boundary::Torus;
        self.config.arena.side_mm = side_mm.into();
        self
    }

    /// `n` robots at a seeded random layout (drops any start poses given before).
    pub fn robots(mut self, n: usize) -> Self {
        self.robots = n;
        self.poses = None;
        self.hex_spacing = None;
        self
    }

    /// One more robot starting at `(x, y)` mm with `heading` radians; the robots are then
    /// exactly the ones placed this way, in order (firmware ids 1, 2, ...).
    pub fn robot_at(mut self, x_mm: f64, y_mm: f64, heading: f64) -> Self {
        let poses = self.poses.get_or_insert_with(Vec::new);
        poses.push(Pose {
            pos: Point::new(x_mm, y_mm),
            heading,
        });
        self.robots = poses.len();
        self
    }

    /// The localization beacon at `(x, y)` mm (default: seeded random with a random layout,
    /// the arena's centre with placed robots).
    pub fn beacon_at(mut self, x_mm: f64, y_mm: f64) -> Self {
        self.beacon = Some(Point::new(x_mm, y_mm));
        self
    }

    /// The seed of the world (layout, channel, motors, `rand_hard`).
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Noise-free motors and a loss-free, exact channel ([`KilobotConfig::ideal`]); the arena
    /// and firmware settings stay.
    pub fn ideal(mut self) -> Self {
        self.config.motors = MotorModel::ideal();
        self.config.channel = ChannelConfig::ideal();
        self
    }

    /// The IR channel settings.
    pub fn channel(mut self, channel: ChannelConfig) -> Self {
        self.config.channel = channel;
        self
    }

    /// The motor model.
    pub fn motors(mut self, motors: MotorModel) -> Self {
        self.config.motors = motors;
        self
    }

    /// Edits the whole world configuration (collisions, beacon, firmware settings, ...).
    pub fn configure(mut self, edit: impl FnOnce(&mut KilobotConfig)) -> Self {
        edit(&mut self.config);
        self
    }

    /// Samples the per-robot traces every `ticks` ticks (default 1; 0 turns them off).
    pub fn sample_every(mut self, ticks: u32) -> Self {
        self.sample_every = ticks;
        self
    }

    /// Also writes a binary trace ([`trace`](super::trace) format) to `path`.
    pub fn trace_file(mut self, path: impl AsRef<Path>) -> Self {
        self.trace = Some(path.as_ref().to_path_buf());
        self
    }

    /// Runs robot `robot` (index; firmware id `robot + 1`) on the external firmware `factory`
    /// builds, called once per run on the freshly built world, before the first tick. The
    /// robot's host firmware becomes its shadow: both get the same receptions and main-loop
    /// passes, the external one's outputs drive the body and the radio, and every output
    /// where they differ is counted in [`RunReport::external`]
    /// ([`RunReport::assert_no_external_mismatch`]). Giving a robot again replaces its
    /// firmware. A factory error, or a firmware that boots with another message than the
    /// host's, fails the run ([`ScenarioError::External`]).
    pub fn external<F>(mut self, robot: usize, factory: F) -> Self
    where
        F: Fn(&World, usize) -> Result<Box<dyn ExternalFirmware>, String> + Send + Sync + 'static,
    {
        self.set_external(robot, ExternalSource::Factory(Arc::new(factory)));
        self
    }

    /// Runs these robots (indices) as the real AVR firmware in libsimavr
    /// ([`crate::kilobot::avr::AvrFirmware`], booted with the scenario's policy and each
    /// robot's `World::robot_config`), as [`external`](Self::external) robots. Needs the
    /// firmware build (`cargo xtask avr-build`, `AvrFiles::default_build`).
    #[cfg(feature = "avr")]
    pub fn avr_robots(mut self, robots: &[usize]) -> Self {
        for &r in robots {
            self.set_external(r, ExternalSource::Avr);
        }
        self
    }

    fn set_external(&mut self, robot: usize, source: ExternalSource) {
        self.externals.retain(|(r, _)| *r != robot);
        self.externals.push((robot, source));
    }

    /// Builds and attaches every external firmware to a fresh world.
    fn attach_externals(&self, world: &mut World, _policy: &[u8]) -> Result<(), ScenarioError> {
        for (robot, source) in &self.externals {
            let robot = *robot;
            let fail = |message: String| ScenarioError::External { robot, message };
            let n = world.robots().len();
            if robot >= n {
                return Err(fail(format!("no robot {robot} (the scenario has {n})")));
            }
            let ext = match source {
                ExternalSource::Factory(f) => f(world, robot),
                #[cfg(feature = "avr")]
                ExternalSource::Avr => world
                    .robot_config(robot)
                    .ok_or_else(|| format!("no robot {robot}"))
                    .and_then(|cfg| {
                        let files = crate::kilobot::avr::AvrFiles::default_build();
                        crate::kilobot::avr::AvrFirmware::boot(&files, _policy, &cfg)
                    })
                    .map(|a| Box::new(a) as Box<dyn ExternalFirmware>),
            };
            ext.and_then(|e| world.attach_external(robot, e))
                .map_err(fail)?;
        }
        Ok(())
    }

    /// The world configuration as built so far.
    pub fn config(&self) -> &KilobotConfig {
        &self.config
    }

    /// Runs until the swarm completed `steps` control steps (or the episode's tick cap, after
    /// which the remaining rows repeat the last state, as in evaluation).
    pub fn run_steps(&self, steps: u32) -> Result<RunReport, ScenarioError> {
        self.run(Stop::Steps(steps))
    }

    /// Runs exactly `ticks` kilo_ticks; the rows are the control steps completed meanwhile and
    /// the return is over those steps (its action penalty counts every action started).
    pub fn run_ticks(&self, ticks: u32) -> Result<RunReport, ScenarioError> {
        self.run(Stop::Ticks(ticks))
    }

    fn layout(&self, image: &[u8], config: &KilobotConfig) -> Result<Layout, EvalError> {
        let units = Units::from_obs(&image_obs(image, self.task));
        let arena = Arena {
            boundary: config.arena.boundary,
            side_mm: config.arena.side_for(
                self.task,
                &units,
                self.poses.as_ref().map_or(self.robots, Vec::len),
            ),
        };
        let mut layout = match &self.poses {
            None if self.hex_spacing.is_some() => {
                let spacing = self.hex_spacing.unwrap_or(BODY_DIAMETER_MM);
                hex_layout(&arena, self.task, self.robots, spacing, self.seed)?
            }
            None => random_layout(&arena, self.task, self.robots, config, self.seed)?,
            Some(poses) => Layout {
                robots: poses.clone(),
                beacon: (self.task == TaskKind::Localization)
                    .then(|| Point::new(arena.side_mm / 2.0, arena.side_mm / 2.0)),
            },
        };
        if self.task == TaskKind::Localization && self.beacon.is_some() {
            layout.beacon = self.beacon;
        }
        Ok(layout)
    }

    fn run(&self, stop: Stop) -> Result<RunReport, ScenarioError> {
        let bytes = match &self.image {
            None => return Err(ScenarioError::NoPolicy),
            Some(Err(e)) => return Err(ScenarioError::RandomImage(*e)),
            Some(Ok(b)) => b,
        };
        let bounds = check_image(bytes, self.task)?;
        let mut config = self.config;
        let (steps, limit) = match stop {
            Stop::Steps(n) => {
                config.episode_steps = n;
                (n, tick_cap(&config))
            }
            Stop::Ticks(n) => (u32::MAX, n),
        };
        let image = SharedImage::new(bytes);
        let layout = self.layout(bytes, &config)?;
        let mut world = World::with_layout(&image, &config, self.task, &layout, self.seed)
            .map_err(EvalError::from)?;
        self.attach_externals(&mut world, bytes)?;
        let trace = match &self.trace {
            Some(p) => {
                Some(TraceWriter::create(p, self.seed, steps).map_err(ScenarioError::Trace)?)
            }
            None => None,
        };
        let mut rec = Recorder {
            rows: Vec::new(),
            robots: Vec::new(),
            every: self.sample_every,
            trace,
        };
        rec.start(0, self.seed, &mut world);
        let progress = drive_episode(&mut world, &bounds, steps, limit, &mut rec);
        let target = match stop {
            Stop::Steps(n) => n,
            Stop::Ticks(_) => progress.state_at.len() as u32,
        };
        let episode: EpisodeReport = finish_episode(&world, progress, target, &mut rec);
        if let Some(t) = rec.trace.take() {
            t.finish().map_err(ScenarioError::Trace)?;
        }
        Ok(RunReport {
            summary: ScenarioSummary {
                task: self.task,
                robots: world.robots().len(),
                seed: self.seed,
                boundary: world.arena().boundary,
                arena_side_mm: world.arena().side_mm,
                mm_per_unit: world.units().mm_per_unit,
                stop,
                external_robots: world.external_stats().robots.clone(),
            },
            rows: rec.rows,
            episode,
            robots: rec.robots,
            status: world
                .robots()
                .iter()
                .map(|r| r.firmware.controller.status())
                .collect(),
            trace_file: self.trace.clone(),
            external: world.external_stats().clone(),
        })
    }
}

/// Turns a running world into report rows, robot traces and (optionally) a trace file.
struct Recorder {
    rows: Vec<StepRow>,
    robots: Vec<RobotTrace>,
    every: u32,
    trace: Option<TraceWriter<std::io::BufWriter<std::fs::File>>>,
}

impl Recorder {
    fn sample(&mut self, world: &World) {
        let tick = world.now();
        if self.every == 0 || !tick.is_multiple_of(self.every) {
            return;
        }
        for (t, r) in self.robots.iter_mut().zip(world.robots()) {
            t.points.push(TracePoint {
                tick,
                pose: r.pose,
                motors: (r.firmware.hal.left, r.firmware.hal.right),
                led: r.firmware.hal.led,
                control_steps: r.firmware.controller.control_steps(),
            });
        }
    }
}

impl EpisodeObserver for Recorder {
    fn start(&mut self, episode: usize, seed: u64, world: &mut World) {
        self.robots = (1..=world.robots().len() as u16)
            .map(|id| RobotTrace {
                id,
                points: Vec::new(),
            })
            .collect();
        self.sample(world);
        if let Some(t) = &mut self.trace {
            t.start(episode, seed, world);
        }
    }

    fn step(&mut self, step: u32, world: &World) {
        self.rows.push(StepRow {
            step,
            tick: world.now(),
            edges: world.edges(),
            localized: world.localized_truth().iter().filter(|&&l| l).count(),
            firmware_localized: world.localized_firmware(),
            collisions: world.collisions(),
            wall_contacts: world.wall_contacts(),
            messages: world.channel_stats(),
        });
    }

    fn tick(&mut self, world: &mut World) {
        self.sample(world);
        if let Some(t) = &mut self.trace {
            t.tick(world);
        }
    }

    fn end(&mut self, report: &EpisodeReport) {
        if let Some(t) = &mut self.trace {
            t.end(report);
        }
    }
}
