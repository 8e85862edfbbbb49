//! The command line: one subcommand per task, each with its own argument struct and module.
//! Add a subcommand by adding a variant to [`Command`] and an arm to [`run`].

use crate::bench_env::{self, BenchEnvArgs};
use crate::bench_update::{self, BenchUpdateArgs};
use crate::eval_cmd::{self, EvalArgs};
use crate::export_cmd::{self, ExportArgs};
use crate::fitl_cmd::{self, FitlArgs};
use crate::inspect_cmd::{self, InspectArgs};
use crate::report_cmd::{self, ReportArgs};
use crate::sweep_cmd::{self, SweepArgs};
use crate::train_cmd::{self, TrainArgs};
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
    /// Train a policy with guided DDPG (default: graph task, 4 agents, firmware preset).
    Train(TrainArgs),
    /// Evaluate a checkpoint, a policy image or a baseline.
    Eval(EvalArgs),
    /// Quantize a checkpoint's actor into a policy image (+ HEX, C header, manifest, report).
    Export(ExportArgs),
    /// Validate and summarise a policy image (`.kpol` or `.hex`).
    Inspect(InspectArgs),
    /// Time guided DDPG updates on random graph-task batches.
    BenchUpdate(BenchUpdateArgs),
    /// Time the paper world's batched environment step.
    BenchEnv(BenchEnvArgs),
    /// The paper's evaluation of a folder of runs: REPORT.md with figures and tables.
    Report(ReportArgs),
    /// Train every run of a TOML grid (the paper's evaluation), resumably, N at once.
    Sweep(SweepArgs),
    /// Firmware in the loop against float: the image as firmware in the Kilobot world vs its
    /// float checkpoint in the int8 network's place, same episodes; exit 1 past --max-loss.
    Fitl(FitlArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Train(args) => train_cmd::run(&args).map(|_| ()),
        Command::Eval(args) => eval_cmd::run(&args),
        Command::Export(args) => export_cmd::run(&args).map(|_| ()),
        Command::Inspect(args) => inspect_cmd::run(&args).map(|_| ()),
        Command::BenchUpdate(args) => bench_update::run(&args),
        Command::BenchEnv(args) => bench_env::run(&args),
        Command::Report(args) => report_cmd::run(&args).map(|_| ()),
        Command::Sweep(args) => sweep_cmd::run(&args),
        Command::Fitl(args) => fitl_cmd::run(&args).map(|_| ()),
    }
}
