//! The sim-harness command line.
//!
//! `sim-harness run` evaluates a policy image as firmware in the Kilobot world (every robot an
//! unchanged `firmware::Robot`), with a progress bar on stderr and, with `--json`, one JSON
//! object on stdout. `sim-harness random-image` writes a seeded random (untrained) image for
//! smoke runs. `sim-harness render` runs one episode (paper or Kilobot world) and writes PNG
//! frames and an animated GIF of it (`sim_harness::render`). `sim-harness check` is `run` as a
//! CI gate (`sim_harness::testkit`): thresholds on its figures, exit 0 when all hold, 1 with a
//! table of the failures, `--junit FILE` for CI. `--trace FILE` on `run` and `check` records
//! every tick (`sim_harness::testkit::trace`); a failed check names the trace and the worst
//! episode of each failed threshold, and `sim-harness render --trace FILE --episode N` replays
//! it (`sim_harness::render::trace`).
//!
//! Exit codes, for every command: 0 success, 1 a gate or threshold not met (`check`, and a
//! bit-for-bit difference of `--avr-robots`), 2 bad input or an I/O failure, with one line on
//! stderr naming the file or flag, the value and what is wrong. Images are read as `.kpol`
//! or Intel HEX alike, special files (FIFOs, devices) are refused before they are opened, and
//! every output (trace, JUnit, image, frames, GIF) is staged and renamed into place only when
//! the command has finished it, so a failure leaves none of them.

use clap::{Parser, Subcommand, ValueEnum};
use policy_files::io::Outputs;
use policy_format::TaskKind;
use sim_harness::kilobot::{self, Boundary, EvalReport, KilobotConfig};
use sim_harness::pivot::{LegPivot, PivotRange};
use sim_harness::testkit::{junit_xml, parse_step_value, GateReport, Threshold};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "sim-harness",
    about = "Swarm worlds: run policy images as Kilobot firmware, render episodes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Evaluate a policy image as firmware in the Kilobot world.
    Run(RunArgs),
    /// `run` as a CI gate: exit 0 when every threshold holds, 1 with a table of the failures.
    Check(CheckArgs),
    /// Write a seeded random (untrained) policy image, for smoke runs.
    RandomImage(RandomImageArgs),
    /// Render one episode as PNG frames and an animated GIF (the paper's Figures 2 and 3).
    Render(render_cmd::RenderArgs),
    /// Measure how fast the Kilobot world runs a swarm: real-time factor, robot-ticks per
    /// second, firmware / channel / physics time, per robot and thread count.
    Bench(bench_cmd::BenchArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TaskArg {
    Graph,
    Localization,
}

impl From<TaskArg> for TaskKind {
    fn from(t: TaskArg) -> Self {
        match t {
            TaskArg::Graph => TaskKind::Graph,
            TaskArg::Localization => TaskKind::Localization,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ArenaArg {
    /// Walled box (default).
    Box,
    /// The paper's torus.
    Torus,
    /// An open table: no walls, no wrap; robots start in a square of the paper's density.
    Open,
}

impl From<ArenaArg> for Boundary {
    fn from(a: ArenaArg) -> Self {
        match a {
            ArenaArg::Box => Boundary::Walls,
            ArenaArg::Torus => Boundary::Torus,
            ArenaArg::Open => Boundary::Open,
        }
    }
}

/// The turning geometry of `--legs`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum LegsArg {
    /// The Kilobot's inside rear leg.
    Kilobot,
    /// A leg straight out to the side, outside the turn.
    LateralOutside,
    /// Per robot: either side, 90°-125.5°, 15-17 mm.
    Mixed,
}

impl LegsArg {
    /// Sets the motor model's turning geometry.
    fn apply(self, config: &mut KilobotConfig) {
        match self {
            LegsArg::Kilobot => config.motors.pivot = LegPivot::KILOBOT,
            LegsArg::LateralOutside => config.motors.pivot = LegPivot::LATERAL_OUTSIDE,
            LegsArg::Mixed => config.motors.pivot_range = Some(PivotRange::KILOBOT_AND_LATERAL),
        }
    }
}

use cli_limits::{
    arena_mm, distance_noise_mm, forward_rate_mm_s, hidden_width, non_negative, probability,
    turn_rate_deg_s,
};

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Policy image file.
    #[arg(long)]
    policy: PathBuf,
    /// Task the image was trained for.
    #[arg(long, value_enum)]
    task: TaskArg,
    /// Robots per episode.
    #[arg(long, default_value_t = 6,
          value_parser = clap::value_parser!(u16).range(1..=cli_limits::MAX_AGENTS as i64))]
    agents: u16,
    /// Episodes.
    #[arg(long, default_value_t = 10,
          value_parser = clap::value_parser!(u32).range(1..=cli_limits::MAX_EPISODES as i64))]
    episodes: u32,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Arena boundary.
    #[arg(long, value_enum, default_value_t = ArenaArg::Box)]
    arena: ArenaArg,
    /// Arena side in mm, 50 to 100000 (default: the paper's 20 u / 30 u at 17.5 mm per unit).
    #[arg(long, value_parser = arena_mm)]
    arena_mm: Option<f64>,
    /// Probability that a receiver drops a message (default 0.05).
    #[arg(long, value_parser = probability)]
    ir_loss: Option<f64>,
    /// Distance-estimate noise σ at the edge of the IR range, mm, 0 to 70 (default 3).
    #[arg(long, value_parser = distance_noise_mm)]
    distance_noise: Option<f64>,
    /// Probability that a received message has a flipped bit (default 0.01).
    #[arg(long, value_parser = probability)]
    corruption: Option<f64>,
    /// Turn off IR contention.
    #[arg(long)]
    no_contention: bool,
    /// Each robot's actual turn rate, °/s: one value, or LO..HI drawn per robot (default:
    /// the nominal 45 with the per-robot spread).
    #[arg(long, value_name = "DEG_S[..HI]", value_parser = turn_rate_deg_s)]
    turn_rate: Option<(f64, f64)>,
    /// Each robot's actual forward speed, mm/s: one value, or LO..HI per robot (default 10).
    #[arg(long, value_name = "MM_S[..HI]", value_parser = forward_rate_mm_s)]
    forward_rate: Option<(f64, f64)>,
    /// Each robot's EEPROM holds its measured rates, and its firmware plans with them
    /// (default: blank cells, the nominal 45°/s and 10 mm/s schedule).
    #[arg(long)]
    rates_stored: bool,
    /// Each robot first measures its own turn rate (the firmware's self-calibration, beside a
    /// reference robot) and its schedule turns with what it measured.
    #[arg(long)]
    self_calibrated: bool,
    /// Which leg a one-motor turn pivots on: the Kilobot's inside rear leg (125.5° from the
    /// front, 17 mm out, as Kilombo has it), the lateral leg outside the turn (90°, 15 mm),
    /// or each robot its own drawn between and across the two.
    #[arg(long, value_enum, default_value_t = LegsArg::Kilobot)]
    legs: LegsArg,
    /// Ideal world: no motor spread or noise, no loss, no corruption, exact distances, no
    /// contention (explicit flags still apply on top).
    #[arg(long)]
    ideal: bool,
    /// Control steps per episode (the paper's T).
    #[arg(long, default_value_t = 500,
          value_parser = clap::value_parser!(u32).range(1..=cli_limits::MAX_STEPS as i64))]
    episode_steps: u32,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Record every tick (poses, messages, motor commands) to this file
    /// (format: sim_harness::testkit::trace).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Run these robots (indices, comma separated) as the real AVR firmware in simavr,
    /// compared bit for bit with the host firmware (needs `--features avr` and
    /// `cargo xtask avr-build`; any difference fails the run).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    avr_robots: Vec<usize>,
}

