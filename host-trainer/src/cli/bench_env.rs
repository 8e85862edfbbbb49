//! `bench-env`: agent-steps per second of the paper world ([`crate::bench_env`]).

use crate::bench_env::{measure, BenchEnvOptions};
use crate::train::config::Task;
use clap::Args;
use indicatif::ProgressBar;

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

/// Runs the benchmark and prints its report.
pub fn run(args: &BenchEnvArgs) -> anyhow::Result<()> {
    let spinner = ProgressBar::new_spinner().with_message("bench-env: timing steps");
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let report = measure(&BenchEnvOptions {
        task: args.task,
        agents: args.agents,
        envs: args.envs,
        steps: args.steps,
        threads: args.threads,
    });
    spinner.finish_and_clear();
    let report = report?;
    let rate = report.agent_steps_per_s;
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
