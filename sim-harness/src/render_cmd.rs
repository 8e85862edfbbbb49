//! `sim-harness render`: one episode of a policy image (`--policy`, run in the paper or the
//! Kilobot world) or one episode of a recorded trace (`--trace`, replayed without a policy or
//! a simulation), as PNG frames and an animated GIF (`sim_harness::render`).

use crate::{base_config, ArenaArg, Failure, LegsArg, TaskArg};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use sim_harness::render::{
    self, trace::DEFAULT_EVERY_TICKS, RenderError, RenderOptions, RenderWorld, TraceRenderOptions,
};
use std::path::PathBuf;

/// The flags of a policy episode, refused with `--trace` (and `--episode`).
const POLICY_ONLY: [&str; 9] = [
    "policy", "task", "agents", "seed", "world", "steps", "arena", "ideal", "legs",
];

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum WorldArg {
    /// The paper world (torus, int8 firmware inference).
    Paper,
    /// The Kilobot world (every robot the firmware, IR channel, motor model).
    Kilobot,
}

#[derive(clap::Args, Debug)]
pub(crate) struct RenderArgs {
    /// Policy image file (run a new episode).
    #[arg(long, required_unless_present = "trace")]
    policy: Option<PathBuf>,
    /// Replay this trace file (`run`/`check --trace`) instead: draws the recorded poses,
    /// LEDs and messages; no policy or simulation.
    #[arg(long, conflicts_with_all = POLICY_ONLY)]
    trace: Option<PathBuf>,
    /// With --trace: the episode to replay (its index in the run).
    #[arg(long, requires = "trace", conflicts_with_all = POLICY_ONLY)]
    episode: Option<u32>,
    /// Task the image was trained for.
    #[arg(long, value_enum, required_unless_present = "trace")]
    task: Option<TaskArg>,
    /// Robots.
    #[arg(long, default_value_t = 8,
          value_parser = clap::value_parser!(u16).range(1..=crate::cli_limits::MAX_AGENTS as i64))]
    agents: u16,
    /// Seed of the episode.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// World.
    #[arg(long, value_enum, default_value_t = WorldArg::Paper)]
    world: WorldArg,
    /// Steps of the episode (default: 500).
    #[arg(long,
          value_parser = clap::value_parser!(u32).range(1..=crate::cli_limits::MAX_STEPS as i64))]
    steps: Option<u32>,
    /// A frame every this many control steps (default 10); with --trace, every this many
    /// kilo_ticks (default 31, about a second).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    every: Option<u32>,
    /// Folder for the PNG frames.
    #[arg(long, default_value = "render")]
    out: PathBuf,
    /// The animated GIF (default: OUT/episode.gif).
    #[arg(long)]
    gif: Option<PathBuf>,
    /// Write only the GIF, no PNG frames.
    #[arg(long)]
    no_frames: bool,
    /// Frame side in pixels.
    #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u32).range(64..=2048))]
    size: u32,
    /// GIF frames per second.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u16).range(1..=100))]
    fps: u16,
    /// Kilobot world: arena boundary.
    #[arg(long, value_enum, default_value_t = ArenaArg::Box)]
    arena: ArenaArg,
    /// Kilobot world: ideal world (no motor spread or noise, no loss, no corruption).
    #[arg(long)]
    ideal: bool,
    /// Kilobot world: which leg a one-motor turn pivots on (as `run --legs`).
    #[arg(long, value_enum, default_value_t = LegsArg::Kilobot)]
    legs: LegsArg,
    /// Print one JSON object with the files written on stdout.
    #[arg(long)]
    json: bool,
}

impl RenderArgs {
    fn frames_dir(&self) -> Option<PathBuf> {
        (!self.no_frames).then(|| self.out.clone())
    }

    fn gif(&self) -> PathBuf {
        self.gif
            .clone()
            .unwrap_or_else(|| self.out.join("episode.gif"))
    }

