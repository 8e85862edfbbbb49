//! `bench-env`: agent-steps per second of the paper world
//! ([`sim_harness::paper::bench_env`]).

use crate::train::config::Task;
use crate::BadInput;
use clap::Args;
use indicatif::ProgressBar;
use serde::Serialize;

/// Arguments of `bench-env`.
#[derive(Debug, Clone, Args)]
pub struct BenchEnvArgs {
    /// Task.
    #[arg(long, value_enum, default_value = "graph")]
    pub task: Task,
    /// Agents per environment.
    #[arg(long, default_value_t = 8)]
    pub agents: usize,
    /// Environments stepped together.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Steps per timed block.
    #[arg(long, default_value_t = 500)]
    pub steps: usize,
    /// Threads.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What `bench-env` measured.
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

/// Runs the benchmark and prints its report.
pub fn run(args: &BenchEnvArgs) -> anyhow::Result<()> {
    if args.agents == 0 || args.envs == 0 || args.steps == 0 || args.threads == 0 {
        return Err(BadInput("agents, envs, steps and threads must be at least 1".into()).into());
    }
    let spinner = ProgressBar::new_spinner().with_message("bench-env: timing steps");
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let rate = sim_harness::paper::bench_env(
        args.task.kind(),
        args.agents,
        args.envs,
        args.steps,
        args.threads,
    )?;
    spinner.finish_and_clear();
    let report = BenchEnvReport {
        agent_steps_per_s: rate,
        task: args.task,
        agents: args.agents,
        envs: args.envs,
        steps: args.steps,
        threads: args.threads,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{:.0} agent-steps/s ({} task, {} agents × {} envs, {} steps per block, {} thread(s))",
            rate,
            args.task.name(),
            args.agents,
            args.envs,
            args.steps,
            args.threads
        );
    }
    Ok(())
}