#[derive(clap::Args, Debug)]
struct CheckArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Graph: mean edges at control step STEP at least N, as STEP=N (repeatable).
    #[arg(long = "min-edges-at", value_name = "STEP=N", value_parser = parse_step_value)]
    min_edges_at: Vec<(u32, f64)>,
    /// Mean return at least this.
    #[arg(long, allow_negative_numbers = true)]
    min_return: Option<f64>,
    /// Body contacts started per control step at most this.
    #[arg(long, value_parser = non_negative)]
    max_collisions_per_step: Option<f64>,
    /// Localization: mean fraction localized at the end at least this.
    #[arg(long, value_parser = probability)]
    min_localized_at_end: Option<f64>,
    /// Write a JUnit XML report (one testcase per threshold) to this file.
    #[arg(long)]
    junit: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
struct RandomImageArgs {
    /// Task.
    #[arg(long, value_enum)]
    task: TaskArg,
    /// Output file.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the weights.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Hidden layer sizes, comma separated (default: 32,16, the robot actor; the
    /// paper's actor is 1024,512,256,128); each 1 to 1024, at most 8 layers.
    #[arg(long, value_delimiter = ',', num_args = 1..=cli_limits::MAX_HIDDEN_LAYERS,
          value_parser = hidden_width)]
    hidden: Vec<usize>,
}

/// A failure with its exit code and one-line message.
struct Failure(u8, String);

/// The world defaults (realistic or ideal) in the chosen arena.
fn base_config(ideal: bool, arena: ArenaArg) -> KilobotConfig {
    let mut config = if ideal {
        KilobotConfig::ideal()
    } else {
        KilobotConfig::default()
    };
    config.arena.boundary = arena.into();
    config
}