    fn gif_delay_cs(&self) -> u16 {
        (100 / self.fps).max(1)
    }
}

fn bar(template: &str) -> ProgressBar {
    let bar = ProgressBar::new(0);
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style);
    }
    bar
}

fn print<T: serde::Serialize>(value: &T) -> Result<(), Failure> {
    let text = serde_json::to_string(value)
        .map_err(|e| Failure(2, format!("cannot encode the report: {e}")))?;
    println!("{text}");
    Ok(())
}

fn written(out: &std::path::Path, pngs: usize, gif: Option<&PathBuf>, gif_frames: usize) -> String {
    let gif = gif
        .map(|g| format!(", {} ({gif_frames} frames)", g.display()))
        .unwrap_or_default();
    format!("{pngs} PNG frames in {}{gif}", out.display())
}

/// `render --trace FILE`.
fn render_trace(args: &RenderArgs, path: &std::path::Path) -> Result<(), Failure> {
    let opts = TraceRenderOptions {
        episode: args.episode.unwrap_or(0),
        every: args.every.unwrap_or(DEFAULT_EVERY_TICKS),
        size: args.size,
        frames_dir: args.frames_dir(),
        gif: Some(args.gif()),
        gif_delay_cs: args.gif_delay_cs(),
    };
    let bar = bar("{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} frames (eta {eta})");
    let mut progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let out = render::render_trace_file(path, &opts, &mut progress).map_err(|e| match e {
        RenderError::Input(m) | RenderError::Option(m) | RenderError::Io(m) => Failure(2, m),
    })?;
    bar.finish_and_clear();
    if args.json {
        return print(&out);
    }
    println!(
        "replayed episode {} of {} ({} ticks): {}",
        out.episode,
        path.display(),
        out.ticks,
        written(
            &args.out,
            out.frames.len(),
            out.gif.as_ref(),
            out.gif_frames
        )
    );
    Ok(())
}

/// `sim-harness render`.
pub(crate) fn render(args: &RenderArgs) -> Result<(), Failure> {
    if let Some(path) = &args.trace {
        return render_trace(args, path);
    }
    let (Some(policy), Some(task)) = (&args.policy, args.task) else {
        return Err(Failure(
            2,
            "render needs --policy and --task, or --trace".into(),
        ));
    };
    let bytes = policy_files::io::read_policy_image(policy)
        .map_err(|e| Failure(2, format!("cannot read {e}")))?;
    let mut opts = RenderOptions::new(task.into(), args.agents as usize);
    opts.world = match args.world {
        WorldArg::Paper => RenderWorld::Paper,
        WorldArg::Kilobot => RenderWorld::Kilobot,
    };
    opts.seed = args.seed;
    opts.steps = args.steps.map(|s| s as usize);
    opts.every = args.every.unwrap_or(10) as usize;
    opts.size = args.size;
    opts.frames_dir = args.frames_dir();
    opts.gif = Some(args.gif());
    opts.gif_delay_cs = args.gif_delay_cs();
    let mut config = base_config(args.ideal, args.arena);
    args.legs.apply(&mut config);
    opts.kilobot = config;
    let steps = opts.steps.unwrap_or(config.episode_steps as usize);
    let bar =
        bar("{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} steps rendered (eta {eta})");
    bar.set_length(steps as u64);
    let out = render::render_episode(&bytes, &opts, &mut || bar.inc(1)).map_err(|e| match e {
        RenderError::Input(m) => Failure(2, format!("{}: {m}", policy.display())),
        RenderError::Option(m) | RenderError::Io(m) => Failure(2, m),
    })?;
    bar.finish_and_clear();
    if args.json {
        return print(&out);
    }
    println!(
        "rendered {} steps: {}",
        out.steps,
        written(
            &args.out,
            out.frames.len(),
            out.gif.as_ref(),
            out.gif_frames
        )
    );
    Ok(())
}
