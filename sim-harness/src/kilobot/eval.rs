//! Episodes and firmware-in-the-loop evaluation: runs a policy image as firmware on every
//! robot of a Kilobot world and scores it with the paper's reward in world units.
//!
//! # What an episode is
//! Robots act asynchronously (each control step lasts as long as its action's motor
//! schedule), so "control step t" of the swarm is defined by the slowest robot: the swarm has
//! completed step `t` when every robot has finished `t` actions, i.e. started its `t+1`-th.
//! The state reward (edges, or localized robots) for step `t` is measured at that moment, on
//! the world the firmware just acted on; the action penalty is `0.05 Σ_i ‖a_i^t‖₂` over each
//! robot's own first `T` actions (`a_r` in world units, `a_φ` in radians, decoded from the
//! firmware's int8 action with the image's bounds). An episode ends when the swarm has
//! completed `T = episode_steps` steps; a safety cap of `(T + 1) × (longest schedule + 1) +
//! start jitter` ticks ends it otherwise (counted as truncated; the remaining steps score the
//! last state).

use super::actor::Baseline;
use super::config::{KilobotConfig, TICKS_PER_SECOND};
use super::eval_report::summarize;
pub use super::eval_report::{EpisodeReport, EvalReport};
use super::hal::{SharedImage, SimController};
use super::world::{World, WorldError};
use crate::rng::{stream, RngCore};
use firmware::motion::{MotorSchedule, StoredRates};
use firmware::ActionQ;
use policy_format::quant::FloatMlp;
use policy_format::{ActionSpec, FormatError, PolicyView, TaskKind};

/// The paper's action penalty weight.
pub const ACTION_PENALTY: f64 = 0.05;
/// Control steps at which edges (and localized counts) are reported.
pub const REPORT_STEPS: [u32; 4] = [50, 150, 350, 500];
/// Simulated seconds the reports also give the state at: a control step lasts 1.8 s at 45 °/s
/// and 4.4 s at 13 °/s, so a step count alone does not say when (Kilombo counts seconds).
pub const REPORT_SECONDS: [u32; 4] = [50, 150, 350, 500];

/// Why an evaluation could not run.
#[derive(Debug, Clone, PartialEq)]
pub enum EvalError {
    /// The image was refused (parse or capacity), with `policy_format`'s reason.
    Image(FormatError),
    /// The image was trained for another task.
    TaskMismatch {
        /// The image's task.
        image: TaskKind,
        /// The task asked for.
        requested: TaskKind,
    },
    /// The world could not be built.
    World(WorldError),
    /// Zero episodes asked for.
    NoEpisodes,
    /// The float network cannot stand in for the image's (see [`Acting::Float`]).
    Actor(String),
}

impl core::fmt::Display for EvalError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EvalError::Image(e) => write!(f, "bad policy image: {e}"),
            EvalError::TaskMismatch { image, requested } => write!(
                f,
                "the image is a {image:?} policy but the {requested:?} task was asked for"
            ),
            EvalError::World(e) => write!(f, "{e}"),
            EvalError::NoEpisodes => write!(f, "at least one episode is needed"),
            EvalError::Actor(e) => write!(f, "float actor: {e}"),
        }
    }
}

impl std::error::Error for EvalError {}

impl From<WorldError> for EvalError {
    fn from(e: WorldError) -> Self {
        EvalError::World(e)
    }
}

/// What acts on every robot: the image's int8 network, as the robot runs it, or a float
/// network in its place with the rest of the firmware unchanged ([`super::actor`]).
#[derive(Debug, Clone, Copy, Default)]
pub enum Acting<'a> {
    /// The firmware as it ships.
    #[default]
    Firmware,
    /// The float network (normally the checkpoint the image was exported from).
    Float(&'a FloatMlp),
    /// A baseline in the network's place (the image still sets the observation and bounds).
    Baseline(Baseline),
}

