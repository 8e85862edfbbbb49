//! `train`: resolves the config (preset, then `--config FILE`, then flags), trains, runs the
//! robot stage (the best checkpoint fine-tuned in the Kilobot model, `RUN/robot/`, when
//! `robot_finetune_episodes > 0`), exports the final policy into the run directory
//! (`policy.kpol`, `policy.hex`, `policy.h`, `policy.manifest.json`, `policy.report.json`:
//! train → export → firmware in the loop; skip it with `--no-export`; after a robot stage the
//! policy is its candidate whose firmware scores best in the Kilobot world, `export::select`),
//! and prints where the run went.

use crate::eval_cmd::load_checkpoint_actor;
use crate::export::select::{select_for_robot, Selection, DEFAULT_SELECTION_EPISODES};
use crate::export::{self, ExportOptions, ExportReport};
use crate::train::checkpoint;
use crate::train::config::{Observation, Preset, Task, TrainConfig, TrainWorld};
use crate::train::{train, CriticInput, TrainOptions, TrainOutcome};
use crate::BadInput;
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `train`.
#[derive(Debug, Clone, Default, Args)]
pub struct TrainArgs {
    /// Task (default graph).
    #[arg(long, value_enum)]
    pub task: Option<Task>,
    /// Agents M (default 4).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Hyperparameter defaults (default firmware: the robot-sized actor).
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// A TOML file overriding any field of the config (see `config.toml` in a run directory).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run directory (default `runs/<task>-<agents>-<preset>[-variant]-seed<seed>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in `--out` (or the default directory) from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Stop after this many episodes.
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Stop after this many minutes of wall time (0: no limit).
    #[arg(long)]
    pub minutes: Option<f64>,
    /// The critic's input: the global state (guided) or the agents' histories (non-guided).
    #[arg(long, value_enum)]
    pub critic_input: Option<CriticInput>,
    /// The actor's observation (no-communication: the localization baseline).
    #[arg(long, value_enum)]
    pub observation: Option<Observation>,
    /// The training world (kilobot: the paper world with the robot's bodies, leg pivots,
    /// motor and distance noise and sensing lag).
    #[arg(long, value_enum)]
    pub world: Option<TrainWorld>,
    /// Fine-tune: start from this checkpoint's networks (same shapes; fresh optimisers,
    /// replay and episode count).
    #[arg(long)]
    pub init_from: Option<PathBuf>,
    /// With `--init-from`: take only its actor, with fresh critics, so the checkpoint may come
    /// from another swarm size (a curriculum, e.g. a 3-agent actor trained on with 6 agents).
    #[arg(long, requires = "init_from")]
    pub init_actor_only: bool,
    /// Evaluate on this many agents instead of the training swarm (`best.safetensors` and the
    /// learning curve then follow the transfer, e.g. `--agents 6 --eval-agents 8`).
    #[arg(long)]
    pub eval_agents: Option<usize>,
    /// Episodes of the robot stage after a paper-world run (default: the preset's, 1,000 for
    /// firmware; 0 skips it). With `--resume` it adds a stage to a finished run, or lengthens
    /// its stage.
    #[arg(long)]
    pub robot_episodes: Option<usize>,
    /// Do not export the best checkpoint as a policy image at the end.
    #[arg(long)]
    pub no_export: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What `train` prints.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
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
    /// The export of the final policy: the robot stage's best checkpoint, or the run's
    /// (absent with `--no-export`).
    pub export: Option<ExportReport>,
    /// `RUN/report/REPORT.md`: the run's learning curve, cross-evaluation on other swarm
    /// sizes and Kilobot-world robustness of its image (absent with `--no-export`, or when the
    /// report failed: its error is printed and the run and image are kept).
    pub report: Option<PathBuf>,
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
    /// Its starting point: the paper-world policy's evaluation in the Kilobot model.
    pub start_eval: crate::train::metrics::EvalSummary,
    /// Episode of its best evaluation (in the Kilobot model).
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
) -> anyhow::Result<Option<TrainOutcome>> {
    let best = best_or_final(outcome);
    let Some(config) = cfg.robot_stage(&best) else {
        return Ok(None);
    };
    let out = outcome.run_dir.join(ROBOT_STAGE_DIR);
    let resume = out.join(crate::train::checkpoint::CHECKPOINT).exists();
    if progress {
        eprintln!(
            "robot stage: fine-tuning {} in the Kilobot model for {} episodes ({})",
            best.display(),
            config.episodes,
            out.display()
        );
    }
    train(&TrainOptions {
        config,
        out,
        resume,
        progress,
    })
    .map(Some)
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
) -> anyhow::Result<ExportReport> {
    let source = source.unwrap_or_else(|| best_or_final(outcome));
    let (cfg, actor) = load_checkpoint_actor(&source)?;
    let opts = ExportOptions {
        progress,
        ..ExportOptions::after_training(&outcome.run_dir, &cfg, source)
    };
    export::export(&actor, &cfg, &opts)
}

