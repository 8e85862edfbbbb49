//! Episode rendering: one episode of a policy image in the paper world or the Kilobot world,
//! drawn like the paper's Figures 2 and 3, as PNG frames and a looping animated GIF.
//!
//! This module owns the pictures only: it drives the worlds through their public interfaces
//! (the paper world on the int8 firmware path, the Kilobot world with every robot the unchanged
//! firmware) and never changes what they compute. Entry point: [`render_episode`]; the
//! `sim-harness render` command (and the trainer's `render`) forward to it. A recorded trace
//! (`run`/`check --trace`) is replayed without a policy or a simulation by [`trace`]
//! ([`render_trace_file`], `sim-harness render --trace FILE`), with the same scene and
//! frame writer.
//!
//! # What a frame shows
//! - Robots as dots with a heading arrow: green for the graph task; for localization red until
//!   the robot has found the target (the paper's latched `l^i`, ground truth in the Kilobot
//!   world), green after. The target is a blue dot.
//! - Around each robot the communication radius as a red circle and, for the graph task, the
//!   edge band `[1.5, 3]` as a translucent light green ring (overlaps show darker).
//! - Valid edges (pairs at a distance in the band, the worlds' own test) as black lines.
//! - Text: the world, task and swarm size, then the step and the edge count (graph) or the
//!   localized count (localization).
//!
//! # Geometry
//! The paper world is drawn in its units on `[-L/2, L/2)²` (L = 20 graph, 30 localization).
//! The Kilobot world is drawn in mm on `[0, side]²` with 33 mm bodies to scale and the walls
//! of the box as a dark frame; circles use the image's unit bridge (70 mm comm radius,
//! 1 u = 17.5 mm by default). On a torus (the paper world, or a Kilobot torus arena) every
//! element is drawn wrapped: a body, circle or ring near the seam also appears at the opposite
//! side, and an edge across the seam is drawn from each end towards the other's nearest image,
//! so both halves of it show, each leaving the picture at the seam.
//!
//! # Frames
//! Frames are taken at steps `0, K, 2K, …` and at the last step `T` (see [`frame_steps`]);
//! step 0 is the initial state, step `s` the state after `s` control steps. In the Kilobot
//! world one step is one swarm control step (every robot has finished it), sampled at the tick
//! the firmware acts on. PNGs are `frame-<step>.png` in the output folder; the GIF holds the
//! same frames in order.

mod encode;
pub mod kilobot;
pub mod paper;
pub mod scene;
pub mod trace;

pub use encode::write_png;
pub use scene::{Link, LinkKind, Mark, Scene, Tint};
pub use trace::{
    render_trace, render_trace_file, trace_frames, TraceFrame, TraceRenderOptions,
    TraceRenderOutput,
};

use crate::kilobot::KilobotConfig;
use policy_format::TaskKind;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Which world to run the episode in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RenderWorld {
    /// The paper world (torus, point agents, int8 firmware inference).
    Paper,
    /// The Kilobot world (firmware robots, IR channel, motor model).
    Kilobot,
}

/// Smallest and largest frame side in pixels.
pub const SIZE_RANGE: (u32, u32) = (64, 2048);

/// What to render and where.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// World.
    pub world: RenderWorld,
    /// Task (must match the image).
    pub task: TaskKind,
    /// Robots.
    pub agents: usize,
    /// Seed of the episode (paper world: stream 0; Kilobot world: episode 0 of `sim-harness
    /// run` with the same seed).
    pub seed: u64,
    /// Steps of the episode; `None`: the world's (T = 500, or `kilobot.episode_steps`).
    pub steps: Option<usize>,
    /// A frame every this many steps (at least 1).
    pub every: usize,
    /// Frame side in pixels (frames are square), within [`SIZE_RANGE`].
    pub size: u32,
    /// Folder for the PNG frames (`None`: no PNGs).
    pub frames_dir: Option<PathBuf>,
    /// The animated GIF (`None`: no GIF).
    pub gif: Option<PathBuf>,
    /// GIF frame delay, centiseconds.
    pub gif_delay_cs: u16,
    /// Kilobot world settings (arena, channel, motors; ignored by the paper world).
    pub kilobot: KilobotConfig,
}

