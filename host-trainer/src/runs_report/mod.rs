//! `report`: the paper's evaluation for a folder of training runs, as `OUT/REPORT.md` with PNG
//! figures beside it.
//!
//! [`report`] does, in order (everything from [`RunsReportOptions::seed`], so the same runs and
//! seed give the same report):
//! 1. **Discovery** ([`discover`]): run folders under `--runs`, grouped by their
//!    `config.toml` into experiments; the trials of a group are its seeds.
//! 2. **Learning curves** (paper Figs. 6, 7): the headline figure against episodes, mean ± 2σ
//!    over trials, one line per agent count, with the no-communication runs dashed and the
//!    random policy dotted; and guided vs non-guided (and guided with distances) per agent
//!    count (Fig. 8).
//! 3. **Cross-evaluation** (Figs. 5, 9; [`cross`]): each group's best policy (the trial with
//!    the best final evaluation, its `best.safetensors`) on every swarm size of the grid,
//!    `cross_episodes` noise-free episodes each, with the random policy; heat map and table.
//! 4. **Progressions** (Fig. 3): edges per step of 8 agents under the 3- and 6-agent graph
//!    policies, next to the numbers the paper states.
//! 5. **Robustness** ([`robustness`]): each policy image as firmware in the Kilobot world,
//!    one factor changed at a time, next to the float policy's paper-world figures; and the
//!    off-world grid ([`off_world`]): box, torus and open arena crossed with other turn and
//!    forward rates, beside standing-still and random baselines.
//! 6. **Wall-clock and machine** of every run, and the Markdown ([`markdown`]).

pub mod charts;
pub mod cross;
pub mod discover;
pub mod markdown;
pub mod off_world;
pub mod paper;
pub mod plot;
pub mod robustness;

#[cfg(test)]
mod tests;

use crate::evaluate::random_report;
use crate::train::config::Task;
use crate::train::metrics::EvalSummary;
use crate::BadInput;
use cross::{CrossMatrix, LoadedPolicy, Progression};
use discover::{CurvePoint, Group, GroupKey};
use indicatif::ProgressBar;
use robustness::RobustnessTable;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Default episodes per cross-evaluation cell (the paper's 500).
pub const DEFAULT_CROSS_EPISODES: usize = 500;
/// Default Kilobot episodes per robustness condition.
pub const DEFAULT_ROBUSTNESS_EPISODES: usize = 20;
/// Where shipped policy images are looked for by default.
pub const DEFAULT_POLICIES: &str = "policies";

/// What [`report`] does.
#[derive(Debug, Clone, PartialEq)]
pub struct RunsReportOptions {
    /// Folder searched (recursively) for run folders.
    pub runs: PathBuf,
    /// Output folder: `REPORT.md`, the PNGs, and `policies/` when images are exported.
    pub out: PathBuf,
    /// Episodes per cross-evaluation cell and per progression (0 skips both).
    pub cross_episodes: usize,
    /// Kilobot episodes per robustness condition (0 skips the robustness tables).
    pub robustness_episodes: usize,
    /// Folder of `*.kpol` images (default [`DEFAULT_POLICIES`] when it has any; otherwise
    /// every group's best checkpoint is exported into `OUT/policies/`).
    pub policies: Option<PathBuf>,
    /// Seed of every evaluation.
    pub seed: u64,
    /// Progress bars on stderr.
    pub progress: bool,
    /// With the robustness tables, the off-world grid ([`off_world`]) per image too.
    pub off_world: bool,
}

/// One experiment in the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupSummary {
    /// [`GroupKey::name`].
    pub name: String,
    /// What its trials share.
    #[serde(flatten)]
    pub key: GroupKey,
    /// Trial seeds.
    pub seeds: Vec<u64>,
    /// Most episodes any trial trained.
    pub episodes: u64,
    /// Final evaluation's headline figure, mean over trials.
    pub final_mean: f64,
    /// Twice its standard deviation over trials.
    pub final_two_sigma: f64,
    /// Best evaluation of any trial.
    pub best_headline: f64,
    /// The random policy's headline figure (mean over trials).
    pub random_baseline: Option<f64>,
    /// The group's policy: the best trial's best checkpoint.
    pub best_checkpoint: PathBuf,
    /// Learning curve, mean ± 2σ over trials.
    #[serde(skip)]
    pub curve: Vec<CurvePoint>,
}

/// One run's wall time and machine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRow {
    /// Run folder.
    pub dir: PathBuf,
    /// Its group.
    pub group: String,
    /// Its seed.
    pub seed: u64,
    /// Episodes trained.
    pub episodes: u64,
    /// Evaluations recorded.
    pub evaluations: usize,
    /// Wall-clock seconds of training.
    pub wall_s: f64,
    /// The machine (`run.json`), or the report host marked as assumed.
    pub machine: String,
    /// `run.json` or `metrics.jsonl`.
    pub source: &'static str,
    /// Final headline figure.
    pub final_headline: f64,
}

