//! Running whole episodes: a one-environment convenience ([`PaperEnv`]) and the evaluation loop
//! ([`run_episodes`], [`run_episodes_i8`]) that the trainer and the evaluator share. A policy is
//! a closure from a batch of actor inputs to actions, so the float network, the int8 firmware
//! path and scripted baselines all fit behind it.

use super::batch::{AgentView, BatchEnv};
use super::{TaskKind, WorldSpec, HISTORY_CAP};
use firmware::history::History;

/// Environments simulated together by the evaluation loop (episode `k` always uses stream `k`,
/// however episodes are batched).
pub const EVAL_BATCH_ENVS: usize = 64;

/// A batched policy on the float path: `policy(inputs, rows, actions)` reads the dequantized
/// histories `[rows × input_len]` (oldest frame first) and writes `[rows × 2]` actions.
pub type FloatPolicy<'a> = dyn FnMut(&[f32], usize, &mut [f32]) + 'a;

/// A batched policy on the int8 path: the histories as the robot holds them.
pub type Int8Policy<'a> = dyn FnMut(&[i8], usize, &mut [f32]) + 'a;

/// What one step of a [`PaperEnv`] produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Reward of the step.
    pub reward: f32,
    /// Edges in the post-step state.
    pub edges: u32,
    /// Localized agents in the post-step state.
    pub localized: u32,
    /// The episode has run its `T` steps.
    pub done: bool,
}

/// One environment (a [`BatchEnv`] of one).
#[derive(Debug)]
pub struct PaperEnv {
    batch: BatchEnv,
}

impl PaperEnv {
    /// An environment of `spec` on stream 0 of `seed`, reset.
    pub fn new(spec: WorldSpec, seed: u64) -> anyhow::Result<Self> {
        Ok(PaperEnv {
            batch: BatchEnv::new(spec, 1, seed)?,
        })
    }

    /// The paper's setting for `task` with `agents` agents.
    pub fn paper(task: TaskKind, agents: usize, seed: u64) -> anyhow::Result<Self> {
        Self::new(WorldSpec::paper(task, agents), seed)
    }

    /// New episode.
    pub fn reset(&mut self) {
        self.batch.reset();
    }

    /// Executes `actions` (`[M × 2]`).
    pub fn step(&mut self, actions: &[f32]) -> StepInfo {
        self.batch.step(actions);
        StepInfo {
            reward: self.batch.rewards()[0],
            edges: self.batch.edges()[0],
            localized: self.batch.localized()[0],
            done: self.batch.done(),
        }
    }

    /// Agent `agent`'s history.
    pub fn history(&self, agent: usize) -> &History<HISTORY_CAP> {
        self.batch.history(0, agent)
    }

    /// Writes the actor inputs `[M × input_len]`.
    pub fn write_histories_f32(&self, out: &mut [f32]) {
        self.batch.write_histories_f32(out);
    }

    /// Writes the global state `[state_dim]`.
    pub fn write_state(&self, out: &mut [f32]) {
        self.batch.write_states(out);
    }

    /// The agents and target.
    pub fn view(&self) -> AgentView<'_> {
        self.batch.agent_view(0)
    }

    /// The underlying batch of one.
    pub fn batch(&self) -> &BatchEnv {
        &self.batch
    }

    /// The underlying batch of one, mutably.
    pub fn batch_mut(&mut self) -> &mut BatchEnv {
        &mut self.batch
    }
}

/// Per-episode results of an evaluation.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvalReport {
    /// Undiscounted return of each episode (sum of its `T` rewards).
    pub returns: Vec<f64>,
    /// `edges[k][t]`: edges in episode `k` at time `t`, `t = 0..=T` (`t = 0` is the initial
    /// state, `t = s` the state after step `s`).
    pub edges: Vec<Vec<u32>>,
    /// `localized_fraction[k][t]`: `Σ l^i / M` in episode `k` at time `t`, `t = 0..=T`.
    pub localized_fraction: Vec<Vec<f32>>,
    /// `groups[k][t]`: sensing groups in episode `k` at time `t` ([`BatchEnv::sensing_groups`];
    /// 1: gathered), `t = 0..=T`.
    pub groups: Vec<Vec<u32>>,
}

impl EvalReport {
    /// Mean return over episodes (0 for none).
    pub fn mean_return(&self) -> f64 {
        mean(self.returns.iter().copied())
    }

    /// Edges at each time, averaged over episodes.
    pub fn mean_edges(&self) -> Vec<f64> {
        curve(&self.edges, |&v| v as f64)
    }

