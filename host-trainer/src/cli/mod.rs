//! The command line: one subcommand per file, each parsing its arguments into the library's
//! request type, calling the library, and printing the result. Nothing below `cli` is needed
//! to use the library; nothing in the library knows about `cli` or clap.
//! Add a subcommand by adding a variant to [`Command`] and an arm to [`run`].

mod bench_env;
mod bench_update;
mod blend;
mod eval;
mod export;
mod firmware_vs_float;
mod inspect;
mod report;
mod sweep;
mod train;
mod values;

use clap::{Parser, Subcommand};

pub use bench_env::BenchEnvArgs;
pub use bench_update::BenchUpdateArgs;
pub use blend::BlendArgs;
pub use eval::EvalArgs;
pub use export::ExportArgs;
pub use firmware_vs_float::FirmwareVsFloatArgs;
pub use inspect::InspectArgs;
pub use report::ReportArgs;
pub use sweep::SweepArgs;
pub use train::TrainArgs;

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
    /// Quantize a checkpoint's actor into a policy image (+ HEX, C header, manifest, export
    /// record).
    Export(ExportArgs),
    /// Blend two checkpoints' actors in weight space (a fine-tune with its start): the
    /// actor (1 - W)·FROM + W·TO, the rest of TO.
    Blend(BlendArgs),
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
    /// The image as firmware in the Kilobot world vs its float checkpoint in the int8
    /// network's place, same episodes; exit 1 past --max-loss.
    #[command(name = "firmware-vs-float", alias = "fitl")]
    FirmwareVsFloat(FirmwareVsFloatArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Train(args) => train::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Inspect(args) => inspect::run(&args),
        Command::Blend(args) => blend::run(&args),
        Command::BenchUpdate(args) => bench_update::run(&args),
        Command::BenchEnv(args) => bench_env::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::FirmwareVsFloat(args) => firmware_vs_float::run(&args),
    }
}
