//! Noise-free episodes of a trained checkpoint (float), a policy image (int8, through
//! `firmware::inference::forward`), or a baseline, on the paper world (or its robot model)
//! with any swarm size: what `eval` reports, and the random baseline other steps compare with.

use crate::train::checkpoint::load_checkpoint_actor;
use crate::train::config::{one_line, Observation, Task, TrainWorld};
use crate::train::metrics::{gathered_at, spread_at, EpisodeSpread, EvalSummary, Gathered};
use crate::train::policy::{input_mask, ActorPolicy};
use crate::BadInput;
use indicatif::ProgressBar;
use policy_format::{Capacity, PolicyView, MAX_LAYERS};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;
use sim_harness::paper::{
    run_episodes_i8, run_episodes_spec, EvalReport, WorldSpec, EVAL_BATCH_ENVS, HISTORY_CAP,
};
use sim_harness::rng::unit_f32;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Widest layer the int8 path runs (activation buffers on the host).
const INT8_WIDTH: usize = 1024;

/// Baselines from the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Baseline {
    /// Uniformly random actions within the bounds.
    Random,
    /// The no-communication localization policy (`õ = [l, d_T]`): a checkpoint trained with
    /// `train --task localization --observation no-communication`, given with `--checkpoint`.
    NoCommunication,
}

/// What to evaluate, on which world.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRequest {
    /// A training checkpoint: its actor runs in f32.
    pub checkpoint: Option<PathBuf>,
    /// A policy image (`.kpol`): runs the int8 firmware inference.
    pub policy: Option<PathBuf>,
    /// A baseline instead of a trained policy.
    pub baseline: Option<Baseline>,
    /// Task (default: the checkpoint's or image's; graph for the random baseline).
    pub task: Option<Task>,
    /// Agents (default: the checkpoint's; 4 otherwise). A policy runs on any swarm size.
    pub agents: Option<usize>,
    /// Episodes.
    pub episodes: usize,
    /// Episode `k` starts from world stream `k` of this seed.
    pub seed: u64,
    /// The world: the paper's, or its robot model (a quick proxy of the Kilobot world).
    pub world: TrainWorld,
    /// With the robot model: these of its effects switched off, to see what each costs.
    pub robot_off: Vec<RobotEffect>,
    /// Float inference (the only path for a checkpoint; a `.kpol` holds int8 weights only).
    pub float: bool,
    /// A checkpoint's actor sees only what this observation keeps (the rest of each frame
    /// zeroed), whatever it was trained with: an ablation, e.g. a policy trained with
    /// communication run without it. `None`: the observation it was trained with.
    pub observation: Option<Observation>,
    /// Agents start uniformly in a square of this side (world units) at the centre instead
    /// of over the whole torus: a swarm that starts gathered. `None`: the paper's start.
    pub start_square: Option<f32>,
    /// Report progress on stderr ([`crate::progress`]).
    pub progress: bool,
}

/// What an evaluation measured.
#[derive(Debug, Clone, Serialize)]
pub struct EvalOutput {
    /// `checkpoint`, `policy`, `random` or `no-communication`.
    pub source: String,
    /// The file evaluated, if any.
    pub path: Option<PathBuf>,
    /// `float` or `int8`.
    pub inference: &'static str,
    /// Task.
    pub task: Task,
    /// Agents.
    pub agents: usize,
    /// Seed.
    pub seed: u64,
    /// The figures.
    #[serde(flatten)]
    pub summary: EvalSummary,
    /// How the edges (graph) or the localized fraction (localization) spread over the
    /// episodes at each reported step.
    pub spread_at: BTreeMap<String, EpisodeSpread>,
    /// At each reported step, the share of episodes whose swarm is one sensing group, and the
    /// edges of those and of the rest.
    pub gathered_at: BTreeMap<String, Gathered>,
    /// Each episode's return, episode `k` first (episode `k` starts from world stream `k` of
    /// the seed, so two evaluations with the same seed pair episode by episode).
    pub episode_returns: Vec<f64>,
}

/// Two evaluations on the same episodes, compared episode by episode.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The first (`--checkpoint`, `--policy` or `--baseline`).
    pub a: EvalOutput,
    /// The second (`--against`).
    pub b: EvalOutput,
    /// Mean of the per-episode differences a − b.
    pub mean_difference: f64,
    /// Its standard error (from the paired differences).
    pub paired_standard_error: f64,
    /// Mean return of a over mean return of b (`None` when b's is not positive).
    pub ratio: Option<f64>,
}

