//! The paper-world evaluations of the report: the cross-evaluation matrix (paper Figs. 5, 9:
//! every group's best policy on every swarm size of the grid, plus the random policy) and the
//! episode progressions (Fig. 3: edges per step of 8 agents under policies trained with fewer).
//! All noise-free float episodes through `sim_harness::paper::run_episodes_spec`; every
//! policy at a swarm size runs the same episodes (world streams `0..episodes` of the seed).

use super::discover::Group;
use super::discover::GroupKey;
use crate::evaluate::random_report;
use crate::nn::Mlp;
use crate::train::checkpoint::load_checkpoint_actor;
use crate::train::config::{Task, TrainConfig};
use crate::train::metrics::EvalSummary;
use crate::train::policy::{input_mask, ActorPolicy};
use indicatif::ProgressBar;
use serde::Serialize;
use sim_harness::paper::{run_episodes_spec, EvalReport, WorldSpec, EVAL_BATCH_ENVS};
use std::path::PathBuf;
use std::time::Instant;

/// The swarm size of the paper's Fig. 3.
pub const PROGRESSION_AGENTS: usize = 8;
/// Policies whose progressions Fig. 3 shows (trained with 3 and with 6 agents).
pub const PROGRESSION_POLICIES: [usize; 2] = [3, 6];
/// The swarm sizes of the paper's Fig. 9 (localization policies run on 3, 5, 8 and 16
/// agents): the localization matrix has these columns besides the trained sizes.
pub const PAPER_LOCALIZATION_SIZES: [usize; 4] = [3, 5, 8, 16];
/// Mixed into the seed for the progression episodes.
pub const PROGRESSION_SALT: u64 = 0x0F16_0003_0000_0000;

/// A group's policy, loaded once.
#[derive(Debug, Clone)]
pub struct LoadedPolicy {
    /// The group's name.
    pub group: String,
    /// The checkpoint (`best.safetensors` of the best trial).
    pub checkpoint: PathBuf,
    /// Its config.
    pub config: TrainConfig,
    /// Its actor.
    pub actor: Mlp,
}

impl LoadedPolicy {
    /// The best trial's best checkpoint of `group`.
    pub fn of(group: &Group) -> anyhow::Result<Self> {
        let checkpoint = group.best_run().best_checkpoint();
        let (config, actor) = load_checkpoint_actor(&checkpoint)?;
        Ok(LoadedPolicy {
            group: group.name(),
            checkpoint,
            config,
            actor,
        })
    }

    /// The paper world for this policy's task with `agents` agents and its horizon.
    pub fn spec(&self, agents: usize) -> WorldSpec {
        spec(&self.config, agents)
    }

    /// Noise-free float episodes on `agents` agents.
    pub fn run(
        &self,
        agents: usize,
        episodes: usize,
        seed: u64,
        bar: &ProgressBar,
    ) -> anyhow::Result<EvalReport> {
        let spec = self.spec(agents);
        let mask = input_mask(&spec.obs, self.config.observation);
        let mut policy = ActorPolicy::new(self.actor.clone(), mask);
        run_episodes_spec(spec, episodes, seed, &mut |x, rows, out| {
            policy.act(x, rows, out);
            bar.inc(1);
        })
    }
}

/// The evaluation world: the paper's, with the run's horizon.
pub fn spec(config: &TrainConfig, agents: usize) -> WorldSpec {
    WorldSpec {
        horizon: config.horizon,
        ..WorldSpec::paper(config.task.kind(), agents)
    }
}

/// Policy calls (progress-bar steps) of `episodes` episodes of horizon `horizon`.
pub fn calls(episodes: usize, horizon: usize) -> u64 {
    (episodes.div_ceil(EVAL_BATCH_ENVS) * horizon) as u64
}

/// One policy (or the random baseline) on one swarm size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossCell {
    /// Agents evaluated with.
    pub agents: usize,
    /// The figures.
    #[serde(flatten)]
    pub summary: EvalSummary,
}

/// One policy on every swarm size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossRow {
    /// The group's name, or `random`.
    pub policy: String,
    /// Agents trained with (absent for the random baseline).
    pub trained_agents: Option<usize>,
    /// The checkpoint evaluated (absent for the random baseline).
    pub checkpoint: Option<PathBuf>,
    /// One cell per swarm size, in [`CrossMatrix::sizes`] order.
    pub cells: Vec<CrossCell>,
}

/// The cross-evaluation of one task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossMatrix {
    /// Task.
    pub task: Task,
    /// Swarm sizes (the agent counts of the task's groups).
    pub sizes: Vec<usize>,
    /// Episodes per cell.
    pub episodes: usize,
    /// Seed (episode `k` of every cell is world stream `k`).
    pub seed: u64,
    /// Steps per episode.
    pub horizon: usize,
    /// One row per group, then the random baseline.
    pub rows: Vec<CrossRow>,
}

