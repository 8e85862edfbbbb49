//! The whole job behind `train`, as a function a program can call ([`run`]): the paper stage
//! (train, or resume), the robot stage (the best checkpoint fine-tuned in the robot model,
//! `RUN/robot/`, when `robot_finetune_episodes > 0`), the selection among the robot stage's
//! candidates by firmware return in the Kilobot world (`export::select`), the export of the
//! final policy into the run directory (`policy.kpol`, `policy.hex`, `policy.h`,
//! `policy.manifest.json`, `policy.report.json`) and the run's own report
//! (`RUN/report/REPORT.md`). Progress goes to a [`PipelineObserver`]; nothing here prints
//! except the progress bars the steps draw when asked to.

mod follow;

pub use follow::{train_observed, METRICS_FILE};

use crate::export::select::{select_for_robot, Selection, DEFAULT_SELECTION_EPISODES};
use crate::export::{self, ExportOptions, ExportOutcome};
use crate::train::checkpoint::{self, load_checkpoint_actor};
use crate::train::config::{Overrides, TrainConfig};
use crate::train::metrics::EvalRecord;
use crate::train::{TrainOptions, TrainOutcome};
use crate::BadInput;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Which training stage an evaluation belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// The run itself (in its configured world).
    Paper,
    /// The robot stage: fine-tuning in the robot model.
    Robot,
}

/// What the pipeline tells its caller while it works. Every method has an empty default, so
/// an observer implements only what it shows.
pub trait PipelineObserver: Sync {
    /// A stage recorded an evaluation (`record`), its best so far is `best`, and it trains
    /// to `total_episodes`.
    fn evaluated(&self, stage: Stage, record: &EvalRecord, best: &EvalRecord, total_episodes: u64) {
        let _ = (stage, record, best, total_episodes);
    }

    /// The robot stage starts from checkpoint `from`, for `episodes` episodes, in `dir`.
    fn robot_stage_starts(&self, from: &Path, episodes: usize, dir: &Path) {
        let _ = (from, episodes, dir);
    }

    /// A line worth telling the user: what a resume restored and from which file.
    fn note(&self, text: &str) {
        let _ = text;
    }

    /// The run's own report could not be written (the run and its image are kept).
    fn run_report_failed(&self, error: &anyhow::Error) {
        let _ = error;
    }
}

/// An observer that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl PipelineObserver for Silent {}

/// What to run: the training options, and whether to export (and report) at the end.
#[derive(Debug, Clone)]
pub struct PipelineRequest {
    /// The run: config, folder, resume, progress bars.
    pub train: TrainOptions,
    /// Export the final policy into the run folder and write the run's report.
    pub export: bool,
}

/// What the whole job did.
#[derive(Debug, Clone, Serialize)]
pub struct PipelineOutcome {
    /// The run directory.
    pub run_dir: PathBuf,
    /// The final checkpoint.
    pub checkpoint: PathBuf,
    /// Why it stopped.
    pub stopped: crate::train::StopReason,
    /// Episodes trained.
    pub episodes: u64,
    /// Updates applied.
    pub updates: u64,
    /// Wall-clock seconds (all sessions).
    pub wall_s: f64,
    /// The random policy's headline figure on the evaluation episodes.
    pub random_baseline: f64,
    /// The last evaluation.
    pub last_eval: crate::train::metrics::EvalSummary,
    /// The checkpoint of the best evaluation.
    pub best_checkpoint: PathBuf,
    /// Episode of the best evaluation.
    pub best_episode: u64,
    /// The best evaluation.
    pub best_eval: crate::train::metrics::EvalSummary,
    /// The robot stage (absent when the run has none).
    pub robot_stage: Option<RobotStageReport>,
    /// The export of the final policy: the robot stage's selected checkpoint, or the run's
    /// best (absent without export).
    pub export: Option<ExportOutcome>,
    /// `RUN/report/REPORT.md`: the run's learning curve, cross-evaluation on other swarm
    /// sizes and Kilobot-world robustness of its image (absent without export, or when the
    /// report failed: the observer hears why, and the run and image are kept).
    pub run_report: Option<PathBuf>,
}

/// What the robot stage did.
#[derive(Debug, Clone, Serialize)]
pub struct RobotStageReport {
    /// Its run directory (`RUN/robot`).
    pub run_dir: PathBuf,
    /// Episodes trained.
    pub episodes: u64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Its starting point: the paper-world policy's evaluation in the robot model.
    pub start_eval: crate::train::metrics::EvalSummary,
    /// Episode of its best evaluation (in the robot model).
    pub best_episode: u64,
    /// The best evaluation.
    pub best_eval: crate::train::metrics::EvalSummary,
    /// The choice among its candidate checkpoints by firmware return in the Kilobot world
    /// (absent when it kept none: a stage from before candidates existed, resumed).
    pub selection: Option<Selection>,
}