/// Longest schedule the firmware can plan, in ticks (full turn and full step; with stored
/// rates, at the slowest rates a robot's EEPROM may hold).
pub fn longest_schedule(config: &KilobotConfig) -> u32 {
    let slowest = StoredRates {
        turn_deg_s: *StoredRates::TURN_RANGE.start(),
        forward_tenth_mm_s: *StoredRates::FORWARD_RANGE.start(),
    };
    let motion = &match config.motors.rates_stored {
        true => config.controller.motion.with_stored_rates(slowest),
        false => config.controller.motion,
    };
    [127i8, -127]
        .iter()
        .map(|&phi| MotorSchedule::plan(ActionQ { r: 127, phi }, motion).duration())
        .max()
        .unwrap_or(0)
}

/// The tick cap of an episode.
pub fn tick_cap(config: &KilobotConfig) -> u32 {
    let steps = config.episode_steps.saturating_add(1);
    steps
        .saturating_mul(longest_schedule(config) + 1)
        .saturating_add(config.controller.start_jitter as u32 + 2)
}

/// Parses and checks an image for the harness; returns its action bounds.
pub fn check_image(image: &[u8], task: TaskKind) -> Result<ActionSpec, EvalError> {
    let view = PolicyView::parse(image).map_err(EvalError::Image)?;
    view.check_capacity(&SimController::CAPACITY)
        .map_err(EvalError::Image)?;
    let meta = view.meta();
    if meta.task != task {
        return Err(EvalError::TaskMismatch {
            image: meta.task,
            requested: task,
        });
    }
    Ok(meta.action)
}

fn state_reward(world: &World) -> f64 {
    match world.task() {
        TaskKind::Graph => world.edges() as f64,
        TaskKind::Localization => world.localized_truth().iter().filter(|&&l| l).count() as f64,
    }
}

/// Watches an episode as it runs: per-step metrics, traces, progress bars. Every method has
/// an empty default, so an observer implements only what it needs.
pub trait EpisodeObserver {
    /// Called once per episode before its first tick (`episode` counts from 0; `seed` is the
    /// episode's own seed, the one its world was built from).
    fn start(&mut self, _episode: usize, _seed: u64, _world: &mut World) {}
    /// The swarm completed control step `step` (1-based), measured on the world the firmware
    /// just acted on; also called for the steps a truncated episode pads with its last state.
    fn step(&mut self, _step: u32, _world: &World) {}
    /// After each tick's physics (the world's clock has advanced).
    fn tick(&mut self, _world: &mut World) {}
    /// The episode is over.
    fn end(&mut self, _report: &EpisodeReport) {}
}

/// The observer that watches nothing.
impl EpisodeObserver for () {}

/// A progress callback as an observer: called once per completed swarm step.
struct Progress<'a>(&'a mut dyn FnMut());

impl EpisodeObserver for Progress<'_> {
    fn step(&mut self, _step: u32, _world: &World) {
        (self.0)()
    }
}

/// What [`drive_episode`] measured so far: the state reward per completed swarm step and the
/// summed action norms.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeProgress {
    /// State reward at each completed control step `1..`.
    pub state_at: Vec<f64>,
    /// Summed action norms over every robot's first `steps` actions.
    pub action_norm_sum: f64,
    /// The clock, in ticks, when each of those steps completed.
    pub tick_at: Vec<u32>,
    /// State reward when the clock reached each of [`REPORT_SECONDS`] (`None`: not yet).
    pub state_at_seconds: [Option<f64>; REPORT_SECONDS.len()],
}