/// Cross-evaluates `policies` (all of one task) on `sizes`, with the random policy as the
/// last row.
pub fn cross_evaluate(
    policies: &[&LoadedPolicy],
    sizes: &[usize],
    (episodes, seed): (usize, u64),
    bar: &ProgressBar,
) -> anyhow::Result<CrossMatrix> {
    let first = policies.first().expect("at least one policy");
    let task = first.config.task;
    let horizon = first.config.horizon;
    let mut rows = Vec::new();
    for p in policies {
        let cells = sizes
            .iter()
            .map(|&agents| {
                let report = p.run(agents, episodes, seed, bar)?;
                Ok(CrossCell {
                    agents,
                    summary: EvalSummary::from_report(task, &report),
                })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        rows.push(CrossRow {
            policy: p.group.clone(),
            trained_agents: Some(p.config.agents),
            checkpoint: Some(p.checkpoint.clone()),
            cells,
        });
    }
    let cells = sizes
        .iter()
        .map(|&agents| {
            let report = random_report(spec(&first.config, agents), episodes, seed)?;
            bar.inc(calls(episodes, horizon));
            Ok(CrossCell {
                agents,
                summary: EvalSummary::from_report(task, &report),
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    rows.push(CrossRow {
        policy: "random".into(),
        trained_agents: None,
        checkpoint: None,
        cells,
    });
    Ok(CrossMatrix {
        task,
        sizes: sizes.to_vec(),
        episodes,
        seed,
        horizon,
        rows,
    })
}

/// Edges per step of [`PROGRESSION_AGENTS`] agents under one policy, mean over episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Progression {
    /// The group's name.
    pub policy: String,
    /// Agents the policy was trained with.
    pub trained_agents: usize,
    /// Agents evaluated with.
    pub agents: usize,
    /// Episodes averaged.
    pub episodes: usize,
    /// Seed of the episodes.
    pub seed: u64,
    /// `mean_edges[t]`: edges after step `t` (`t = 0` is the initial state).
    pub mean_edges: Vec<f64>,
    /// Mean return.
    pub mean_return: f64,
}

impl Progression {
    /// Mean edges at step `t` (None past the horizon).
    pub fn at(&self, t: usize) -> Option<f64> {
        self.mean_edges.get(t).copied()
    }
}

/// Progressions of `policies` (graph task) on [`PROGRESSION_AGENTS`] agents.
pub fn progressions(
    policies: &[&LoadedPolicy],
    (episodes, seed): (usize, u64),
    bar: &ProgressBar,
) -> anyhow::Result<Vec<Progression>> {
    let seed = seed ^ PROGRESSION_SALT;
    policies
        .iter()
        .map(|p| {
            let report = p.run(PROGRESSION_AGENTS, episodes, seed, bar)?;
            Ok(Progression {
                policy: p.group.clone(),
                trained_agents: p.config.agents,
                agents: PROGRESSION_AGENTS,
                episodes,
                seed,
                mean_edges: report.mean_edges(),
                mean_return: report.mean_return(),
            })
        })
        .collect()
}

/// The columns of `task`'s cross-evaluation: the swarm sizes its policies were trained on,
/// and for localization also [`PAPER_LOCALIZATION_SIZES`]; ascending, each once.
pub fn cross_sizes(task: Task, trained: &[usize]) -> Vec<usize> {
    let mut v = trained.to_vec();
    if task == Task::Localization {
        v.extend(PAPER_LOCALIZATION_SIZES);
    }
    v.sort_unstable();
    v.dedup();
    v
}

/// The cross-evaluation of every task's policies on that task's swarm sizes (and, for
/// localization, [`PAPER_LOCALIZATION_SIZES`]), and the
/// progressions of the 3- and 6-agent guided graph policies; with the seconds each took.
pub fn evaluate_all(
    policies: &[LoadedPolicy],
    (episodes, seed): (usize, u64),
    progress: bool,
) -> anyhow::Result<(Vec<CrossMatrix>, Vec<Progression>, f64, f64)> {
    let s = Instant::now();
    let tasks = [Task::Graph, Task::Localization];
    let per_task = |task: Task| -> Vec<&LoadedPolicy> {
        policies.iter().filter(|p| p.config.task == task).collect()
    };
    let sizes_of = |task: Task| -> Vec<usize> {
        let trained: Vec<usize> = per_task(task).iter().map(|p| p.config.agents).collect();
        cross_sizes(task, &trained)
    };
    let total: u64 = tasks
        .iter()
        .map(|&task| {
            let ps = per_task(task);
            let sizes = sizes_of(task).len() as u64;
            let h = ps.first().map_or(0, |p| p.config.horizon);
            (ps.len() as u64 + 1) * sizes * calls(episodes, h)
        })
        .sum();
    let b = super::bar(progress, total, "cross-eval")?;
    let mut matrices = Vec::new();
    for task in tasks {
        let ps = per_task(task);
        if !ps.is_empty() {
            matrices.push(cross_evaluate(&ps, &sizes_of(task), (episodes, seed), &b)?);
        }
    }
    b.finish_and_clear();
    let cross_s = s.elapsed().as_secs_f64();

    let s = Instant::now();
    let chosen: Vec<&LoadedPolicy> = policies
        .iter()
        .filter(|p| {
            let k = GroupKey::of(&p.config);
            k.task == Task::Graph && k.is_guided_full() && PROGRESSION_POLICIES.contains(&k.agents)
        })
        .collect();
    let total: u64 = chosen
        .iter()
        .map(|p| calls(episodes, p.config.horizon))
        .sum();
    let b = super::bar(progress, total, "progression")?;
    let progs = progressions(&chosen, (episodes, seed), &b)?;
    b.finish_and_clear();
    Ok((matrices, progs, cross_s, s.elapsed().as_secs_f64()))
}