fn config_for(args: &RunArgs) -> KilobotConfig {
    let mut config = base_config(args.ideal, args.arena);
    config.arena.side_mm = args.arena_mm;
    if let Some(p) = args.ir_loss {
        config.channel.loss_probability = p;
    }
    if let Some(mm) = args.distance_noise {
        config.channel.distance.sigma_mm = mm;
    }
    if let Some(p) = args.corruption {
        config.channel.corruption_probability = p;
    }
    if args.no_contention {
        config.channel.contention = false;
    }
    config.motors.turn_rate_range_deg_s = args.turn_rate;
    config.motors.forward_speed_range_mm_s = args.forward_rate;
    config.motors.rates_stored = args.rates_stored;
    config.motors.self_calibrated = args.self_calibrated;
    args.legs.apply(&mut config);
    config.episode_steps = args.episode_steps;
    config
}

/// Refuses a run with no sane use before any work: the three sizes together.
fn check_run_size(args: &RunArgs) -> Result<(), Failure> {
    let robot_steps = args.agents as u64 * args.episodes as u64 * args.episode_steps as u64;
    if robot_steps > cli_limits::MAX_ROBOT_STEPS {
        return Err(Failure(
            2,
            format!(
                "--agents {} x --episodes {} x --episode-steps {} is {robot_steps} robot control steps, more than the {} one run does (hours): run fewer",
                args.agents, args.episodes, args.episode_steps, cli_limits::MAX_ROBOT_STEPS
            ),
        ));
    }
    Ok(())
}

fn file_failure(e: policy_files::io::FileError) -> Failure {
    Failure(2, e.to_string())
}

fn run(args: &RunArgs) -> Result<(), Failure> {
    check_run_size(args)?;
    let config = config_for(args);
    let mut outputs = Outputs::new();
    let (report, _, avr) = evaluate(args, &mut outputs)?;
    outputs.commit().map_err(file_failure)?;
    if args.json {
        let mut value = serde_json::to_value(&report)
            .map_err(|e| Failure(2, format!("cannot encode the report: {e}")))?;
        if let Some(obj) = value.as_object_mut() {
            if let Some(avr) = avr {
                obj.insert("avr".into(), avr);
            }
            obj.insert(
                "channel".into(),
                serde_json::to_value(config.channel).unwrap_or_default(),
            );
            obj.insert(
                "motors".into(),
                serde_json::to_value(config.motors).unwrap_or_default(),
            );
        }
        println!("{value}");
    } else {
        print_summary(&report);
    }
    Ok(())
}

fn thresholds(args: &CheckArgs) -> Result<Vec<Threshold>, Failure> {
    let mut t: Vec<Threshold> = args
        .min_edges_at
        .iter()
        .map(|&(step, edges)| Threshold::MinEdgesAt { step, edges })
        .collect();
    t.extend(args.min_return.map(Threshold::MinReturn));
    t.extend(
        args.max_collisions_per_step
            .map(Threshold::MaxCollisionsPerStep),
    );
    t.extend(args.min_localized_at_end.map(Threshold::MinLocalizedAtEnd));
    if t.is_empty() {
        return Err(Failure(
            2,
            "check needs at least one threshold (--min-edges-at, --min-return, --max-collisions-per-step, --min-localized-at-end)".into(),
        ));
    }
    let task = TaskKind::from(args.run.task);
    for x in &t {
        x.validate(task, args.run.episode_steps)
            .map_err(|m| Failure(2, m))?;
    }
    Ok(t)
}

fn check(args: &CheckArgs) -> Result<(), Failure> {
    let thresholds = thresholds(args)?;
    check_run_size(&args.run)?;
    let started = std::time::Instant::now();
    let mut outputs = Outputs::new();
    // Staged first: a JUnit path that cannot be written is refused before the run.
    if let Some(path) = &args.junit {
        if args.run.trace.as_ref() == Some(path) {
            return Err(Failure(
                2,
                format!("--junit {}: the same file as --trace", path.display()),
            ));
        }
        outputs
            .create(path)
            .map_err(|e| Failure(2, format!("--junit {e}")))?;
    }
    let (report, episodes, _) = evaluate(&args.run, &mut outputs)?;
    let gate = GateReport::judge(&thresholds, report, &episodes, args.run.trace.clone());
    if let Some(path) = &args.junit {
        let xml = junit_xml(&gate, started.elapsed().as_secs_f64());
        outputs.fill(path, xml.as_bytes()).map_err(file_failure)?;
    }
    // A failed gate still leaves its report and trace (they say why it failed).
    outputs.commit().map_err(file_failure)?;
    if args.run.json {
        let value = serde_json::to_string(&gate)
            .map_err(|e| Failure(2, format!("cannot encode the report: {e}")))?;
        println!("{value}");
    } else {
        println!("check: {}", gate.describe());
        print!("{}", gate.table(false));
    }
    if gate.passed {
        return Ok(());
    }
    eprintln!(
        "check failed: {} of {} thresholds ({})",
        gate.failed,
        gate.thresholds.len(),
        gate.describe()
    );
    eprint!("{}", gate.table(true));
    eprint!("{}", gate.trace_hints());
    Err(Failure(1, String::new()))
}