/// Evaluates `a`, then `against` (a checkpoint, or a `.kpol` policy image) on the same task,
/// swarm, world and episodes, and pairs their returns episode by episode.
pub fn compare(a: &EvalRequest, against: &std::path::Path) -> anyhow::Result<Comparison> {
    let first = evaluate(a)?;
    let is_image = against.extension().is_some_and(|e| e == "kpol");
    let second = evaluate(&EvalRequest {
        checkpoint: (!is_image).then(|| against.to_path_buf()),
        policy: is_image.then(|| against.to_path_buf()),
        baseline: None,
        task: Some(first.task),
        agents: Some(first.agents),
        float: a.float && !is_image,
        // The second policy sees what it was trained with: `a` may be an ablation of it.
        observation: None,
        ..a.clone()
    })
    .map_err(|e| {
        let text = one_line(&e);
        match text.contains(&against.display().to_string()) {
            true => e,
            false => BadInput(format!("--against {}: {text}", against.display())).into(),
        }
    })?;
    // `paired(x, y)` is the mean of y − x: a − b here.
    let (mean_difference, paired_standard_error) =
        crate::export::outcome::paired(&second.episode_returns, &first.episode_returns);
    let (ma, mb) = (first.summary.mean_return, second.summary.mean_return);
    Ok(Comparison {
        mean_difference,
        paired_standard_error,
        ratio: (mb > 0.0).then(|| ma / mb),
        a: first,
        b: second,
    })
}

/// Uniformly random actions on `episodes` episodes of `spec` (the random baseline).
pub fn random_report(spec: WorldSpec, episodes: usize, seed: u64) -> anyhow::Result<EvalReport> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x7A4D_0000_BA5E);
    let (r_max, phi_max) = (spec.action.r_max(), spec.action.phi_max());
    run_episodes_spec(spec, episodes, seed, &mut |_, rows, out| {
        for a in out[..rows * 2].chunks_exact_mut(2) {
            a[0] = unit_f32(&mut rng) * r_max;
            a[1] = (2.0 * unit_f32(&mut rng) - 1.0) * phi_max;
        }
    })
}

fn bar(episodes: usize, horizon: usize, show: bool) -> anyhow::Result<ProgressBar> {
    let calls = episodes.div_ceil(EVAL_BATCH_ENVS) * horizon;
    crate::progress::bar(
        calls as u64,
        "eval {bar:30} {pos}/{len} steps [{elapsed_precise}]",
        show,
    )
}

