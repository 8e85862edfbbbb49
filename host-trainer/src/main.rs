use clap::Parser;

fn main() -> anyhow::Result<()> {
    host_trainer::cli::run(host_trainer::cli::Cli::parse())
}
