//! `sim-harness bench`: how fast the Kilobot world runs a swarm of firmware robots.
//!
//! For each robot count (and thread count) it builds one world at the given density, runs it
//! for the given simulated seconds and reports the wall time, the real-time factor (simulated
//! seconds per wall second), robot-ticks per second, and the split into firmware, channel and
//! physics time. With the `avr` feature, `--avr-robots N` puts robots `0..N` on simulated
//! ATmega328Ps (simavr) and reports simavr's cycles per second: divided by the chip's 8 MHz,
//! how many AVRs simavr runs at real time.

use super::cli_limits::{bench_density, bench_hex_spacing_mm, bench_seconds};
use super::{ArenaArg, Failure, TaskArg};
use policy_format::TaskKind;
use serde::Serialize;
use sim_harness::kilobot::{
    hex_layout, layout::random_layout, read_layout_csv, side_for_density, Arena, KilobotConfig,
    Layout, SharedImage, StepTimes, Units, World, PAPER_DENSITY, TICKS_PER_SECOND,
};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum LayoutArg {
    /// Seeded uniform random, no overlaps.
    Random,
    /// A hexagonal block in the arena's centre.
    Hex,
}

#[derive(clap::Args, Debug)]
pub(crate) struct BenchArgs {
    /// Policy image every robot runs as firmware.
    #[arg(long, default_value = "policies/graph-6-robot.kpol")]
    policy: PathBuf,
    /// Task the image was trained for.
    #[arg(long, value_enum, default_value_t = TaskArg::Graph)]
    task: TaskArg,
    /// Robot counts, comma separated (one row each).
    #[arg(long, value_delimiter = ',', num_args = 1.., default_value = "1000",
          value_parser = clap::value_parser!(u32).range(1..=100_000))]
    agents: Vec<u32>,
    /// Simulated seconds per row, 0.1 to 3600.
    #[arg(long, default_value_t = 60.0, value_parser = bench_seconds)]
    seconds: f64,
    /// Thread counts, comma separated (one row per robot count and thread count).
    #[arg(long, value_delimiter = ',', num_args = 1.., default_value = "1",
          value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Vec<u16>,
    /// Robots per 350 mm x 350 mm (the paper's 8), 0.01 to 100; sets the arena side.
    #[arg(long, default_value_t = PAPER_DENSITY, value_parser = bench_density)]
    density: f64,
    /// Arena boundary.
    #[arg(long, value_enum, default_value_t = ArenaArg::Box)]
    arena: ArenaArg,
    /// Start layout.
    #[arg(long, value_enum, default_value_t = LayoutArg::Random)]
    layout: LayoutArg,
    /// Hexagonal block spacing, centre to centre, mm, 33 (a body) to 1000.
    #[arg(long, default_value_t = 40.0, value_parser = bench_hex_spacing_mm)]
    hex_spacing_mm: f64,
    /// Start positions from this CSV file (`x_mm,y_mm[,heading_rad]` per line; overrides
    /// --agents and --layout; the arena side still follows --density).
    #[arg(long)]
    positions: Option<PathBuf>,
    /// Seed of the world.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Robots 0..N on simulated AVRs (needs `--features avr` and `cargo xtask avr-build`).
    #[arg(long, default_value_t = 0)]
    avr_robots: usize,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
struct BenchRow {
    robots: usize,
    threads: u16,
    arena_side_mm: f64,
    simulated_s: f64,
    ticks: u32,
    setup_s: f64,
    wall_s: f64,
    cpu_s: f64,
    real_time_factor: f64,
    /// Simulated seconds per CPU second of the process (one thread: one core's speed, on a
    /// machine other work shares).
    cpu_real_time_factor: f64,
    robot_ticks_per_s: f64,
    firmware_s: f64,
    channel_s: f64,
    physics_s: f64,
    neighbor_builds: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    avr: Option<serde_json::Value>,
}

/// CPU time of the whole process so far, seconds (all threads); 0 where unknown.
fn process_cpu_s() -> f64 {
    #[cfg(unix)]
    {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: a valid out-pointer for the duration of the call.
        if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) } == 0 {
            return t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9;
        }
    }
    0.0
}

fn layout_for(
    args: &BenchArgs,
    arena: &Arena,
    task: TaskKind,
    config: &KilobotConfig,
    robots: usize,
) -> Result<Layout, Failure> {
    if let Some(path) = &args.positions {
        return read_layout_csv(path, arena).map_err(|e| Failure(2, e.to_string()));
    }
    match args.layout {
        LayoutArg::Random => random_layout(arena, task, robots, config, args.seed),
        LayoutArg::Hex => hex_layout(arena, task, robots, args.hex_spacing_mm, args.seed),
    }
    .map_err(|e| Failure(2, format!("--agents {robots}: {e}")))
}

