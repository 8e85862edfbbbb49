//! Measuring the paper world's speed: agent-steps per second of [`BatchEnv::step`] under
//! uniformly random actions, and the per-agent cost across swarm sizes for both neighbour
//! searches (the evidence for [`super::CELL_LIST_MIN_AGENTS`]). Measurement only: nothing here
//! asserts a time.

use super::batch::BatchEnv;
use super::{NeighbourSearch, TaskKind, WorldSpec};
use crate::rng::{stream, unit_f32};
use std::time::{Duration, Instant};

/// Shortest total timed span: blocks of `steps` steps repeat until it has passed.
const MIN_TIMED: Duration = Duration::from_millis(500);
/// Fewest timed blocks.
const MIN_BLOCKS: usize = 3;
/// Distinct random action buffers cycled through (so drawing actions is not timed).
const ACTION_BUFFERS: usize = 8;

/// Agent-steps per second of [`BatchEnv::step`] for the paper's `task`: `envs` environments of
/// `agents` agents, `threads` threads, uniformly random actions within the bounds. Blocks of
/// `steps` steps (resets included where an episode ends) repeat for at least 0.5 s and 3
/// blocks; the best block counts (as Python's `timeit` does; `bench/numpy_env.py` measures the same way).
pub fn bench_env(
    task: TaskKind,
    agents: usize,
    envs: usize,
    steps: usize,
    threads: usize,
) -> anyhow::Result<f64> {
    bench_env_spec(WorldSpec::paper(task, agents), envs, steps, threads, false)
}

/// [`bench_env`] for any spec; with `outputs` each step also writes the actor inputs (f32
/// histories) and the global states, as a training loop does.
pub fn bench_env_spec(
    spec: WorldSpec,
    envs: usize,
    steps: usize,
    threads: usize,
    outputs: bool,
) -> anyhow::Result<f64> {
    let steps = steps.max(1);
    let mut env = BatchEnv::new(spec, envs, 0)?;
    env.set_threads(threads)?;
    let mut rng = stream(0, u64::MAX);
    let (r_max, phi_max) = (spec.action.r_max(), spec.action.phi_max());
    let buffers: Vec<Vec<f32>> = (0..ACTION_BUFFERS)
        .map(|_| {
            (0..env.rows())
                .flat_map(|_| {
                    let r = unit_f32(&mut rng) * r_max;
                    let phi = (unit_f32(&mut rng) * 2.0 - 1.0) * phi_max;
                    [r, phi]
                })
                .collect()
        })
        .collect();
    let mut histories = vec![
        0.0f32;
        if outputs {
            env.rows() * env.input_len()
        } else {
            0
        }
    ];
    let mut states = vec![0.0f32; if outputs { envs * env.state_dim() } else { 0 }];
    let mut k = 0;
    let mut block = |env: &mut BatchEnv, n: usize| {
        for _ in 0..n {
            if env.done() {
                env.reset();
            }
            env.step(&buffers[k % ACTION_BUFFERS]);
            k += 1;
            if outputs {
                env.write_histories_f32(&mut histories);
                env.write_states(&mut states);
            }
        }
    };
    block(&mut env, steps.min(50));
    env.reset();
    let mut best = f64::INFINITY;
    let mut total = Duration::ZERO;
    let mut blocks = 0;
    while total < MIN_TIMED || blocks < MIN_BLOCKS {
        let start = Instant::now();
        block(&mut env, steps);
        let took = start.elapsed();
        total += took;
        best = best.min(took.as_secs_f64());
        blocks += 1;
    }
    Ok((steps * env.rows()) as f64 / best.max(1e-12))
}

/// One row of [`scaling_table`]: nanoseconds per agent-step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalingRow {
    /// Agents M per environment.
    pub agents: usize,
    /// Environments E.
    pub envs: usize,
    /// Graph task, all pairs.
    pub graph_all_pairs_ns: f64,
    /// Graph task, cell list.
    pub graph_cells_ns: f64,
    /// Localization task, all pairs.
    pub loc_all_pairs_ns: f64,
    /// Localization task, cell list.
    pub loc_cells_ns: f64,
}

/// ns per agent-step for each swarm size in `agents`, with about `total_agents` agents in the
/// batch (E = total / M), single-threaded, `steps` steps per timed block.
pub fn scaling_table(
    agents: &[usize],
    total_agents: usize,
    steps: usize,
) -> anyhow::Result<Vec<ScalingRow>> {
    let ns = |task, m, envs, search| -> anyhow::Result<f64> {
        let spec = WorldSpec {
            search,
            ..WorldSpec::paper(task, m)
        };
        Ok(1e9 / bench_env_spec(spec, envs, steps, 1, false)?)
    };
    agents
        .iter()
        .map(|&m| {
            let envs = (total_agents / m.max(1)).max(1);
            Ok(ScalingRow {
                agents: m,
                envs,
                graph_all_pairs_ns: ns(TaskKind::Graph, m, envs, NeighbourSearch::AllPairs)?,
                graph_cells_ns: ns(TaskKind::Graph, m, envs, NeighbourSearch::CellList)?,
                loc_all_pairs_ns: ns(TaskKind::Localization, m, envs, NeighbourSearch::AllPairs)?,
                loc_cells_ns: ns(TaskKind::Localization, m, envs, NeighbourSearch::CellList)?,
            })
        })
        .collect()
}