/// A figure written beside `REPORT.md`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figure {
    /// `learning-curves`, `guided`, `cross` or `progression`.
    pub kind: &'static str,
    /// File name inside the output folder.
    pub file: String,
    /// What it shows.
    pub caption: String,
}

/// Seconds spent in each part.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Timings {
    /// Discovery and grouping.
    pub discover_s: f64,
    /// Random baselines not recorded by the runs.
    pub baselines_s: f64,
    /// Cross-evaluation.
    pub cross_s: f64,
    /// Progressions.
    pub progressions_s: f64,
    /// Exporting images (when none were given).
    pub export_s: f64,
    /// Robustness tables.
    pub robustness_s: f64,
    /// Drawing and writing.
    pub write_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// What `report` prints with `--json` (and what `REPORT.md` is written from).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunsReportSummary {
    /// `OUT/REPORT.md`.
    pub report: PathBuf,
    /// The runs folder.
    pub runs_root: PathBuf,
    /// Seed.
    pub seed: u64,
    /// Episodes per cross-evaluation cell.
    pub cross_episodes: usize,
    /// Kilobot episodes per robustness condition.
    pub robustness_episodes: usize,
    /// Experiments.
    pub groups: Vec<GroupSummary>,
    /// Runs.
    pub runs: Vec<RunRow>,
    /// Figures.
    pub figures: Vec<Figure>,
    /// Cross-evaluations, one per task.
    pub cross: Vec<CrossMatrix>,
    /// Progressions of 8 agents.
    pub progressions: Vec<Progression>,
    /// The paper's stated numbers next to ours.
    pub paper: Vec<paper::PaperRow>,
    /// Robustness tables, one per image.
    pub robustness: Vec<RobustnessTable>,
    /// Things skipped or assumed.
    pub notes: Vec<String>,
    /// Seconds per part.
    pub timings: Timings,
}

/// A progress bar over `len` policy calls or swarm steps (hidden unless `show`).
pub(crate) fn bar(show: bool, len: u64, what: &str) -> anyhow::Result<ProgressBar> {
    crate::progress::bar(
        len,
        &format!(
            "report {what:<11} {{bar:30}} {{pos}}/{{len}} steps [{{elapsed_precise}}<{{eta_precise}}]"
        ),
        show,
    )
}

/// The report host, for runs without `run.json` (marked as assumed).
pub fn host_machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores")
}

fn summarize(g: &Group) -> GroupSummary {
    let (final_mean, final_two_sigma) = g.final_headline();
    GroupSummary {
        name: g.name(),
        key: g.key,
        seeds: g.seeds(),
        episodes: g.runs.iter().map(|r| r.episodes()).max().unwrap_or(0),
        final_mean,
        final_two_sigma,
        best_headline: g
            .runs
            .iter()
            .map(|r| r.best_headline())
            .fold(f64::NAN, f64::max),
        random_baseline: g.random_baseline(),
        best_checkpoint: g.best_run().best_checkpoint(),
        curve: g.curve(),
    }
}

/// Fills in the random baseline of runs that did not record one (the random policy on the
/// run's evaluation episodes, as `train` computes it).
fn fill_random_baselines(groups: &mut [Group]) -> anyhow::Result<()> {
    // (task, agents, horizon, episodes, seed) → baseline.
    type Key = (Task, usize, usize, usize, u64);
    let mut cache: Vec<(Key, f64)> = Vec::new();
    for run in groups.iter_mut().flat_map(|g| g.runs.iter_mut()) {
        if run.random_baseline.is_some() {
            continue;
        }
        let c = &run.config;
        let agents = c.evaluation_agents();
        let key = (c.task, agents, c.horizon, c.eval_episodes, c.eval_seed);
        let value = match cache.iter().find(|(k, _)| *k == key) {
            Some(&(_, v)) => v,
            None => {
                let spec = cross::spec(c, agents);
                let report = random_report(spec, c.eval_episodes, c.eval_seed)?;
                let v = EvalSummary::from_report(c.task, &report).headline();
                cache.push((key, v));
                v
            }
        };
        run.random_baseline = Some(value);
    }
    Ok(())
}