/// Resolves the config and options from the command line.
pub fn options(args: &TrainArgs) -> anyhow::Result<TrainOptions> {
    let config = if args.resume {
        let conflicting = args.task.is_some()
            || args.agents.is_some()
            || args.preset.is_some()
            || args.config.is_some()
            || args.seed.is_some()
            || args.critic_input.is_some()
            || args.observation.is_some()
            || args.world.is_some()
            || args.init_from.is_some()
            || args.init_actor_only
            || args.eval_agents.is_some();
        if conflicting && args.out.is_some() {
            return Err(BadInput(
                "with --resume and --out only --episodes, --minutes and --robot-episodes may be given"
                    .into(),
            )
            .into());
        }
        let out = match &args.out {
            Some(out) => out.clone(),
            None => resolve(args)?.default_run_dir(),
        };
        let mut cfg = TrainConfig::load(&out.join("config.toml"))?;
        if let Some(e) = args.episodes {
            cfg.episodes = e;
        }
        if let Some(m) = args.minutes {
            cfg.minutes = m;
        }
        // A finished paper-world run can get a robot stage (or a longer one) afterwards.
        if let Some(n) = args.robot_episodes {
            cfg.robot_finetune_episodes = n;
        }
        cfg.validate()?;
        return Ok(TrainOptions {
            config: cfg,
            out,
            resume: true,
            progress: true,
        });
    } else {
        resolve(args)?
    };
    Ok(TrainOptions {
        out: args.out.clone().unwrap_or_else(|| config.default_run_dir()),
        config,
        resume: false,
        progress: true,
    })
}

fn resolve(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let text = match &args.config {
        Some(p) => Some(
            std::fs::read_to_string(p).map_err(|e| BadInput(format!("{}: {e}", p.display())))?,
        ),
        None => None,
    };
    let mut cfg =
        TrainConfig::from_toml_layers(text.as_deref(), args.preset, args.task, args.agents)?;
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(e) = args.episodes {
        cfg.episodes = e;
    }
    if let Some(m) = args.minutes {
        cfg.minutes = m;
    }
    if let Some(c) = args.critic_input {
        cfg.critic_input = c;
    }
    if let Some(o) = args.observation {
        cfg.observation = o;
    }
    if let Some(w) = args.world {
        cfg.world = w;
    }
    if let Some(p) = &args.init_from {
        cfg.init_from = Some(p.clone());
    }
    if args.init_actor_only {
        cfg.init_actor_only = true;
    }
    if let Some(n) = args.eval_agents {
        cfg.eval_agents = n;
    }
    if let Some(n) = args.robot_episodes {
        cfg.robot_finetune_episodes = n;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// Runs `train` and prints its result.
pub fn run(args: &TrainArgs) -> anyhow::Result<TrainOutcome> {
    let opts = options(args)?;
    let outcome = train(&opts)?;
    let robot = robot_stage(&outcome, &opts.config, opts.progress)?;
    let selection = match &robot {
        Some(r) if !args.no_export => {
            // A smoke run's stage (`train --episodes 2`) gets small counts, as its export does.
            let counts = if opts.config.robot_finetune_episodes < export::QUICK_RUN_EPISODES {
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
            let stage = checkpoint::candidates(&r.run_dir)?;
            let mut candidates = Vec::with_capacity(stage.len() + 1);
            if stage.first().map(|c| c.0) != Some(0) {
                candidates.push((0, best_or_final(&outcome)));
            }
            candidates.extend(stage);
            select_for_robot(&candidates, opts.config.seed, counts, opts.progress)?
        }
        _ => None,
    };
    let exported = if args.no_export {
        None
    } else {
        // The stage exports into the run's own folder: the image a robot should get.
        let last = robot.as_ref().map(|r| TrainOutcome {
            run_dir: outcome.run_dir.clone(),
            ..r.clone()
        });
        if let (Some(s), Some(r)) = (&selection, &robot) {
            crate::train::checkpoint::write_atomic(
                &r.run_dir.join(SELECTION_FILE),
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
        Some(_) => report_run(&outcome.run_dir, opts.progress),
        None => None,
    };
    let rec = &outcome.last_eval;
    let report = TrainReport {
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
        report: report_md,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "trained {} episodes ({} updates, {:.0} s) into {}: last eval {:.3}, best {:.3} at episode {} (random {:.3})",
            report.episodes,
            report.updates,
            report.wall_s,
            report.run_dir.display(),
            rec.eval.headline(),
            outcome.best_eval.eval.headline(),
            report.best_episode,
            report.random_baseline
        );
        if let Some(r) = &report.robot_stage {
            println!(
                "robot stage: {} episodes ({:.0} s) into {}: in the Kilobot model {:.3} at the start, best {:.3} at episode {}",
                r.episodes,
                r.wall_s,
                r.run_dir.display(),
                r.start_eval.headline(),
                r.best_eval.headline(),
                r.best_episode
            );
            if let Some(s) = &r.selection {
                let c = s.choice();
                println!(
                    "robot stage: exported the candidate of episode {} (firmware in the Kilobot world, {} validation episodes: {:.1}; the {} candidates: {})",
                    c.episode,
                    s.episodes,
                    c.kilobot_return,
                    s.trials.len(),
                    s.trials
                        .iter()
                        .map(|t| format!("{} → {:.1}", t.episode, t.kilobot_return))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        if let Some(e) = &report.export {
            print!("{}", e.table());
        }
        if let Some(r) = &report.report {
            println!("report: {}", r.display());
        }
    }
    Ok(outcome)
}

fn robot_report(o: &TrainOutcome, selection: Option<Selection>) -> RobotStageReport {
    let first = crate::report::discover::read_run(&o.run_dir)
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
fn report_run(run_dir: &std::path::Path, progress: bool) -> Option<PathBuf> {
    let opts = crate::report::ReportOptions {
        runs: run_dir.to_path_buf(),
        out: run_dir.join("report"),
        cross_episodes: RUN_REPORT_CROSS_EPISODES,
        robustness_episodes: RUN_REPORT_ROBUSTNESS_EPISODES,
        policies: Some(run_dir.to_path_buf()),
        seed: 0,
        progress,
    };
    match crate::report::report(&opts) {
        Ok(summary) => Some(summary.report),
        Err(e) => {
            eprintln!("warning: the run's report failed (run and image are kept): {e:#}");
            None
        }
    }
}