/// Advances `world` tick by tick until the swarm has completed `steps` control steps or the
/// clock reaches `tick_limit`, scoring each completed step (see the module docs).
pub fn drive_episode(
    world: &mut World,
    bounds: &ActionSpec,
    steps: u32,
    tick_limit: u32,
    observer: &mut dyn EpisodeObserver,
) -> EpisodeProgress {
    let mut seen = vec![0u32; world.robots().len()];
    let mut p = EpisodeProgress {
        state_at: Vec::with_capacity(steps.min(100_000) as usize),
        action_norm_sum: 0.0,
        tick_at: Vec::with_capacity(steps.min(100_000) as usize),
        state_at_seconds: [None; REPORT_SECONDS.len()],
    };
    while (p.state_at.len() as u32) < steps && world.now() < tick_limit {
        world.step_firmware();
        let mut completed = u32::MAX;
        for (r, last) in world.robots().iter().zip(seen.iter_mut()) {
            let c = &r.firmware.controller;
            let now_steps = c.control_steps();
            if now_steps > *last && now_steps <= steps {
                let [a_r, a_phi] = c.action().to_real(bounds);
                p.action_norm_sum += (a_r as f64).hypot(a_phi as f64);
            }
            *last = now_steps;
            completed = completed.min(now_steps.saturating_sub(1));
        }
        while (p.state_at.len() as u32) < completed.min(steps) {
            p.state_at.push(state_reward(world));
            p.tick_at.push(world.now());
            observer.step(p.state_at.len() as u32, world);
        }
        world.step_physics();
        observer.tick(world);
        record_seconds(world, &mut p);
    }
    p
}

/// Scores the state when the clock reaches one of [`REPORT_SECONDS`].
fn record_seconds(world: &World, p: &mut EpisodeProgress) {
    for (slot, &s) in p.state_at_seconds.iter_mut().zip(&REPORT_SECONDS) {
        if slot.is_none() && world.now() as f64 >= s as f64 * TICKS_PER_SECOND {
            *slot = Some(state_reward(world));
        }
    }
}

/// Closes an episode: pads `progress` to `steps` with the last state (a truncated episode),
/// computes the return and collects the world's counters.
pub fn finish_episode(
    world: &World,
    mut progress: EpisodeProgress,
    steps: u32,
    observer: &mut dyn EpisodeObserver,
) -> EpisodeReport {
    let truncated = (progress.state_at.len() as u32) < steps;
    while (progress.state_at.len() as u32) < steps {
        progress.state_at.push(state_reward(world));
        progress.tick_at.push(world.now());
        observer.step(progress.state_at.len() as u32, world);
    }
    let state_at = progress.state_at;
    let ret = state_at.iter().sum::<f64>() - ACTION_PENALTY * progress.action_norm_sum;
    let m = world.robots().len().max(1) as f64;
    let localized = world.localized_truth().iter().filter(|&&l| l).count() as f64;
    let report = EpisodeReport {
        ret,
        state_at,
        tick_at: progress.tick_at,
        state_at_seconds: progress.state_at_seconds,
        action_norm_sum: progress.action_norm_sum,
        localized_fraction: localized / m,
        firmware_localized_fraction: world.localized_firmware() as f64 / m,
        ticks: world.now(),
        truncated,
        messages: world.channel_stats(),
        collisions: world.collisions(),
        wall_contacts: world.wall_contacts(),
        max_overlap_mm: world.max_overlap_mm(),
    };
    observer.end(&report);
    report
}

/// Runs one episode of `agents` robots from `seed`; `on_step` is called once per completed
/// swarm control step.
pub fn run_episode(
    image: &SharedImage,
    bounds: &ActionSpec,
    config: &KilobotConfig,
    task: TaskKind,
    agents: usize,
    seed: u64,
    on_step: &mut dyn FnMut(),
) -> Result<EpisodeReport, EvalError> {
    run_episode_observed(
        image,
        bounds,
        config,
        task,
        agents,
        (0, seed),
        &mut Progress(on_step),
    )
}

/// [`run_episode`] for episode `index` of a run, with an observer.
pub fn run_episode_observed(
    image: &SharedImage,
    bounds: &ActionSpec,
    config: &KilobotConfig,
    task: TaskKind,
    agents: usize,
    at: (usize, u64),
    observer: &mut dyn EpisodeObserver,
) -> Result<EpisodeReport, EvalError> {
    let run = (agents, at);
    run_episode_acting(image, Acting::Firmware, bounds, config, task, run, observer)
}