/// The robot stage's folder inside a run.
pub const ROBOT_STAGE_DIR: &str = "robot";
/// The record of the robot stage's selection (a [`Selection`], JSON) in its folder.
pub const SELECTION_FILE: &str = "selection.json";

/// Runs the robot stage of `outcome`'s run (trained with `cfg`) if it has one, resuming it
/// when its folder already holds a checkpoint, as after a kill.
pub fn robot_stage(
    outcome: &TrainOutcome,
    cfg: &TrainConfig,
    progress: bool,
    observer: &dyn PipelineObserver,
) -> anyhow::Result<Option<TrainOutcome>> {
    let best = best_or_final(outcome);
    let Some(config) = cfg.robot_stage(&best) else {
        return Ok(None);
    };
    let out = outcome.run_dir.join(ROBOT_STAGE_DIR);
    let resume = out.join(checkpoint::CHECKPOINT).exists();
    observer.robot_stage_starts(&best, config.episodes, &out);
    let opts = TrainOptions {
        config,
        out,
        resume,
        progress,
    };
    train_observed(&opts, Stage::Robot, observer).map(Some)
}

/// `outcome`'s best checkpoint, or its final one when it has none: where the robot stage
/// starts, and what `export_run` exports by default.
fn best_or_final(outcome: &TrainOutcome) -> PathBuf {
    if outcome.best_checkpoint.exists() {
        outcome.best_checkpoint.clone()
    } else {
        outcome.checkpoint.clone()
    }
}

/// Exports `source`, or else the run's best checkpoint (`best.safetensors`, or the final
/// checkpoint when there is none), into the run directory with every file
/// ([`ExportOptions::after_training`]).
pub fn export_run(
    outcome: &TrainOutcome,
    source: Option<PathBuf>,
    progress: bool,
) -> anyhow::Result<ExportOutcome> {
    let source = source.unwrap_or_else(|| best_or_final(outcome));
    let (cfg, actor) = load_checkpoint_actor(&source)?;
    let opts = ExportOptions {
        progress,
        ..ExportOptions::after_training(&outcome.run_dir, &cfg, source)
    };
    export::export(&actor, &cfg, &opts)
}

/// The training options for `overrides`: a new run in `out` (default: the config's run
/// folder), or with `resume` the run already in `out` (or the default folder), whose saved
/// config only the length values may change.
pub fn train_options(
    overrides: &Overrides,
    out: Option<PathBuf>,
    resume: bool,
    progress: bool,
) -> anyhow::Result<TrainOptions> {
    if !resume {
        let config = overrides.resolve()?;
        return Ok(TrainOptions {
            out: out.unwrap_or_else(|| config.default_run_dir()),
            config,
            resume: false,
            progress,
        });
    }
    if overrides.changes_more_than_length() && out.is_some() {
        return Err(BadInput(
            "with --resume and --out only --episodes, --minutes and --robot-episodes may be given"
                .into(),
        )
        .into());
    }
    let out = match out {
        Some(out) => out,
        None => overrides.resolve()?.default_run_dir(),
    };
    let mut config = TrainConfig::load(&out.join("config.toml"))?;
    overrides.lengthen(&mut config);
    config.validate()?;
    Ok(TrainOptions {
        config,
        out,
        resume: true,
        progress,
    })
}