/// Runs the whole report (see the module docs) and writes `OUT/REPORT.md`.
pub fn write_runs_report(opts: &RunsReportOptions) -> anyhow::Result<RunsReportSummary> {
    let start = Instant::now();
    let mut t = Timings::default();
    let mut notes = Vec::new();
    let runs = discover::discover(&opts.runs, &mut notes)?;
    if runs.is_empty() {
        return Err(BadInput(format!(
            "{}: no run folders (a folder with config.toml and metrics.jsonl) found",
            opts.runs.display()
        ))
        .into());
    }
    let mut groups = discover::group(runs, &mut notes);
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| BadInput(format!("{}: {e}", opts.out.display())))?;
    t.discover_s = start.elapsed().as_secs_f64();

    let s = Instant::now();
    fill_random_baselines(&mut groups)?;
    t.baselines_s = s.elapsed().as_secs_f64();

    let mut policies: Vec<LoadedPolicy> = Vec::new();
    for g in &groups {
        match LoadedPolicy::of(g) {
            Ok(p) => policies.push(p),
            Err(e) => notes.push(format!("{}: no policy evaluated ({e:#})", g.name())),
        }
    }

    // Cross-evaluation and progressions.
    let (mut cross_all, mut progressions) = (Vec::new(), Vec::new());
    if opts.cross_episodes > 0 && !policies.is_empty() {
        let run = (opts.cross_episodes, opts.seed);
        (cross_all, progressions, t.cross_s, t.progressions_s) =
            cross::evaluate_all(&policies, run, opts.progress)?;
    }

    // Robustness.
    let mut robustness = Vec::new();
    if opts.robustness_episodes > 0 {
        let default_dir = Path::new(DEFAULT_POLICIES);
        let dir = match &opts.policies {
            Some(d) => Some(d.as_path()),
            None => default_dir.is_dir().then_some(default_dir),
        };
        let mut images = match dir {
            Some(d) => robustness::find_images(d, &mut notes)?,
            None => Vec::new(),
        };
        if images.is_empty() {
            if let Some(d) = dir {
                notes.push(format!(
                    "{}: no *.kpol images; exported the groups' best checkpoints",
                    d.display()
                ));
            }
            let s = Instant::now();
            let paper_episodes = opts.cross_episodes.max(1);
            images = robustness::export_images(
                &policies,
                &opts.out.join("policies"),
                (paper_episodes, opts.seed),
                opts.progress,
            )?;
            t.export_s = s.elapsed().as_secs_f64();
        }
        let s = Instant::now();
        let conditions = robustness::conditions(Default::default()).len() as u64;
        let mut total = 0u64;
        for im in &images {
            // The firmware, and the float checkpoint in its place when known.
            let actors = 1 + im.checkpoint.is_some() as u64;
            let grid = if opts.off_world {
                off_world::actors_per_image()
            } else {
                0
            };
            total += (actors * conditions + grid)
                * opts.robustness_episodes as u64
                * robustness::episode_steps(im)? as u64;
        }
        let b = bar(opts.progress, total, "robustness")?;
        for im in &images {
            let paper_episodes = opts.cross_episodes.max(opts.robustness_episodes);
            let run = (opts.robustness_episodes, paper_episodes, opts.seed);
            robustness.push(robustness::evaluate(im, run, opts.off_world, &b)?);
        }
        b.finish_and_clear();
        t.robustness_s = s.elapsed().as_secs_f64();
    }

    let s = Instant::now();
    let host = host_machine();
    let runs: Vec<RunRow> = groups
        .iter()
        .flat_map(|g| g.runs.iter().map(move |r| (g, r)))
        .map(|(g, r)| RunRow {
            dir: r.dir.clone(),
            group: g.name(),
            seed: r.config.seed,
            episodes: r.episodes(),
            evaluations: r.records.len(),
            wall_s: r.wall_s,
            machine: r
                .machine
                .clone()
                .unwrap_or_else(|| format!("not recorded (report host: {host})")),
            source: if r.has_run_json {
                "run.json"
            } else {
                "metrics.jsonl"
            },
            final_headline: r.final_headline(),
        })
        .collect();
    let mut summary = RunsReportSummary {
        report: opts.out.join("REPORT.md"),
        runs_root: opts.runs.clone(),
        seed: opts.seed,
        cross_episodes: opts.cross_episodes,
        robustness_episodes: opts.robustness_episodes,
        groups: groups.iter().map(summarize).collect(),
        runs,
        figures: Vec::new(),
        cross: cross_all,
        progressions,
        paper: Vec::new(),
        robustness,
        notes,
        timings: t,
    };
    summary.paper = paper::paper_rows(&summary);
    summary.figures = charts::draw(&summary, &opts.out)?;
    summary.timings.write_s = s.elapsed().as_secs_f64();
    summary.timings.total_s = start.elapsed().as_secs_f64();
    let text = markdown::render(&summary);
    crate::train::checkpoint::write_atomic(&summary.report, text.as_bytes())
        .map_err(|e| BadInput(format!("{}: {e:#}", summary.report.display())))?;
    Ok(summary)
}