/// [`run_episode_observed`] with `acting` on the robots.
pub fn run_episode_acting(
    image: &SharedImage,
    acting: Acting<'_>,
    bounds: &ActionSpec,
    config: &KilobotConfig,
    task: TaskKind,
    (agents, (index, seed)): (usize, (usize, u64)),
    observer: &mut dyn EpisodeObserver,
) -> Result<EpisodeReport, EvalError> {
    let mut world = World::new(image, config, task, agents, seed)?;
    match acting {
        Acting::Firmware => {}
        Acting::Float(mlp) => world
            .use_float_actor(mlp.clone())
            .map_err(EvalError::Actor)?,
        Acting::Baseline(b) => world.use_baseline(b),
    }
    observer.start(index, seed, &mut world);
    let steps = config.episode_steps;
    let progress = drive_episode(&mut world, bounds, steps, tick_cap(config), observer);
    Ok(finish_episode(&world, progress, steps, observer))
}

/// Runs `episodes` episodes of the image as firmware on `agents` robots; the library entry
/// point the trainer's exporter calls.
pub fn evaluate(
    image_bytes: &[u8],
    config: &KilobotConfig,
    task: TaskKind,
    agents: usize,
    episodes: usize,
    seed: u64,
) -> Result<EvalReport, EvalError> {
    evaluate_with_progress(
        image_bytes,
        config,
        task,
        agents,
        episodes,
        seed,
        &mut || {},
    )
}

/// [`evaluate`] with `on_step` called once per completed swarm control step (for progress bars:
/// `episodes × episode_steps` calls in all).
pub fn evaluate_with_progress(
    image_bytes: &[u8],
    config: &KilobotConfig,
    task: TaskKind,
    agents: usize,
    episodes: usize,
    seed: u64,
    on_step: &mut dyn FnMut(),
) -> Result<EvalReport, EvalError> {
    let run = (agents, episodes, seed);
    evaluate_observed(image_bytes, config, task, run, &mut Progress(on_step)).map(|(r, _)| r)
}

/// [`evaluate`] of `(agents, episodes, seed)` with an observer over every episode; returns the
/// summary and each episode's report (the same episodes, from the same seeds, as [`evaluate`]).
pub fn evaluate_observed(
    image_bytes: &[u8],
    config: &KilobotConfig,
    task: TaskKind,
    run: (usize, usize, u64),
    observer: &mut dyn EpisodeObserver,
) -> Result<(EvalReport, Vec<EpisodeReport>), EvalError> {
    evaluate_acting(image_bytes, Acting::Firmware, config, task, run, observer)
}

/// [`evaluate_observed`] with `acting` on every robot: `Acting::Float(checkpoint)` on the
/// image exported from it runs the same episodes (same seeds, same world draws) with only the
/// network changed, so the two returns compare int8 inference with float inside the firmware.
pub fn evaluate_acting(
    image_bytes: &[u8],
    acting: Acting<'_>,
    config: &KilobotConfig,
    task: TaskKind,
    (agents, episodes, seed): (usize, usize, u64),
    observer: &mut dyn EpisodeObserver,
) -> Result<(EvalReport, Vec<EpisodeReport>), EvalError> {
    let bounds = check_image(image_bytes, task)?;
    if episodes == 0 {
        return Err(EvalError::NoEpisodes);
    }
    let image = SharedImage::new(image_bytes);
    let reports = (0..episodes)
        .map(|e| {
            let episode_seed = episode_seed(seed, e);
            let run = (agents, (e, episode_seed));
            run_episode_acting(&image, acting, &bounds, config, task, run, observer)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let summary = summarize(&reports, config, task, agents, seed, image_bytes);
    Ok((summary, reports))
}

/// The seed of episode `index` of a run seeded `seed`.
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    stream(seed, index as u64).next_u64()
}
