//! `report`: the paper's evaluation of a folder of training runs as `OUT/REPORT.md` with PNG
//! charts (the steps are in [`crate::runs_report`]).

use crate::runs_report::{self, RunsReportOptions};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `report`.
#[derive(Debug, Clone, Args)]
pub struct ReportArgs {
    /// Folder searched recursively for run folders (`config.toml` + `metrics.jsonl`).
    #[arg(long)]
    pub runs: PathBuf,
    /// Output folder for `REPORT.md`, its PNG figures and exported images.
    #[arg(long)]
    pub out: PathBuf,
    /// Noise-free episodes per cross-evaluation cell and per 8-agent progression (0: skip).
    #[arg(long, default_value_t = runs_report::DEFAULT_CROSS_EPISODES)]
    pub cross_episodes: usize,
    /// Kilobot-world episodes per robustness condition (0: skip the robustness tables).
    #[arg(long, default_value_t = runs_report::DEFAULT_ROBUSTNESS_EPISODES)]
    pub robustness_episodes: usize,
    /// Folder of `.kpol` policy images for the robustness tables [default: `policies/` when
    /// it has any; otherwise each group's best checkpoint is exported into `OUT/policies/`].
    #[arg(long)]
    pub policies: Option<PathBuf>,
    /// Seed of every evaluation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Leave out the off-world grid (box, torus, open arena x turn and forward rates, with
    /// still and random baselines) beside each robustness table.
    #[arg(long)]
    pub no_off_world: bool,
}

impl ReportArgs {
    /// The library options these arguments ask for.
    pub fn options(&self) -> RunsReportOptions {
        RunsReportOptions {
            runs: self.runs.clone(),
            out: self.out.clone(),
            cross_episodes: self.cross_episodes,
            robustness_episodes: self.robustness_episodes,
            policies: self.policies.clone(),
            seed: self.seed,
            progress: true,
            off_world: !self.no_off_world,
        }
    }
}

/// Runs `report` and prints where it went (or the summary as JSON).
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let summary = runs_report::write_runs_report(&args.options())?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!(
            "{}: {} runs in {} groups, {} figures, {} robustness tables ({:.0} s)",
            summary.report.display(),
            summary.runs.len(),
            summary.groups.len(),
            summary.figures.len(),
            summary.robustness.len(),
            summary.timings.total_s
        );
    }
    Ok(())
}
