//! [`BatchEnv`]: E environments of M agents stepped together, optionally split across threads
//! by environment (each environment owns its generator, so results do not depend on the thread
//! count), with the flat buffers the trainer reads after each step.

use super::robot_model::{self, RobotModel};
use super::world::{Params, World};
use super::{TaskKind, WorldSpec, HISTORY_CAP};
use firmware::history::History;
use rayon::prelude::*;

/// E environments × M agents of the paper world, stepped as one batch.
///
/// Buffers are row-major: actions `[E × M × 2]` (`a_r, a_phi` per agent, environment-major),
/// actor inputs `[E × M × input_len]`, global states `[E × state_dim]`. All environments share
/// one clock: [`reset`](Self::reset) starts a new episode everywhere and
/// [`done`](Self::done) turns true after `T` steps.
pub struct BatchEnv {
    params: Params,
    /// A mixed batch's open-arena parameters (`RobotModel::open_share`), used by the worlds
    /// whose `open` is set.
    open: Option<Params>,
    worlds: Vec<World>,
    pool: Option<rayon::ThreadPool>,
    threads: usize,
    t: usize,
    rewards: Vec<f32>,
    edges: Vec<u32>,
    localized: Vec<u32>,
}

impl core::fmt::Debug for BatchEnv {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("BatchEnv")
            .field("spec", &self.params.spec)
            .field("envs", &self.worlds.len())
            .field("threads", &self.threads)
            .field("t", &self.t)
            .finish_non_exhaustive()
    }
}

impl BatchEnv {
    /// `envs` environments drawing from streams `0..envs` of `seed`, reset (step 0 observed).
    pub fn new(spec: WorldSpec, envs: usize, seed: u64) -> anyhow::Result<Self> {
        Self::with_first_stream(spec, envs, seed, 0)
    }

    /// `envs` environments drawing from streams `first..first + envs` of `seed`, reset. Lets
    /// a run split many episodes over several batches and still give episode `k` stream `k`.
    pub fn with_first_stream(
        spec: WorldSpec,
        envs: usize,
        seed: u64,
        first: u64,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(envs >= 1, "at least one environment");
        let params = Params::new(spec)?;
        let share = spec.robot.open_share;
        let open = match !spec.robot.open_arena && share > 0.0 {
            true => Some(Params::new(WorldSpec {
                robot: RobotModel {
                    open_arena: true,
                    open_share: 0.0,
                    ..spec.robot
                },
                ..spec
            })?),
            false => None,
        };
        let worlds = (0..envs)
            .map(|e| {
                let is_open = open.is_some() && robot_model::env_is_open(share, e);
                let p = open.as_ref().filter(|_| is_open).unwrap_or(&params);
                let mut w = World::new(p, seed, first + e as u64);
                w.open = is_open;
                w
            })
            .collect();
        let mut env = BatchEnv {
            params,
            open,
            worlds,
            pool: None,
            threads: 1,
            t: 0,
            rewards: vec![0.0; envs],
            edges: vec![0; envs],
            localized: vec![0; envs],
        };
        env.reset();
        Ok(env)
    }