/// Runs the evaluation `args` asks for.
pub fn evaluate(args: &EvalRequest) -> anyhow::Result<EvalOutput> {
    crate::limits::check_count("--episodes", args.episodes, crate::limits::MAX_EPISODES)?;
    if let Some(agents) = args.agents {
        crate::limits::check_agents("--agents", agents)?;
    }
    if !args.robot_off.is_empty() && args.world != TrainWorld::RobotModel {
        return Err(BadInput("--robot-off needs --world robot-model".into()).into());
    }
    let (source, path) = match (&args.checkpoint, &args.policy, args.baseline) {
        (Some(p), None, None) => ("checkpoint", Some(p.clone())),
        (None, Some(p), None) => ("policy", Some(p.clone())),
        (None, None, Some(Baseline::Random)) => ("random", None),
        (Some(p), None, Some(Baseline::NoCommunication)) => ("no-communication", Some(p.clone())),
        (None, None, Some(Baseline::NoCommunication)) => {
            return Err(BadInput(
                "--baseline no-communication needs --checkpoint of a run trained with \
                 `train --task localization --observation no-communication`"
                    .into(),
            )
            .into())
        }
        (Some(_), None, Some(Baseline::Random)) => {
            return Err(BadInput("--baseline random takes no --checkpoint".into()).into())
        }
        _ => {
            return Err(BadInput(
                "give one of --checkpoint FILE, --policy FILE.kpol or --baseline".into(),
            )
            .into())
        }
    };
    let show = args.progress;
    let (task, agents, inference, report) = match source {
        "checkpoint" | "no-communication" => {
            let path = path.as_deref().expect("checked");
            let (cfg, actor) = load_checkpoint_actor(path)?;
            if source == "no-communication" && cfg.observation != Observation::NoCommunication {
                return Err(BadInput(format!(
                    "{}: not a no-communication run (observation = {:?})",
                    path.display(),
                    cfg.observation
                ))
                .into());
            }
            let task = check_task(args.task, cfg.task)?;
            let agents = args.agents.unwrap_or(cfg.agents);
            let spec = ablated_world(task, agents, args)?;
            let seen = args.observation.unwrap_or(cfg.observation);
            let mut policy = ActorPolicy::new(actor, input_mask(&spec.obs, seen));
            let bar = bar(args.episodes, spec.horizon, show)?;
            let report = run_episodes_spec(spec, args.episodes, args.seed, &mut |x, rows, out| {
                policy.act(x, rows, out);
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            (task, agents, "float", report)
        }
        "policy" => {
            if args.observation.is_some() {
                return Err(BadInput(
                    "--observation needs --checkpoint: the int8 path runs the image as it is"
                        .into(),
                )
                .into());
            }
            if args.float {
                return Err(BadInput(
                    "--float needs --checkpoint: a .kpol holds int8 weights only".into(),
                )
                .into());
            }
            let path = path.as_deref().expect("checked");
            let bytes = crate::export::inspect::read_image(path)?;
            let (task, agents, report) = eval_image(&bytes, args, show)
                .map_err(|e| BadInput(format!("{}: {}", path.display(), one_line(&e))))?;
            (task, agents, "int8", report)
        }
        _ => {
            let task = args.task.unwrap_or(Task::Graph);
            let agents = args.agents.unwrap_or(4);
            let spec = ablated_world(task, agents, args)?;
            (
                task,
                agents,
                "float",
                random_report(spec, args.episodes, args.seed)?,
            )
        }
    };
    Ok(EvalOutput {
        source: source.into(),
        path,
        inference,
        task,
        agents,
        seed: args.seed,
        summary: EvalSummary::from_report(task, &report),
        spread_at: spread_at(task, &report),
        gathered_at: gathered_at(&report),
        episode_returns: report.returns,
    })
}

/// One effect of the robot model, to switch off for an ablation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotEffect {
    /// Bodies pass through each other.
    Bodies,
    /// Turns in place.
    Pivot,
    /// Every robot has the nominal speed and turn rate.
    Spread,
    /// No per-step motion or heading noise.
    MotionNoise,
    /// Exact distances.
    DistanceNoise,
    /// Neighbours observed where they are now.
    Lag,
}

impl RobotEffect {
    fn switch_off(self, m: &mut sim_harness::paper::RobotModel) {
        match self {
            RobotEffect::Bodies => m.body_diameter = 0.0,
            RobotEffect::Pivot => m.pivot_offset = 0.0,
            RobotEffect::Spread => (m.speed_spread, m.turn_spread) = (0.0, 0.0),
            RobotEffect::MotionNoise => (m.motion_noise, m.heading_noise) = (0.0, 0.0),
            RobotEffect::DistanceNoise => m.distance_noise = 0.0,
            RobotEffect::Lag => m.sensing_lag = false,
        }
    }
}

/// The evaluation world: the paper's for `task` and `agents`, with the request's robot model
/// less the effects it switches off, and its start square.
fn ablated_world(task: Task, agents: usize, args: &EvalRequest) -> anyhow::Result<WorldSpec> {
    let mut spec = WorldSpec::paper(task.kind(), agents);
    if let Some(s) = args.start_square {
        if !(s.is_finite() && s > 0.0 && s <= spec.side) {
            return Err(BadInput(format!(
                "--start-square {s}: must be within (0, {}], the {} task's torus side in \
                 world units",
                spec.side,
                task.name()
            ))
            .into());
        }
    }
    spec.robot = args.world.robot_model(&spec.obs);
    for effect in &args.robot_off {
        effect.switch_off(&mut spec.robot);
    }
    spec.start_square = args.start_square;
    Ok(spec)
}

fn check_task(asked: Option<Task>, trained: Task) -> anyhow::Result<Task> {
    match asked {
        Some(t) if t != trained => Err(BadInput(format!(
            "the policy was trained for the {} task, not {}",
            trained.name(),
            t.name()
        ))
        .into()),
        _ => Ok(trained),
    }
}

/// The int8 path: every agent's int8 history through `firmware::inference::forward`.
fn eval_image(
    bytes: &[u8],
    args: &EvalRequest,
    show: bool,
) -> anyhow::Result<(Task, usize, EvalReport)> {
    let view = PolicyView::parse(bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
    let meta = view.meta().clone();
    view.check_capacity(&Capacity {
        layers: MAX_LAYERS,
        input: HISTORY_CAP,
        width: INT8_WIDTH,
        frame: HISTORY_CAP,
    })
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let task = check_task(args.task, Task::from_kind(meta.task))?;
    let agents = args.agents.unwrap_or(4);
    let spec = WorldSpec {
        obs: meta.obs,
        action: meta.action,
        ..ablated_world(task, agents, args)?
    };
    spec.validate()?;
    let len = spec.input_len();
    let mut scratch = firmware::inference::Scratch::<INT8_WIDTH>::new();
    let bar = bar(args.episodes, spec.horizon, show)?;
    let report = run_episodes_i8(spec, args.episodes, args.seed, &mut |x, rows, out| {
        for r in 0..rows {
            let q = firmware::inference::forward(
                &view,
                (&x[r * len..(r + 1) * len], &[]),
                &mut scratch,
            );
            out[2 * r..2 * r + 2].copy_from_slice(&q.to_real(&meta.action));
        }
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    Ok((task, agents, report))
}
