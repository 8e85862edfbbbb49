//! Agent-steps per second of the paper world
//! ([`sim_harness::paper::bench_env`]).

use crate::train::config::Task;
use serde::Serialize;

/// What to time.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchEnvOptions {
    /// Task.
    pub task: Task,
    /// Agents per environment.
    pub agents: usize,
    /// Environments stepped together.
    pub envs: usize,
    /// Steps per timed block.
    pub steps: usize,
    /// Threads.
    pub threads: usize,
}

/// What the timing measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchEnvReport {
    /// Agent-steps per second (best timed block).
    pub agent_steps_per_s: f64,
    /// Task.
    pub task: Task,
    /// Agents per environment.
    pub agents: usize,
    /// Environments.
    pub envs: usize,
    /// Steps per block.
    pub steps: usize,
    /// Threads.
    pub threads: usize,
}

/// Times the paper world's step as `args` asks.
pub fn measure(args: &BenchEnvOptions) -> anyhow::Result<BenchEnvReport> {
    use crate::limits::{check_agents, check_count, MAX_ENVS, MAX_HORIZON};
    check_agents("--agents", args.agents)?;
    check_count("--envs", args.envs, MAX_ENVS)?;
    check_count("--steps", args.steps, MAX_HORIZON)?;
    check_count("--threads", args.threads, 1024)?;
    let rate = sim_harness::paper::bench_env(
        args.task.kind(),
        args.agents,
        args.envs,
        args.steps,
        args.threads,
    )?;
    let report = BenchEnvReport {
        agent_steps_per_s: rate,
        task: args.task,
        agents: args.agents,
        envs: args.envs,
        steps: args.steps,
        threads: args.threads,
    };
    Ok(report)
}