impl RenderOptions {
    /// Paper world, seed 0, T = 500, a frame every 10 steps, 480 px, nothing written yet.
    pub fn new(task: TaskKind, agents: usize) -> Self {
        RenderOptions {
            world: RenderWorld::Paper,
            task,
            agents,
            seed: 0,
            steps: None,
            every: 10,
            size: 480,
            frames_dir: None,
            gif: None,
            gif_delay_cs: 10,
            kilobot: KilobotConfig::default(),
        }
    }
}

/// Counts shown in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FrameStats {
    /// Step of the frame.
    pub step: usize,
    /// Valid edges drawn.
    pub edges: usize,
    /// Localized robots (localization only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized: Option<usize>,
}

/// What [`render_episode`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RenderOutput {
    /// World.
    pub world: RenderWorld,
    /// Task, `graph` or `localization`.
    pub task: &'static str,
    /// Robots.
    pub agents: usize,
    /// Seed.
    pub seed: u64,
    /// Steps of the episode.
    pub steps: usize,
    /// Frame interval.
    pub every: usize,
    /// Frame side, pixels.
    pub size: u32,
    /// PNG files, in step order.
    pub frames: Vec<PathBuf>,
    /// The GIF, if written.
    pub gif: Option<PathBuf>,
    /// Frames in the GIF.
    pub gif_frames: usize,
    /// Counts of each frame, in step order.
    pub frame_stats: Vec<FrameStats>,
}

/// Why rendering failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RenderError {
    /// A bad image or trace (the command's exit code 2).
    Input(String),
    /// A bad option, named by its flag (exit code 2).
    Option(String),
    /// A file could not be written (or a frame drawn).
    Io(String),
}