/// Runs the whole job: the paper stage, the robot stage, the selection, the export and the
/// run's report.
pub fn run(
    request: &PipelineRequest,
    observer: &dyn PipelineObserver,
) -> anyhow::Result<PipelineOutcome> {
    let opts = &request.train;
    let outcome = train_observed(opts, Stage::Paper, observer)?;
    let robot = robot_stage(&outcome, &opts.config, opts.progress, observer)?;
    // A stage's candidates: the robot stage's, or those of a run that is itself a fine-tune in
    // the robot model (`train --world robot-model --init-from CKPT` with candidates kept).
    let tuned = &opts.config;
    let stage = match (&robot, &tuned.init_from) {
        (Some(r), _) => Some((r.run_dir.clone(), best_or_final(&outcome))),
        (None, Some(start))
            if tuned.world == crate::train::config::TrainWorld::RobotModel
                && tuned.robot_selection_candidates > 0 =>
        {
            Some((outcome.run_dir.clone(), start.clone()))
        }
        _ => None,
    };
    let selection = match &stage {
        Some((dir, start)) if request.export => {
            // A smoke run's stage (`train --episodes 2`) gets small counts, as its export does.
            let stage_episodes = match &robot {
                Some(_) => tuned.robot_finetune_episodes,
                None => tuned.episodes,
            };
            let counts = if stage_episodes < export::QUICK_RUN_EPISODES {
                (2, 2)
            } else {
                (
                    export::DEFAULT_CALIBRATION_EPISODES,
                    DEFAULT_SELECTION_EPISODES,
                )
            };
            // The stage's starting point competes too (as episode 0): when fine-tuning does not
            // help on the robot, the paper-world policy stays. The stage's own evaluation at
            // episode 0 holds the same actor, when it ranked among the kept ones.
            let kept = checkpoint::candidates(dir)?;
            let mut candidates = Vec::with_capacity(kept.len() + 1);
            if kept.first().map(|c| c.0) != Some(0) {
                candidates.push((0, start.clone()));
            }
            candidates.extend(kept);
            let mix = tuned.robot_worlds.as_ref();
            select_for_robot(&candidates, tuned.seed, counts, mix, opts.progress)?
        }
        _ => None,
    };
    let exported = if !request.export {
        None
    } else {
        // The stage exports into the run's own folder: the image a robot should get.
        let last = robot.as_ref().map(|r| TrainOutcome {
            run_dir: outcome.run_dir.clone(),
            ..r.clone()
        });
        if let (Some(s), Some((dir, _))) = (&selection, &stage) {
            checkpoint::write_atomic(
                &dir.join(SELECTION_FILE),
                serde_json::to_string_pretty(s)?.as_bytes(),
            )?;
        }
        let source = selection.as_ref().map(|s| s.choice().checkpoint.clone());
        Some(export_run(
            last.as_ref().unwrap_or(&outcome),
            source,
            opts.progress,
        )?)
    };
    let report_md = match exported {
        Some(_) => write_run_report(&outcome.run_dir, opts.progress, observer),
        None => None,
    };
    let rec = &outcome.last_eval;
    Ok(PipelineOutcome {
        run_dir: outcome.run_dir.clone(),
        checkpoint: outcome.checkpoint.clone(),
        stopped: outcome.stopped,
        episodes: rec.episode,
        updates: rec.updates,
        wall_s: rec.wall_s,
        random_baseline: outcome.random_baseline,
        last_eval: rec.eval.clone(),
        best_checkpoint: outcome.best_checkpoint.clone(),
        best_episode: outcome.best_eval.episode,
        best_eval: outcome.best_eval.eval.clone(),
        robot_stage: robot.as_ref().map(|r| robot_report(r, selection.clone())),
        export: exported,
        run_report: report_md,
    })
}

fn robot_report(o: &TrainOutcome, selection: Option<Selection>) -> RobotStageReport {
    let first = crate::runs_report::discover::read_run(&o.run_dir)
        .ok()
        .flatten()
        .and_then(|run| run.records.first().map(|r| r.eval.clone()))
        .unwrap_or_else(|| o.best_eval.eval.clone());
    RobotStageReport {
        run_dir: o.run_dir.clone(),
        episodes: o.last_eval.episode,
        wall_s: o.last_eval.wall_s,
        start_eval: first,
        best_episode: o.best_eval.episode,
        best_eval: o.best_eval.eval.clone(),
        selection,
    }
}

/// Episodes per cross-evaluation cell of the report `train` writes.
const RUN_REPORT_CROSS_EPISODES: usize = 100;
/// Kilobot episodes per robustness condition of that report.
const RUN_REPORT_ROBUSTNESS_EPISODES: usize = 5;

/// The run's own report (`RUN/report/`), over the run folder and the image just exported.
fn write_run_report(
    run_dir: &Path,
    progress: bool,
    observer: &dyn PipelineObserver,
) -> Option<PathBuf> {
    let opts = crate::runs_report::RunsReportOptions {
        runs: run_dir.to_path_buf(),
        out: run_dir.join("report"),
        cross_episodes: RUN_REPORT_CROSS_EPISODES,
        robustness_episodes: RUN_REPORT_ROBUSTNESS_EPISODES,
        policies: Some(run_dir.to_path_buf()),
        seed: 0,
        progress,
        // The run's own report keeps to its robustness table; `report` adds the grid.
        off_world: false,
    };
    match crate::runs_report::write_runs_report(&opts) {
        Ok(summary) => Some(summary.report),
        Err(e) => {
            observer.run_report_failed(&e);
            None
        }
    }
}