    /// Localized fraction at each time, averaged over episodes.
    pub fn mean_localized_fraction(&self) -> Vec<f64> {
        curve(&self.localized_fraction, |&v| v as f64)
    }
}

fn mean(v: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = v.len();
    if n == 0 {
        0.0
    } else {
        v.sum::<f64>() / n as f64
    }
}

fn curve<T>(rows: &[Vec<T>], f: impl Fn(&T) -> f64) -> Vec<f64> {
    let len = rows.iter().map(Vec::len).min().unwrap_or(0);
    (0..len)
        .map(|t| mean(rows.iter().map(|r| f(&r[t]))))
        .collect()
}

/// Runs `episodes` noise-free episodes of the paper's `task` with `agents` agents, episode `k`
/// drawn from stream `k` of `seed`. `policy(inputs, rows, actions)` gets the dequantized
/// histories `[rows × input_len]` (oldest frame first) and writes `[rows × 2]` actions; it is
/// called once per step for up to [`EVAL_BATCH_ENVS`] environments × M agents at a time.
pub fn run_episodes(
    task: TaskKind,
    agents: usize,
    episodes: usize,
    seed: u64,
    policy: &mut FloatPolicy<'_>,
) -> anyhow::Result<EvalReport> {
    run_episodes_spec(WorldSpec::paper(task, agents), episodes, seed, policy)
}

/// [`run_episodes`] for any [`WorldSpec`].
pub fn run_episodes_spec(
    spec: WorldSpec,
    episodes: usize,
    seed: u64,
    policy: &mut FloatPolicy<'_>,
) -> anyhow::Result<EvalReport> {
    let mut inputs = Vec::new();
    run(spec, episodes, seed, |env, actions| {
        inputs.resize(env.rows() * env.input_len(), 0.0);
        env.write_histories_f32(&mut inputs);
        policy(&inputs, env.rows(), actions);
    })
}

/// [`run_episodes`] with the int8 histories as the robot holds them (`[rows × input_len]`,
/// oldest frame first): the firmware-inference path.
pub fn run_episodes_i8(
    spec: WorldSpec,
    episodes: usize,
    seed: u64,
    policy: &mut Int8Policy<'_>,
) -> anyhow::Result<EvalReport> {
    let mut inputs = Vec::new();
    run(spec, episodes, seed, |env, actions| {
        inputs.resize(env.rows() * env.input_len(), 0);
        env.write_histories_i8(&mut inputs);
        policy(&inputs, env.rows(), actions);
    })
}

fn run(
    spec: WorldSpec,
    episodes: usize,
    seed: u64,
    mut act: impl FnMut(&BatchEnv, &mut [f32]),
) -> anyhow::Result<EvalReport> {
    let mut report = EvalReport::default();
    let m = spec.agents as f32;
    let mut first = 0;
    while first < episodes {
        let n = EVAL_BATCH_ENVS.min(episodes - first);
        let mut env = BatchEnv::with_first_stream(spec, n, seed, first as u64)?;
        let mut returns = vec![0.0f64; n];
        let mut edges: Vec<Vec<u32>> = (0..n)
            .map(|_| Vec::with_capacity(spec.horizon + 1))
            .collect();
        let mut loc: Vec<Vec<f32>> = (0..n)
            .map(|_| Vec::with_capacity(spec.horizon + 1))
            .collect();
        let mut groups: Vec<Vec<u32>> = (0..n)
            .map(|_| Vec::with_capacity(spec.horizon + 1))
            .collect();
        let record = |env: &BatchEnv,
                      edges: &mut [Vec<u32>],
                      loc: &mut [Vec<f32>],
                      groups: &mut [Vec<u32>]| {
            for e in 0..env.envs() {
                edges[e].push(env.edges()[e]);
                loc[e].push(env.localized()[e] as f32 / m);
                groups[e].push(env.sensing_groups(e));
            }
        };
        record(&env, &mut edges, &mut loc, &mut groups);
        let mut actions = vec![0.0f32; env.rows() * 2];
        while !env.done() {
            act(&env, &mut actions);
            env.step(&actions);
            for (r, &x) in returns.iter_mut().zip(env.rewards()) {
                *r += x as f64;
            }
            record(&env, &mut edges, &mut loc, &mut groups);
        }
        report.returns.extend(returns);
        report.edges.extend(edges);
        report.localized_fraction.extend(loc);
        report.groups.extend(groups);
        first += n;
    }
    Ok(report)
}
