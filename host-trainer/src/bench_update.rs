//! `bench-update`: updates per second of the guided DDPG step at graph-task sizes.
//!
//! Graph task dimensions: one agent's history is η = 10 frames of 23 values (21 histogram bins
//! and the previous 2-component action), the global state is 6 values per agent (cos/sin of x
//! and y on the torus, cos/sin of the heading). Batches are uniform noise: the cost of an
//! update does not depend on the values.

use crate::ddpg::{Batch, DdpgConfig, GuidedDdpg};
use crate::nn::Compute;
use crate::train::{Preset, Task, TrainConfig};
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;
use std::time::Instant;

/// Graph task: η = 10 frames × (21 histogram bins + 2 action values).
pub const GRAPH_HISTORY_DIM: usize = 10 * 23;
/// Graph task: global state values per agent.
pub const GRAPH_STATE_PER_AGENT: usize = 6;

/// Distinct random batches cycled through, so the timing does not ride on one cache-hot batch.
const BATCH_POOL: usize = 8;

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

/// What `bench-update` measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchUpdateReport {
    /// Timed updates per wall-clock second.
    pub updates_per_s: f64,
    /// Agents M.
    pub agents: usize,
    /// Transitions per update.
    pub batch: usize,
    /// Actor hidden widths.
    pub actor: Vec<usize>,
    /// Critic hidden widths.
    pub critic: Vec<usize>,
    /// Global state size.
    pub state_dim: usize,
    /// One agent's history size.
    pub history_dim: usize,
    /// Threads allowed.
    pub threads: usize,
    /// Timed updates.
    pub updates: usize,
    /// Seconds the timed updates took.
    pub seconds: f64,
    /// Actor parameters.
    pub actor_params: usize,
    /// Critic parameters.
    pub critic_params: usize,
}

/// The learner configuration `bench-update` times.
pub fn bench_config(args: &BenchUpdateArgs) -> DdpgConfig {
    DdpgConfig {
        actor_hidden: args.actor.clone(),
        critic_hidden: args.critic.clone(),
        batch: args.batch,
        ..DdpgConfig::from_train(
            &TrainConfig::preset(Preset::Paper, Task::Graph, args.agents),
            GRAPH_STATE_PER_AGENT * args.agents,
            GRAPH_HISTORY_DIM,
        )
    }
}

/// Runs the benchmark and prints its report.
pub fn run(args: &BenchUpdateArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.agents > 0 && args.batch > 0,
        "agents and batch must be positive"
    );
    if args.threads > 1 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(args.threads)
            .build_global()
            .context("starting the thread pool")?;
    }
    let config = bench_config(args);
    let mut learner = GuidedDdpg::new(config.clone(), args.seed);
    learner.set_compute(Compute::with_threads(args.threads));
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed ^ 0x5eed);
    let batches: Vec<Batch> = (0..BATCH_POOL)
        .map(|_| Batch::random(&config, &mut rng))
        .collect();

    for i in 0..args.warmup {
        learner.update(&batches[i % BATCH_POOL])?;
    }
    let bar = ProgressBar::new(args.updates as u64).with_style(
        ProgressStyle::with_template("bench-update {bar:40} {pos}/{len} {per_sec} eta {eta}")
            .context("progress template")?,
    );
    let start = Instant::now();
    for i in 0..args.updates {
        learner.update(&batches[i % BATCH_POOL])?;
        if i % 64 == 63 {
            bar.inc(64);
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let report = BenchUpdateReport {
        updates_per_s: args.updates as f64 / seconds,
        agents: args.agents,
        batch: args.batch,
        actor: args.actor.clone(),
        critic: args.critic.clone(),
        state_dim: config.state_dim,
        history_dim: config.history_dim,
        threads: args.threads,
        updates: args.updates,
        seconds,
        actor_params: learner.actor().params().len(),
        critic_params: learner.critic().params().len(),
    };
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
