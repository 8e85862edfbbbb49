//! `eval`: noise-free episodes of a trained checkpoint (float), a policy image (int8), or a
//! baseline, on the paper world or its robot model with any swarm size
//! ([`crate::evaluate`]).

use crate::evaluate::{compare, evaluate, Baseline, EvalOutput, EvalRequest, RobotEffect};
use crate::train::config::{Observation, Task, TrainWorld};
use crate::train::metrics::REPORT_STEPS;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `eval`.
#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// A training checkpoint (`checkpoint.safetensors`): its actor runs in f32.
    #[arg(long, conflicts_with = "policy")]
    pub checkpoint: Option<PathBuf>,
    /// A policy image (`.kpol`): runs the int8 firmware inference.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// A baseline instead of a trained policy.
    #[arg(long, value_enum, conflicts_with = "policy")]
    pub baseline: Option<Baseline>,
    /// Task (default: the checkpoint's or image's; graph for the random baseline).
    #[arg(long, value_enum)]
    pub task: Option<Task>,
    /// Agents (default: the checkpoint's; 4 otherwise). A policy runs on any swarm size.
    #[arg(long)]
    pub agents: Option<usize>,
    /// Episodes.
    #[arg(long, default_value_t = 50)]
    pub episodes: usize,
    /// Episode `k` starts from world stream `k` of this seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The world (robot-model: the paper world with the robot model a `--world robot-model`
    /// run trains in; a quick proxy of the Kilobot world).
    #[arg(long, value_enum, default_value = "paper")]
    pub world: TrainWorld,
    /// With `--world robot-model`: switch these effects of the robot model off (comma
    /// separated), to see what each costs a policy.
    #[arg(long, value_enum, value_delimiter = ',', num_args = 1..)]
    pub robot_off: Vec<RobotEffect>,
    /// Float inference (the only path for a checkpoint; a `.kpol` holds int8 weights only).
    #[arg(long)]
    pub float: bool,
    /// With `--checkpoint`: the actor sees only what this observation keeps (no-communication:
    /// each frame's `l` and `d_T`, the rest zeroed), an ablation of what it was trained with.
    #[arg(long, value_enum)]
    pub observation: Option<Observation>,
    /// Agents start uniformly in a square of this side (world units, at most the torus
    /// side) instead of over the whole torus: how the policy does once the swarm has gathered.
    #[arg(long, value_name = "U")]
    pub start_square: Option<f32>,
    /// Also run this checkpoint or policy image (`.kpol`) on the same episodes, and print
    /// the paired difference of the returns, its standard error and the ratio.
    #[arg(long)]
    pub against: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

impl EvalArgs {
    /// The library request these arguments ask for.
    pub fn request(&self) -> EvalRequest {
        EvalRequest {
            checkpoint: self.checkpoint.clone(),
            policy: self.policy.clone(),
            baseline: self.baseline,
            task: self.task,
            agents: self.agents,
            episodes: self.episodes,
            seed: self.seed,
            world: self.world,
            robot_off: self.robot_off.clone(),
            float: self.float,
            observation: self.observation,
            start_square: self.start_square,
            progress: true,
        }
    }
}

/// Runs `eval` and prints its result.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    if let Some(against) = &args.against {
        let c = compare(&args.request(), against)?;
        if args.json {
            println!("{}", serde_json::to_string(&c)?);
            return Ok(());
        }
        for (label, out) in [("a", &c.a), ("b", &c.b)] {
            print!("{label}: ");
            print_summary(out);
        }
        let ratio = c.ratio.map_or("n/a".into(), |r| format!("{r:.3}"));
        println!(
            "a − b: {:.2} ± {:.2} per episode (paired standard error, {} episodes); a / b = {ratio}",
            c.mean_difference, c.paired_standard_error, c.a.summary.episodes
        );
        return Ok(());
    }
    let out = evaluate(&args.request())?;
    if args.json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        print_summary(&out);
    }
    Ok(())
}

fn print_summary(out: &EvalOutput) {
    let s = &out.summary;
    let figure = match (s.mean_edges_last_100, s.localized_fraction_at_end) {
        (Some(e), _) => format!("{e:.3} edges per step over the last 100 steps"),
        (_, Some(l)) => format!("{:.1} % localized at the end", 100.0 * l),
        _ => String::new(),
    };
    println!(
        "{} ({}), {} task, {} agents, {} episodes: return {:.2} ± {:.2}; {figure}",
        out.source,
        out.inference,
        out.task.name(),
        out.agents,
        s.episodes,
        s.mean_return,
        s.std_return
    );
    let (unit, scale) = match out.task {
        Task::Graph => ("edges", 1.0),
        Task::Localization => ("% localized", 100.0),
    };
    for (t, p) in REPORT_STEPS
        .iter()
        .filter_map(|t| Some((t, out.spread_at.get(&t.to_string())?)))
    {
        println!(
                "  t = {t}: {unit} over episodes 10th pct {:.1}, median {:.1}, 90th pct {:.1}, best {:.1}",
                scale * p.p10,
                scale * p.median,
                scale * p.p90,
                scale * p.max
            );
    }
    for (t, g) in REPORT_STEPS
        .iter()
        .filter_map(|t| Some((t, out.gathered_at.get(&t.to_string())?)))
    {
        let edges = |e: Option<f64>| e.map_or("-".into(), |e| format!("{e:.2}"));
        println!(
            "  t = {t}: one sensing group in {:.1} % of episodes (edges {} there, {} in the rest)",
            100.0 * g.share,
            edges(g.edges_gathered),
            edges(g.edges_split)
        );
    }
}