    /// Runs steps on `threads` threads (1: the calling thread only). Results are identical for
    /// every thread count.
    pub fn set_threads(&mut self, threads: usize) -> anyhow::Result<()> {
        let threads = threads.max(1);
        self.pool = if threads == 1 {
            None
        } else {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()?,
            )
        };
        self.threads = threads;
        Ok(())
    }

    /// Threads used by [`step`](Self::step).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The world's definition.
    pub fn spec(&self) -> &WorldSpec {
        &self.params.spec
    }

    /// Environments E.
    pub fn envs(&self) -> usize {
        self.worlds.len()
    }

    /// Agents M per environment.
    pub fn agents(&self) -> usize {
        self.params.spec.agents
    }

    /// Actor rows, E × M.
    pub fn rows(&self) -> usize {
        self.envs() * self.agents()
    }

    /// Elements of one frame.
    pub fn frame_len(&self) -> usize {
        self.params.spec.obs.frame_len()
    }

    /// Elements of one actor input (η × frame length).
    pub fn input_len(&self) -> usize {
        self.params.spec.obs.input_len()
    }

    /// Elements of one environment's global state.
    pub fn state_dim(&self) -> usize {
        self.params.spec.state_dim()
    }

    /// The real value of one int8 step of each actor-input element (`input_len` entries).
    pub fn feature_scales(&self) -> &[f32] {
        &self.params.scales
    }

    /// Whether the cell list is in use.
    pub fn uses_cell_list(&self) -> bool {
        self.params.use_cells
    }

    /// Whether environment `env` is an open plane (the robot model's open arena, in every
    /// environment or in a mixed batch's share of them).
    pub fn env_is_open(&self, env: usize) -> bool {
        self.params.spec.robot.open_arena || self.worlds[env].open
    }

    /// New episode in every environment (each continues its own stream).
    pub fn reset(&mut self) {
        let (p, o) = (&self.params, &self.open);
        match &self.pool {
            Some(pool) => pool.install(|| {
                self.worlds
                    .par_iter_mut()
                    .for_each(|w| w.reset(of(p, o, w)))
            }),
            None => self.worlds.iter_mut().for_each(|w| w.reset(of(p, o, w))),
        }
        self.t = 0;
        self.gather();
    }

    /// Restarts every environment's stream from `seed` (environment e: stream `first + e`
    /// as constructed) and resets.
    pub fn reseed(&mut self, seed: u64, first: u64) {
        for (e, w) in self.worlds.iter_mut().enumerate() {
            w.reseed(seed, first + e as u64);
        }
        self.reset();
    }

    /// Executes `actions` (`[E × M × 2]`; clipped to the bounds) in every environment.
    ///
    /// # Panics
    /// If `actions` is shorter than `E × M × 2`.
    pub fn step(&mut self, actions: &[f32]) {
        let stride = self.agents() * 2;
        assert!(
            actions.len() >= stride * self.envs(),
            "actions: need {} floats, got {}",
            stride * self.envs(),
            actions.len()
        );
        let (p, o) = (&self.params, &self.open);
        match &self.pool {
            Some(pool) => pool.install(|| {
                self.worlds
                    .par_iter_mut()
                    .zip(actions.par_chunks(stride))
                    .for_each(|(w, a)| w.step(of(p, o, w), a))
            }),
            None => {
                for (w, a) in self.worlds.iter_mut().zip(actions.chunks(stride)) {
                    w.step(of(p, o, w), a);
                }
            }
        }
        self.t += 1;
        self.gather();
    }

    fn gather(&mut self) {
        for (e, w) in self.worlds.iter().enumerate() {
            self.rewards[e] = w.reward;
            self.edges[e] = w.edges;
            self.localized[e] = w.localized_count;
        }
    }

    /// Steps since the last reset.
    pub fn t(&self) -> usize {
        self.t
    }

    /// True once `T` steps have run since the last reset.
    pub fn done(&self) -> bool {
        self.t >= self.params.spec.horizon
    }

    /// Reward of the last step per environment (0 right after a reset).
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// Edges (pairs within the edge band) per environment in the current state.
    pub fn edges(&self) -> &[u32] {
        &self.edges
    }

    /// Sensing groups of environment `env` in the current state
    /// (connected components of the pairs within the comm radius): 1 once its agents
    /// have gathered within range of one another.
    pub fn sensing_groups(&self, env: usize) -> u32 {
        let w = &self.worlds[env];
        w.sensing_groups(of(&self.params, &self.open, w))
    }

    /// Localized agents (`Σ l^i`) per environment (0 for the graph task).
    pub fn localized(&self) -> &[u32] {
        &self.localized
    }

    /// Agent `agent`'s history ring in environment `env`.
    pub fn history(&self, env: usize, agent: usize) -> &History<HISTORY_CAP> {
        &self.worlds[env].histories[agent]
    }

    /// Agent `agent`'s newest frame (int8) in environment `env`.
    pub fn newest_frame(&self, env: usize, agent: usize) -> &[i8] {
        self.history(env, agent).newest()
    }

    /// Writes every agent's history as int8, oldest frame first: `[E × M × input_len]`.
    pub fn write_histories_i8(&self, out: &mut [i8]) {
        let n = self.agents() * self.input_len();
        let (p, open) = (&self.params, &self.open);
        for (w, o) in self.worlds.iter().zip(out.chunks_exact_mut(n)) {
            w.write_histories_i8(of(p, open, w), o);
        }
    }

    /// Writes every agent's history dequantized (`q * feature_scale`), oldest frame first:
    /// `[E × M × input_len]`, the actor input.
    pub fn write_histories_f32(&self, out: &mut [f32]) {
        let n = self.agents() * self.input_len();
        let (p, open) = (&self.params, &self.open);
        match &self.pool {
            Some(pool) => pool.install(|| {
                out.par_chunks_exact_mut(n)
                    .zip(self.worlds.par_iter())
                    .for_each(|(o, w)| w.write_histories_f32(of(p, open, w), o))
            }),
            None => {
                for (w, o) in self.worlds.iter().zip(out.chunks_exact_mut(n)) {
                    w.write_histories_f32(of(p, open, w), o);
                }
            }
        }
    }

    /// Writes every environment's global state: `[E × state_dim]` (layout in the module
    /// documentation).
    pub fn write_states(&self, out: &mut [f32]) {
        let n = self.state_dim();
        let (p, open) = (&self.params, &self.open);
        for (w, o) in self.worlds.iter().zip(out.chunks_exact_mut(n)) {
            w.write_state(of(p, open, w), o);
        }
    }

    /// Positions, headings and latches of environment `env`'s agents, and its target.
    pub fn agent_view(&self, env: usize) -> AgentView<'_> {
        let w = &self.worlds[env];
        AgentView {
            x: &w.x,
            y: &w.y,
            phi: &w.phi,
            localized: &w.localized,
            target: (self.params.spec.task == TaskKind::Localization).then_some(w.target),
        }
    }

    /// Restarts environment `env`'s episode from a given state (fresh history, frame 0
    /// observed, latches recomputed); coordinates are wrapped onto the torus. For tests and
    /// scripted scenarios: the batch clock is unchanged.
    ///
    /// # Panics
    /// If a slice is not `M` long.
    pub fn set_state(
        &mut self,
        env: usize,
        x: &[f32],
        y: &[f32],
        phi: &[f32],
        target: Option<[f32; 2]>,
    ) {
        let m = self.agents();
        assert!(
            x.len() == m && y.len() == m && phi.len() == m,
            "need {m} agents"
        );
        let w = &mut self.worlds[env];
        let p = of(&self.params, &self.open, w);
        for i in 0..m {
            w.x[i] = p.torus.wrap(x[i]);
            w.y[i] = p.torus.wrap(y[i]);
            w.phi[i] = super::torus::wrap_angle(phi[i]);
        }
        if let Some([tx, ty]) = target {
            w.target = [p.torus.wrap(tx), p.torus.wrap(ty)];
        }
        w.restart(p);
        self.rewards[env] = w.reward;
        self.edges[env] = w.edges;
        self.localized[env] = w.localized_count;
    }
}

/// The parameters world `w` steps with: the open arena's in a mixed batch where it is open.
#[inline]
fn of<'a>(params: &'a Params, open: &'a Option<Params>, w: &World) -> &'a Params {
    match open {
        Some(o) if w.open => o,
        _ => params,
    }
}

/// A read-only view of one environment's agents.
#[derive(Debug, Clone, Copy)]
pub struct AgentView<'a> {
    /// x coordinates.
    pub x: &'a [f32],
    /// y coordinates.
    pub y: &'a [f32],
    /// Headings in `[-π, π)`.
    pub phi: &'a [f32],
    /// `l^i` (all false for the graph task).
    pub localized: &'a [bool],
    /// The target (localization only).
    pub target: Option<[f32; 2]>,
}
