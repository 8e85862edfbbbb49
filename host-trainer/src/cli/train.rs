//! `train`: resolves the config (preset, then `--config FILE`, then flags) and runs the whole
//! job ([`crate::pipeline::run`]: paper stage, robot stage, selection, export, the run's
//! report), then prints where the run went. Off a terminal, each evaluation is a plain line
//! on stderr.

use crate::pipeline::{self, PipelineObserver, PipelineOutcome, PipelineRequest, Stage};
use crate::progress;
use crate::train::config::{CriticInput, Observation, Overrides, Preset, Task, TrainWorld};
use crate::train::metrics::EvalRecord;
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    /// How the actor reads the history (default: the preset's, dense: every layer over all of
    /// it; streaming: a frame encoder shared over the history, then the layers over its codes).
    #[arg(long, value_enum)]
    pub actor_layout: Option<ActorLayoutArg>,
    /// The training world (robot-model: the paper world with the robot's bodies, leg
    /// pivots, motor and distance noise and sensing lag; `kilobot` is its old name).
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

/// `--actor-layout`'s values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ActorLayoutArg {
    /// Every hidden layer over the whole history.
    Dense,
    /// A frame encoder shared over the history, then the hidden layers over its codes.
    Streaming,
}

impl ActorLayoutArg {
    fn layout(self) -> policy_format::ActorLayout {
        match self {
            Self::Dense => policy_format::ActorLayout::Dense,
            Self::Streaming => policy_format::ActorLayout::Streaming,
        }
    }
}

impl TrainArgs {
    /// The command line's layer of the config.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            task: self.task,
            agents: self.agents,
            preset: self.preset,
            config_file: self.config.clone(),
            seed: self.seed,
            episodes: self.episodes,
            minutes: self.minutes,
            critic_input: self.critic_input,
            observation: self.observation,
            actor_layout: self.actor_layout.map(ActorLayoutArg::layout),
            world: self.world,
            init_from: self.init_from.clone(),
            init_actor_only: self.init_actor_only,
            eval_agents: self.eval_agents,
            robot_episodes: self.robot_episodes,
        }
    }
}

/// What `train` shows while it works: the robot stage's start and a failed run report as
/// notes; off a terminal (where the progress bar is hidden) every evaluation as a line.
struct Notes {
    log_evaluations: bool,
    started: Instant,
}

impl PipelineObserver for Notes {
    fn evaluated(&self, stage: Stage, record: &EvalRecord, best: &EvalRecord, total: u64) {
        if !self.log_evaluations {
            return;
        }
        let stage = match stage {
            Stage::Paper => "",
            Stage::Robot => "robot stage: ",
        };
        eprintln!(
            "{stage}episode {}/{total}  eval {:.2} (best {:.2} at {})  {}",
            record.episode,
            record.eval.headline(),
            best.eval.headline(),
            best.episode,
            progress::duration(self.started.elapsed().as_secs_f64())
        );
    }

    fn robot_stage_starts(&self, from: &Path, episodes: usize, dir: &Path) {
        eprintln!(
            "robot stage: fine-tuning {} in the robot model for {episodes} episodes ({})",
            from.display(),
            dir.display()
        );
    }

    fn note(&self, text: &str) {
        eprintln!("{text}");
    }

    fn run_report_failed(&self, error: &anyhow::Error) {
        eprintln!("warning: the run's report failed (run and image are kept): {error:#}");
    }
}

/// Runs `train` and prints its result.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    let request = PipelineRequest {
        train: pipeline::train_options(&args.overrides(), args.out.clone(), args.resume, true)?,
        export: !args.no_export,
    };
    let notes = Notes {
        log_evaluations: !progress::stderr_is_terminal(),
        started: Instant::now(),
    };
    let outcome = pipeline::run(&request, &notes)?;
    if args.json {
        println!("{}", serde_json::to_string(&outcome)?);
    } else {
        print_outcome(&outcome);
    }
    if let Some(note) = time_cap_note(&request.train.config, &outcome) {
        eprintln!("{note}");
    }
    Ok(())
}

/// A warning when the time cap, not the episode count, ended the paper-world training: on a
/// slower or busier machine the same command then trains fewer episodes, another run than
/// the documented one.
fn time_cap_note(cfg: &crate::train::TrainConfig, o: &PipelineOutcome) -> Option<String> {
    (o.stopped == crate::train::StopReason::WallClock).then(|| {
        format!(
            "note: the time cap (--minutes {}) stopped training at episode {} of {}; a slower or \
             busier machine trains fewer, so this run differs from one that finished (--minutes 0: no cap)",
            cfg.minutes, o.episodes, cfg.episodes
        )
    })
}

fn print_outcome(o: &PipelineOutcome) {
    println!(
        "trained {} episodes ({} updates, {:.0} s) into {}: last eval {:.3}, best {:.3} at episode {} (random {:.3})",
        o.episodes,
        o.updates,
        o.wall_s,
        o.run_dir.display(),
        o.last_eval.headline(),
        o.best_eval.headline(),
        o.best_episode,
        o.random_baseline
    );
    if let Some(r) = &o.robot_stage {
        println!(
            "robot stage: {} episodes ({:.0} s) into {}: in the robot model {:.3} at the start, best {:.3} at episode {}",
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
    if let Some(e) = &o.export {
        print!("{}", e.table());
    }
    if let Some(r) = &o.run_report {
        println!("report: {}", r.display());
    }
}