impl core::fmt::Display for RenderError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RenderError::Input(m) | RenderError::Option(m) | RenderError::Io(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for RenderError {}

/// The steps at which frames are taken: `0, every, 2·every, …` up to `steps`, and `steps`.
pub fn frame_steps(steps: usize, every: usize) -> Vec<usize> {
    let every = every.max(1);
    let mut v: Vec<usize> = (0..=steps).step_by(every).collect();
    if v.last() != Some(&steps) {
        v.push(steps);
    }
    v
}

/// What a [`Recorder`] wrote.
struct Written {
    pngs: Vec<PathBuf>,
    gif: Option<PathBuf>,
    gif_frames: usize,
    stats: Vec<FrameStats>,
}

/// Collects a world driver's frames: draws each scheduled [`Scene`] and writes it out.
pub struct Recorder {
    size: u32,
    every: usize,
    steps: usize,
    buf: Vec<u8>,
    writer: encode::FrameWriter,
    stats: Vec<FrameStats>,
}

impl Recorder {
    /// A recorder of `size`-pixel frames every `every` steps: PNGs into `frames_dir` named
    /// with `digits`-digit step numbers, and/or a GIF at `gif` with `delay_cs` a frame.
    fn new(
        size: u32,
        every: usize,
        frames_dir: Option<&Path>,
        digits: usize,
        gif: Option<&Path>,
        delay_cs: u16,
    ) -> Result<Self, RenderError> {
        let writer = encode::FrameWriter::new(size, frames_dir, digits, gif, delay_cs)?;
        let side = size as usize;
        Ok(Recorder {
            size,
            every: every.max(1),
            steps: 0,
            buf: vec![255; 3 * side * side],
            writer,
            stats: Vec::new(),
        })
    }

    /// Finishes the files.
    fn finish(self) -> Result<Written, RenderError> {
        let Recorder { writer, stats, .. } = self;
        let pngs = writer.pngs.clone();
        let gif_frames = writer.gif_frames;
        let gif = writer.finish()?;
        Ok(Written {
            pngs,
            gif,
            gif_frames,
            stats,
        })
    }

    /// Sets the episode length (the last step always gets a frame).
    pub fn schedule(&mut self, steps: usize) {
        self.steps = steps;
    }

    /// Whether step `step` gets a frame.
    pub fn wants(&self, step: usize) -> bool {
        step.is_multiple_of(self.every) || step == self.steps
    }

    /// Draws and writes one frame.
    pub fn record(&mut self, scene: &Scene, stats: FrameStats) -> Result<(), RenderError> {
        self.buf.fill(255);
        scene
            .draw(&mut self.buf, self.size)
            .map_err(RenderError::Io)?;
        self.writer.write(stats.step, &self.buf)?;
        self.stats.push(stats);
        Ok(())
    }
}

/// The checks every renderer makes on its output settings.
fn validate_output(
    every: usize,
    size: u32,
    frames_dir: Option<&Path>,
    gif: Option<&Path>,
) -> Result<(), RenderError> {
    let bad = |m: String| Err(RenderError::Option(m));
    if every == 0 {
        return bad("--every must be at least 1".into());
    }
    let (lo, hi) = SIZE_RANGE;
    if !(lo..=hi).contains(&size) {
        return bad(format!("size {size} px is outside {lo}..={hi}"));
    }
    if frames_dir.is_none() && gif.is_none() {
        return bad("nothing to write: give a frames folder or a GIF path".into());
    }
    Ok(())
}

/// Frames one render writes at most: past this no one looks at them, and the disk fills.
pub const MAX_FRAMES: usize = 10_000;

/// Refuses a render of more than [`MAX_FRAMES`] frames (`length` steps or ticks, `what`,
/// one frame `every`) before anything is drawn.
fn check_frame_count(length: usize, every: usize, what: &str) -> Result<(), RenderError> {
    let frames = length.div_ceil(every.max(1));
    if frames > MAX_FRAMES {
        return Err(RenderError::Option(format!(
            "--every {every}: {length} {what} make {frames} frames, more than {MAX_FRAMES}: raise --every"
        )));
    }
    Ok(())
}

fn validate(opts: &RenderOptions) -> Result<(), RenderError> {
    if opts.agents == 0 {
        return Err(RenderError::Option("--agents: at least one agent".into()));
    }
    if opts.steps == Some(0) {
        return Err(RenderError::Option("--steps must be at least 1".into()));
    }
    let steps = opts.steps.unwrap_or(match opts.world {
        RenderWorld::Paper => 500,
        RenderWorld::Kilobot => opts.kilobot.episode_steps as usize,
    });
    check_frame_count(steps, opts.every, "control steps")?;
    validate_output(
        opts.every,
        opts.size,
        opts.frames_dir.as_deref(),
        opts.gif.as_deref(),
    )
}

/// Runs one episode of `policy` (image bytes) as `opts` says and writes its frames; `on_step`
/// is called once per step (for a progress bar).
pub fn render_episode(
    policy: &[u8],
    opts: &RenderOptions,
    on_step: &mut dyn FnMut(),
) -> Result<RenderOutput, RenderError> {
    validate(opts)?;
    // A bad image fails before any file is created.
    match opts.world {
        RenderWorld::Paper => paper::check_image(policy, opts.task).map(|_| ())?,
        RenderWorld::Kilobot => crate::kilobot::eval::check_image(policy, opts.task)
            .map(|_| ())
            .map_err(|e| RenderError::Input(e.to_string()))?,
    }
    // Zero-padded step numbers so the PNGs sort in order.
    let longest = opts.steps.unwrap_or(match opts.world {
        RenderWorld::Paper => 500,
        RenderWorld::Kilobot => opts.kilobot.episode_steps as usize,
    });
    let digits = longest.to_string().len().max(3);
    let mut rec = Recorder::new(
        opts.size,
        opts.every,
        opts.frames_dir.as_deref(),
        digits,
        opts.gif.as_deref(),
        opts.gif_delay_cs,
    )?;
    let steps = match opts.world {
        RenderWorld::Paper => paper::run(policy, opts, &mut rec, on_step)?,
        RenderWorld::Kilobot => kilobot::run(policy, opts, &mut rec, on_step)?,
    };
    let Written {
        pngs: frames,
        gif,
        gif_frames,
        stats,
    } = rec.finish()?;
    Ok(RenderOutput {
        world: opts.world,
        task: match opts.task {
            TaskKind::Graph => "graph",
            TaskKind::Localization => "localization",
        },
        agents: opts.agents,
        seed: opts.seed,
        steps,
        every: opts.every,
        size: opts.size,
        frames,
        gif,
        gif_frames,
        frame_stats: stats,
    })
}
