//! Updates per second of the guided DDPG step at graph-task sizes.
//!
//! Graph task dimensions: one agent's history is η = 10 frames of 23 values (21 histogram bins
//! and the previous 2-component action), the global state is 6 values per agent (cos/sin of x
//! and y on the torus, cos/sin of the heading). Batches are uniform noise: the cost of an
//! update does not depend on the values.

use crate::ddpg::{Batch, DdpgConfig, GuidedDdpg};
use crate::nn::Compute;
use crate::train::config::{Preset, Task, TrainConfig};
use anyhow::Context;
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

/// What to time.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchUpdateOptions {
    /// Agents M in the swarm.
    pub agents: usize,
    /// Transitions per update.
    pub batch: usize,
    /// Actor hidden widths (paper: 1024,512,256,128).
    pub actor: Vec<usize>,
    /// Critic hidden widths (paper: 512,256,128).
    pub critic: Vec<usize>,
    /// Threads for large matrix products (1: everything on the main thread).
    pub threads: usize,
    /// Timed updates.
    pub updates: usize,
    /// Untimed updates first (caches, page faults, CPU frequency).
    pub warmup: usize,
    /// Seed for networks and batches.
    pub seed: u64,
    /// Draw a progress bar on stderr ([`crate::progress`]).
    pub progress: bool,
}

/// What the timing measured.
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

/// The learner configuration timed: the paper preset's for the graph task with `agents`
/// agents, with these widths and batch.
pub fn bench_config(agents: usize, actor: &[usize], critic: &[usize], batch: usize) -> DdpgConfig {
    let paper = TrainConfig::preset(Preset::Paper, Task::Graph, agents);
    DdpgConfig {
        actor_hidden: actor.to_vec(),
        critic_hidden: critic.to_vec(),
        batch,
        ..DdpgConfig::from_train(&paper, GRAPH_STATE_PER_AGENT * agents, GRAPH_HISTORY_DIM)
    }
}

/// Times the updates `args` asks for.
pub fn measure(args: &BenchUpdateOptions) -> anyhow::Result<BenchUpdateReport> {
    use crate::limits::{check_agents, check_count, MAX_BATCH, MAX_HIDDEN_WIDTH};
    check_agents("--agents", args.agents)?;
    check_count("--batch", args.batch, MAX_BATCH)?;
    check_count("--updates", args.updates, 100_000_000)?;
    check_count("--threads", args.threads, 1024)?;
    for (flag, widths) in [("--actor", &args.actor), ("--critic", &args.critic)] {
        for &w in widths.iter() {
            check_count(flag, w, MAX_HIDDEN_WIDTH)?;
        }
    }
    if args.threads > 1 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(args.threads)
            .build_global()
            .context("starting the thread pool")?;
    }
    let config = bench_config(args.agents, &args.actor, &args.critic, args.batch);
    let mut learner = GuidedDdpg::new(config.clone(), args.seed);
    learner.set_compute(Compute::with_threads(args.threads));
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed ^ 0x5eed);
    let batches: Vec<Batch> = (0..BATCH_POOL)
        .map(|_| Batch::random(&config, &mut rng))
        .collect();

    for i in 0..args.warmup {
        learner.update(&batches[i % BATCH_POOL])?;
    }
    let bar = crate::progress::bar(
        args.updates as u64,
        "bench-update {bar:40} {pos}/{len} {per_sec} eta {eta}",
        args.progress,
    )?;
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
    Ok(report)
}