fn bench_row(
    args: &BenchArgs,
    image: &SharedImage,
    robots: usize,
    threads: u16,
) -> Result<BenchRow, Failure> {
    let task = TaskKind::from(args.task);
    let mut config = KilobotConfig::default();
    config.arena.boundary = args.arena.into();
    let setup = Instant::now();
    let counted = match &args.positions {
        Some(path) => {
            let probe = Arena {
                boundary: config.arena.boundary,
                side_mm: f64::MAX / 4.0,
            };
            read_layout_csv(path, &probe)
                .map_err(|e| Failure(2, e.to_string()))?
                .robots
                .len()
        }
        None => robots,
    };
    let side = side_for_density(counted, args.density);
    config.arena.side_mm = Some(side);
    let units = Units::default();
    let arena = Arena {
        boundary: config.arena.boundary,
        side_mm: config.arena.side_for(task, &units, counted),
    };
    let layout = layout_for(args, &arena, task, &config, counted)?;
    let mut world = World::with_layout(image, &config, task, &layout, args.seed)
        .map_err(|e| Failure(2, e.to_string()))?;
    world
        .set_threads(threads as usize)
        .map_err(|e| Failure(2, format!("--threads {threads}: {e}")))?;
    let avr = avr::attach(args, image, &mut world)?;
    world.measure_step_times(true);
    let setup_s = setup.elapsed().as_secs_f64();
    let ticks = (args.seconds * TICKS_PER_SECOND).round().max(1.0) as u32;
    let (cpu0, started) = (process_cpu_s(), Instant::now());
    for _ in 0..ticks {
        world.tick();
    }
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = process_cpu_s() - cpu0;
    let times: StepTimes = world.step_times().unwrap_or_default();
    let simulated_s = ticks as f64 / TICKS_PER_SECOND;
    Ok(BenchRow {
        robots: world.robots().len(),
        threads,
        arena_side_mm: side,
        simulated_s,
        ticks,
        setup_s,
        wall_s,
        cpu_s,
        real_time_factor: simulated_s / wall_s,
        cpu_real_time_factor: simulated_s / cpu_s.max(1e-12),
        robot_ticks_per_s: world.robots().len() as f64 * ticks as f64 / wall_s,
        firmware_s: times.firmware_s,
        channel_s: times.channel_s,
        physics_s: times.physics_s,
        neighbor_builds: world.neighbor_builds(),
        avr: avr::report(avr, wall_s, &world)?,
    })
}

pub(crate) fn bench(args: &BenchArgs) -> Result<(), Failure> {
    let bytes = policy_files::io::read_policy_image(&args.policy)
        .map_err(|e| Failure(2, format!("cannot read {e}")))?;
    if args.positions.is_none() && args.avr_robots > 0 {
        if let Some(&n) = args
            .agents
            .iter()
            .find(|&&n| (n as usize) < args.avr_robots)
        {
            return Err(Failure(
                2,
                format!(
                    "--avr-robots {}: more than the {n} robots of --agents",
                    args.avr_robots
                ),
            ));
        }
    }
    sim_harness::kilobot::eval::check_image(&bytes, args.task.into())
        .map_err(|e| Failure(2, format!("{}: {e}", args.policy.display())))?;
    let image = SharedImage::new(&bytes);
    let counts: Vec<u32> = match args.positions {
        Some(_) => vec![0],
        None => args.agents.clone(),
    };
    let mut rows = Vec::new();
    if !args.json {
        println!(
            "{:>7} {:>3} {:>7} {:>8} {:>8} {:>8} {:>10} {:>12} {:>7} {:>7} {:>7}",
            "robots",
            "thr",
            "sim s",
            "wall s",
            "x real",
            "cpu s",
            "x real/cpu",
            "robot-tick/s",
            "fw s",
            "chan s",
            "phys s"
        );
    }
    for &n in &counts {
        for &t in &args.threads {
            let row = bench_row(args, &image, n as usize, t)?;
            if !args.json {
                println!(
                    "{:>7} {:>3} {:>7.1} {:>8.3} {:>8.1} {:>8.3} {:>10.1} {:>12.0} {:>7.3} {:>7.3} {:>7.3}",
                    row.robots,
                    row.threads,
                    row.simulated_s,
                    row.wall_s,
                    row.real_time_factor,
                    row.cpu_s,
                    row.cpu_real_time_factor,
                    row.robot_ticks_per_s,
                    row.firmware_s,
                    row.channel_s,
                    row.physics_s
                );
                if let Some(avr) = &row.avr {
                    println!("        avr: {avr}");
                }
            }
            rows.push(row);
        }
    }
    if args.json {
        let value = serde_json::json!({
            "policy": args.policy.display().to_string(),
            "density_per_350mm_square": args.density,
            "rows": rows,
        });
        println!("{value}");
    }
    Ok(())
}

#[cfg(not(feature = "avr"))]
mod avr {
    use super::{BenchArgs, Failure, SharedImage, World};

    pub(super) struct Chips;

    pub(super) fn attach(
        args: &BenchArgs,
        _image: &SharedImage,
        _world: &mut World,
    ) -> Result<Option<Chips>, Failure> {
        if args.avr_robots > 0 {
            return Err(Failure(
                2,
                "--avr-robots needs sim-harness built with `--features avr`".into(),
            ));
        }
        Ok(None)
    }

    pub(super) fn report(
        _chips: Option<Chips>,
        _wall_s: f64,
        _world: &World,
    ) -> Result<Option<serde_json::Value>, Failure> {
        Ok(None)
    }
}

#[cfg(feature = "avr")]
#[path = "bench_avr.rs"]
mod avr;
