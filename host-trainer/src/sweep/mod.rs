//! `sweep`: the paper's evaluation as one command. A TOML grid (tasks × agent counts × seeds ×
//! presets × critic inputs × observations, plus `[[extra]]` grids) expands into runs
//! ([`grid`]); each run trains as a child process of this binary into its own folder of the
//! results tree, named as `train` names its default run directory (`<out>/graph-4-firmware-seed0/`),
//! so `report --runs <out>` finds every run by its `config.toml` and `metrics.jsonl`
//! ([`runner`]). A finished run gets `run.json` (the `train --json` report, the machine, the
//! command; [`record`]). `--emit-slurm` writes a job array over the same runs ([`slurm`]).
//!
//! # Order of the runs (what `--index I` and Slurm's array task `I` select)
//! The main grid first, then each `[[extra]]` grid in file order. Within a grid the runs are
//! nested loops, outermost first: `tasks`, `presets`, `critic_inputs`, `observations`,
//! `agents`, seeds (`0..trials` or `seeds`), each list in the order the file gives it, the
//! seed varying fastest. Combinations that cannot train (the graph task with the
//! no-communication observation) are left out with a note, and a run an extra grid repeats is
//! kept once, at its first position; the indices count the runs that remain (`--dry-run`
//! lists them). Editing the grid can renumber runs, never rename their folders.
//!
//! # Resume
//! The folder says where a run stands ([`record::Status`]): `run.json` present → done
//! (skipped); a checkpoint → partial (continued with `train --resume --episodes E --minutes M`,
//! which keeps the run's own `config.toml`); otherwise new (started from
//! `<run>/sweep-config.toml`, the resolved config). So running a killed sweep again with the
//! same command continues it. A partial run whose `config.toml` no longer matches the grid
//! (other than `episodes`, `minutes`, `threads`) is stale: left alone and reported as failed.
//! Interrupt a sweep with Ctrl-C (which reaches the children too); after a `kill -9` of the
//! sweep alone, its children run on until they finish.
//!
//! # Threads
//! With more than one job, every fresh run gets `threads = 1` (the jobs share the cores)
//! unless the grid's `[train]` sets `threads`; results are the same for either value.

pub mod grid;
pub mod record;
pub mod runner;
pub mod slurm;

#[cfg(test)]
mod tests;

pub use grid::{expand, load, Plan, PlannedRun};
pub use record::Status;
pub use runner::{run_all, Outcome, RunResult, RunnerOptions};

/// The default results tree for a grid file: `sweeps/<stem>/`.
pub fn default_out(config: &std::path::Path) -> std::path::PathBuf {
    let stem = config.file_stem().map(|s| s.to_string_lossy().into_owned());
    std::path::Path::new("sweeps").join(stem.unwrap_or_else(|| "sweep".into()))
}
