//! Measures the paper world's speed, as `host-trainer bench-env` does:
//! `cargo run --release -p sim-harness --example bench_env -- --task graph --agents 8 --envs 64
//! --steps 500 --threads 1 --json` prints `{"agent_steps_per_s": ...}`; `--scaling` prints the
//! ns-per-agent-step table across swarm sizes for both neighbour searches.

use clap::{Parser, ValueEnum};
use sim_harness::paper::{bench_env, bench_env_spec, scaling_table, TaskKind, WorldSpec};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Task {
    Graph,
    Localization,
}

#[derive(Debug, Parser)]
struct Args {
    #[arg(long, value_enum, default_value = "graph")]
    task: Task,
    #[arg(long, default_value_t = 8)]
    agents: usize,
    #[arg(long, default_value_t = 64)]
    envs: usize,
    #[arg(long, default_value_t = 500)]
    steps: usize,
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// One JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Also time each step with the actor-input and critic-state writes.
    #[arg(long)]
    outputs: bool,
    /// Print the scaling table (M = 2..256, about 4096 agents per batch) instead.
    #[arg(long)]
    scaling: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let task = match args.task {
        Task::Graph => TaskKind::Graph,
        Task::Localization => TaskKind::Localization,
    };
    if args.scaling {
        let ms = [2, 4, 8, 16, 32, 64, 128, 256];
        let rows = scaling_table(&ms, 4096, args.steps.min(100))?;
        if args.json {
            let v: Vec<_> = rows
                .iter()
                .map(|r| {
                    serde_json::json!({
                        "agents": r.agents, "envs": r.envs,
                        "graph_all_pairs_ns": r.graph_all_pairs_ns,
                        "graph_cells_ns": r.graph_cells_ns,
                        "loc_all_pairs_ns": r.loc_all_pairs_ns,
                        "loc_cells_ns": r.loc_cells_ns,
                    })
                })
                .collect();
            println!("{}", serde_json::json!({ "scaling": v }));
        } else {
            println!("| M | envs | graph all-pairs ns | graph cells ns | loc all-pairs ns | loc cells ns |");
            println!("|---|---|---|---|---|---|");
            for r in rows {
                println!(
                    "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} |",
                    r.agents,
                    r.envs,
                    r.graph_all_pairs_ns,
                    r.graph_cells_ns,
                    r.loc_all_pairs_ns,
                    r.loc_cells_ns
                );
            }
        }
        return Ok(());
    }
    let rate = bench_env(task, args.agents, args.envs, args.steps, args.threads)?;
    let with_outputs = if args.outputs {
        Some(bench_env_spec(
            WorldSpec::paper(task, args.agents),
            args.envs,
            args.steps,
            args.threads,
            true,
        )?)
    } else {
        None
    };
    if args.json {
        let mut v = serde_json::json!({ "agent_steps_per_s": rate });
        if let Some(w) = with_outputs {
            v["agent_steps_per_s_with_outputs"] = serde_json::json!(w);
        }
        println!("{v}");
    } else {
        println!("{:.0} agent-steps/s", rate);
        if let Some(w) = with_outputs {
            println!("{w:.0} agent-steps/s with actor inputs and critic states written");
        }
    }
    Ok(())
}
