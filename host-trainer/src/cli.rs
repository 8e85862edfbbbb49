//! The command line: one subcommand per task, each with its own argument struct and module.
//! Add a subcommand by adding a variant to [`Command`] and an arm to [`run`].

use crate::bench_update::{self, BenchUpdateArgs};
use clap::{Parser, Subcommand};

/// Guided swarm DDPG on the host.
#[derive(Debug, Parser)]
#[command(name = "host-trainer", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Time guided DDPG updates on random graph-task batches.
    BenchUpdate(BenchUpdateArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::BenchUpdate(args) => bench_update::run(&args),
    }
}