fn print_summary(r: &EvalReport) {
    let boundary = r.boundary.name();
    println!(
        "Kilobot world: {:?}, {} robots, {} episodes x {} control steps, seed {} ({} {:.0} mm, 1 u = {:.2} mm)",
        r.task, r.agents, r.episodes, r.episode_steps, r.seed, boundary, r.arena_side_mm, r.mm_per_unit
    );
    println!("return: mean {:.3}, std {:.3}", r.mean_return, r.std_return);
    // Keyed by control step or second: both print in ascending order of the number.
    let cells = |m: &std::collections::BTreeMap<String, f64>, unit: &str, with_time: bool| {
        let mut cells: Vec<(u32, f64)> = m
            .iter()
            .filter_map(|(t, e)| Some((t.parse().ok()?, *e)))
            .collect();
        cells.sort_by_key(|c| c.0);
        let cells: Vec<String> = cells
            .iter()
            .map(|(t, e)| match r.seconds_at_step.get(&t.to_string()) {
                Some(s) if with_time => format!("step {t} ({s:.0} s): {e:.2}"),
                _ => format!("{t}{unit}: {e:.2}"),
            })
            .collect();
        cells.join(", ")
    };
    if let Some(edges) = &r.edges_per_step_at {
        println!("mean edges by control step: {}", cells(edges, "", true));
    }
    if let Some(edges) = &r.edges_at_seconds {
        println!("mean edges by time: {}", cells(edges, " s", false));
    }
    if let Some(localized) = &r.localized_at_seconds {
        println!(
            "mean robots localized by time: {}",
            cells(localized, " s", false)
        );
    }
    if let (Some(truth), Some(fw)) = (
        r.localized_fraction_at_end,
        r.firmware_localized_fraction_at_end,
    ) {
        println!("localized at end: {truth:.3} (firmware latch: {fw:.3})");
    }
    let m = &r.messages;
    println!(
        "messages: {} attempts, {} collided, {} sent; {} receptions: {} delivered, {} lost, {} corrupted ({} rejected by CRC)",
        m.attempts, m.collided, m.sent, m.receptions, m.delivered, m.lost, m.corrupted, m.rejected
    );
    println!(
        "collisions: {} body contacts, {} wall contacts, max overlap {:.3} mm",
        r.collisions, r.wall_contacts, r.max_overlap_mm
    );
    println!(
        "time: {:.0} ticks ({:.1} s) per episode, {} truncated",
        r.mean_ticks_per_episode, r.mean_episode_seconds, r.truncated_episodes
    );
}

fn random_image(args: &RandomImageArgs) -> Result<(), Failure> {
    let hidden = if args.hidden.is_empty() {
        kilobot::image::BUILTIN_HIDDEN.to_vec()
    } else {
        args.hidden.clone()
    };
    let bytes =
        kilobot::random_policy_image(args.task.into(), &hidden, args.seed).map_err(|e| {
            Failure(
                2,
                format!("--hidden {hidden:?}: cannot build the image: {e}"),
            )
        })?;
    policy_files::io::write_atomic(&args.out, &bytes).map_err(file_failure)?;
    eprintln!("wrote {} ({} bytes)", args.out.display(), bytes.len());
    Ok(())
}

mod bench_cmd;
mod cli_limits;
mod render_cmd;
mod run_eval;
use run_eval::evaluate;

fn main() -> ExitCode {
    // `... --json | head` closes the pipe early: end quietly, as Unix tools do, instead of
    // panicking on the next print.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help / --version.
            print!("{e}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line: clap's first paragraph (a conflict lists its flags below the message).
            let text = e.render().to_string();
            let line: Vec<&str> = text
                .lines()
                .take_while(|l| !l.trim().is_empty())
                .map(str::trim)
                .collect();
            if line.is_empty() {
                eprintln!("error: bad arguments");
            } else {
                eprintln!("{}", line.join(" "));
            }
            return ExitCode::from(2);
        }
    };
    let result = match &cli.command {
        Command::Run(args) => run(args),
        Command::Check(args) => check(args),
        Command::RandomImage(args) => random_image(args),
        Command::Render(args) => render_cmd::render(args),
        Command::Bench(args) => bench_cmd::bench(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(code, msg)) => {
            if !msg.is_empty() {
                eprintln!("error: {msg}");
            }
            ExitCode::from(code)
        }
    }
}
