//! `bench-update`: updates per second of the guided DDPG step at graph-task sizes
//! ([`crate::bench_update`]).

use crate::bench_update::{measure, BenchUpdateOptions};
use clap::Args;

/// Arguments of `bench-update`.
#[derive(Debug, Clone, Args)]
pub struct BenchUpdateArgs {
    /// Agents M in the swarm.
    #[arg(long, default_value_t = 4)]
    pub agents: usize,
    /// Transitions per update.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Actor hidden widths (paper: 1024,512,256,128).
    #[arg(long, value_delimiter = ',', default_value = "64,32")]
    pub actor: Vec<usize>,
    /// Critic hidden widths (paper: 512,256,128).
    #[arg(long, value_delimiter = ',', default_value = "256,128")]
    pub critic: Vec<usize>,
    /// Threads for large matrix products (1: everything on the main thread).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Timed updates.
    #[arg(long, default_value_t = 2000)]
    pub updates: usize,
    /// Untimed updates first (caches, page faults, CPU frequency).
    #[arg(long, default_value_t = 20)]
    pub warmup: usize,
    /// Seed for networks and batches.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object on stdout instead of a line of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the benchmark and prints its report.
pub fn run(args: &BenchUpdateArgs) -> anyhow::Result<()> {
    let report = measure(&BenchUpdateOptions {
        agents: args.agents,
        batch: args.batch,
        actor: args.actor.clone(),
        critic: args.critic.clone(),
        threads: args.threads,
        updates: args.updates,
        warmup: args.warmup,
        seed: args.seed,
        progress: true,
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{:.1} updates/s ({} updates in {:.3} s; {} agents, batch {}, actor {:?} ({} params), \
             critic {:?} ({} params), {} thread(s))",
            report.updates_per_s,
            report.updates,
            report.seconds,
            report.agents,
            report.batch,
            report.actor,
            report.actor_params,
            report.critic,
            report.critic_params,
            report.threads
        );
    }
    Ok(())
}
