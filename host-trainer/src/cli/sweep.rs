//! `sweep`: trains every run of a TOML grid ([`crate::sweep`]) as child processes, lists them
//! (`--dry-run`), runs one of them (`--index`, for job arrays) or writes a Slurm job-array
//! script (`--emit-slurm`).

use crate::sweep::{self, Outcome, Plan, PlannedRun, RunnerOptions, Status};
use crate::BadInput;
use anyhow::Context;
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `sweep`.
#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// The grid (TOML: tasks, agents, trials or seeds, presets, critic_inputs, observations,
    /// episodes, minutes, export, `[train]`, `[[extra]]`; see `sweeps/paper.toml`).
    #[arg(long)]
    pub config: PathBuf,
    /// Runs at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The results tree (default `sweeps/<config file stem>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write a Slurm job-array script (one array task per run) to this file and stop.
    #[arg(long, conflicts_with_all = ["index", "dry_run"])]
    pub emit_slurm: Option<PathBuf>,
    /// Run only the I-th run of the grid (the order `--dry-run` lists).
    #[arg(long)]
    pub index: Option<usize>,
    /// List the runs (index, name, folder, status: done / partial / stale / new) and stop.
    #[arg(long)]
    pub dry_run: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Listed<'a> {
    index: usize,
    name: &'a str,
    dir: &'a Path,
    status: Status,
}

fn selected(plan: &Plan, index: Option<usize>) -> anyhow::Result<Vec<&PlannedRun>> {
    match index {
        None => Ok(plan.runs.iter().collect()),
        Some(i) if i < plan.runs.len() => Ok(vec![&plan.runs[i]]),
        Some(i) => Err(BadInput(format!(
            "--index {i}: the grid has {} runs (0..={})",
            plan.runs.len(),
            plan.runs.len() - 1
        ))
        .into()),
    }
}

fn emit_slurm(args: &SweepArgs, plan: &Plan, out: &Path, file: &Path) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("locating this binary")?;
    let config = std::fs::canonicalize(&args.config)
        .map_err(|e| BadInput(format!("{}: {e}", args.config.display())))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let out = std::fs::canonicalize(out)?;
    let stem = config.file_stem().unwrap_or_default().to_string_lossy();
    let text = sweep::slurm::script(plan, &exe, &config, &out, &format!("sweep-{stem}"));
    std::fs::write(file, text).with_context(|| format!("writing {}", file.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(file, std::fs::Permissions::from_mode(0o755))?;
    }
    if args.json {
        let v = serde_json::json!({"slurm": file, "array_tasks": plan.runs.len(), "out": out});
        println!("{v}");
    } else {
        println!(
            "wrote {}: {} array tasks (0-{}), logs in {}; submit with `sbatch {}`",
            file.display(),
            plan.runs.len(),
            plan.runs.len() - 1,
            out.display(),
            file.display()
        );
    }
    Ok(())
}

fn dry_run(args: &SweepArgs, plan: &Plan, out: &Path, runs: &[&PlannedRun]) -> anyhow::Result<()> {
    let listed: Vec<Listed> = runs
        .iter()
        .map(|r| Listed {
            index: r.index,
            name: &r.name,
            dir: &r.dir,
            status: sweep::record::status(r),
        })
        .collect();
    if args.json {
        let v = serde_json::json!({"out": out, "runs": listed, "notes": plan.notes});
        println!("{v}");
        return Ok(());
    }
    let width = listed.iter().map(|l| l.name.len()).max().unwrap_or(4);
    println!(
        "{:>5}  {:<7}  {:<width$}  folder",
        "index", "status", "name"
    );
    for l in &listed {
        println!(
            "{:>5}  {:<7}  {:<width$}  {}",
            l.index,
            l.status.name(),
            l.name,
            l.dir.display()
        );
    }
    let count = |s: Status| listed.iter().filter(|l| l.status == s).count();
    println!(
        "{} runs: {} done, {} partial, {} stale, {} new",
        listed.len(),
        count(Status::Done),
        count(Status::Partial),
        count(Status::Stale),
        count(Status::New)
    );
    Ok(())
}

/// Runs `sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| sweep::default_out(&args.config));
    let plan = sweep::load(&args.config, &out)?;
    if args.jobs == Some(0) {
        return Err(BadInput("--jobs must be at least 1".into()).into());
    }
    for n in &plan.notes {
        eprintln!("note: {n}");
    }
    if let Some(file) = &args.emit_slurm {
        return emit_slurm(args, &plan, &out, file);
    }
    let runs = selected(&plan, args.index)?;
    if args.dry_run {
        return dry_run(args, &plan, &out, &runs);
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let opts = RunnerOptions {
        jobs: if args.index.is_some() {
            1
        } else {
            args.jobs.unwrap_or(cores)
        },
        exe: std::env::current_exe().context("locating this binary")?,
    };
    let t0 = Instant::now();
    let results = sweep::run_all(&runs, &opts)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let count = |o: Outcome| results.iter().filter(|r| r.outcome == o).count();
    let (trained, skipped, failed) = (
        count(Outcome::Trained),
        count(Outcome::Skipped),
        count(Outcome::Failed),
    );
    if args.json {
        let v = serde_json::json!({
            "out": out, "runs": results, "trained": trained, "skipped": skipped,
            "failed": failed, "wall_s": wall_s,
        });
        println!("{v}");
    } else {
        println!(
            "sweep {}: {} runs: {trained} trained, {skipped} already done, {failed} failed ({wall_s:.1} s)",
            out.display(),
            results.len()
        );
    }
    if failed > 0 {
        let names: Vec<String> = results
            .iter()
            .filter(|r| r.outcome == Outcome::Failed)
            .map(|r| format!("#{} {}", r.index, r.name))
            .collect();
        return Err(crate::GateFailed(format!(
            "{failed} of {} runs failed: {}",
            results.len(),
            names.join(", ")
        ))
        .into());
    }
    Ok(())
}
