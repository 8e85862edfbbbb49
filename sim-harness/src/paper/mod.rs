//! The paper world (Section 4 of the paper): both tasks on a torus, many environments stepped
//! as one batch at training speed.
//!
//! This module owns the paper's dynamics, rewards and observations, the batch of environments
//! the trainer steps ([`BatchEnv`]), a one-environment convenience ([`PaperEnv`]), the
//! evaluation loop ([`run_episodes`]) and the speed measurement ([`bench_env`]). Observations are
//! built by the firmware crate's histogram, frame builder and history ring (no second
//! implementation here), so every number the actor sees is what a robot would compute.
//!
//! # The world, exactly
//! - Graph task: torus `20 × 20`, coordinates in `[-10, 10)`. Localization: torus `30 × 30`,
//!   coordinates in `[-15, 15)`, one target at a uniformly random position.
//! - Actions are clipped to `a_r ∈ [0, r_max]`, `a_φ ∈ [-φ_max, φ_max]` (the paper: `[0, 1]`,
//!   `[-π, π]`; a non-finite component counts as 0) and then executed:
//!   `φ' = wrap_angle(φ + a_φ)`, `x' = wrap(x + a_r cos φ')`, `y' = wrap(y + a_r sin φ')`.
//!   The paper's `y` formula has a misplaced parenthesis; both coordinates wrap. Headings are
//!   kept in `[-π, π)` (the same direction as the paper's unbounded `φ + a_φ`).
//! - Distances are torus distances: per axis the shorter way round the seam.
//! - A neighbour (or the target) is *in range* when its distance in Q8.8 world units
//!   ([`firmware::histogram::units_to_q8`]) is at most the communication radius `d = 4`
//!   (`1024` in Q8.8): the same test the firmware histogram applies.
//! - Rewards are computed on the post-step state, with the clipped (executed) action:
//!   graph `Σ_{i<m} 1[1.5, 3](d_im) − 0.05 Σ_i ‖a^i‖₂` (an edge is `2.25 ≤ d² ≤ 9` on the f32
//!   torus offsets), localization `Σ_i l^i − 0.05 Σ_i ‖a^i‖₂`.
//! - Localization: `l^i` latches once the target is in range (also at reset: an agent that
//!   starts in range is localized from step 0); `b^i` is true when a neighbour in range is
//!   *currently* in range of the target. The observation is `[l, d_T (or -1), b, u]`.
//! - An episode is `T = 500` steps; initial positions are uniform on the torus and headings
//!   uniform in `[-π, π)`, drawn from the environment's own stream
//!   `crate::rng::stream(seed, env_index)` (successive resets continue that stream).
//!
//! # Frames and histories
//! The frame at step `t` is `[task features, histogram u_t, a_{t-1}]` as int8
//! ([`firmware::frame::build_frame`]); at reset it holds `o_0` and a zero action. Each agent's
//! [`History`] (η frames, oldest first, unfilled slots zero) receives one frame per reset and per
//! step. The recorded action is `ActionQ::from_real` of the executed (clipped) action: what the
//! robot would record. The actor input is the history dequantized element by element:
//! `q * ObservationSpec::feature_scale(j, &action)`.
//!
//! # Global state (critic input), no jump at the torus seam
//! Per environment, agents in order, `L` the torus side:
//! `[cos(2πx/L), sin(2πx/L), cos(2πy/L), sin(2πy/L), cos φ, sin φ]` per agent, plus `l^i`
//! (0 or 1) as a 7th element per agent for localization; localization then appends the target's
//! `[cos(2πx_T/L), sin(2πx_T/L), cos(2πy_T/L), sin(2πy_T/L)]`. So [`state_dim`] is `6 M`
//! (graph) or `7 M + 4` (localization).
//!
//! With [`CriticState::PosesAndDistances`] the state also carries what the reward is made of:
//! every pair's torus distance `d_ij / d` (`d` the comm radius; pairs `(0,1), (0,2), …,
//! (M−2, M−1)`), and for localization each agent's distance to the target `/ d`, appended in
//! that order: `M(M−1)/2` more (graph), `M(M−1)/2 + M` more (localization). Still a function of
//! the true state only; the critic no longer has to learn torus geometry from coordinates.
//! [`CriticState::PosesDistancesAndMotors`] then appends each agent's motor multipliers
//! `[turn_left, turn_right, speed]` (agents in order, `3 M` more; all 1 without a robot model).
//!
//! # Robot model (off by default)
//! [`WorldSpec::robot`] folds the Kilobot's effects into each step (bodies, leg pivots, motor
//! spread and noise, distance noise, sensing lag; [`robot_model`] has the exact model). With
//! [`RobotModel::NONE`] the world is the paper's, bit for bit; with any observation effect on,
//! neighbours are found by scanning all pairs.
//!
//! # Neighbour search
//! All pairs (each pair once) for small swarms; a uniform grid of cells (side `≥` the in-range
//! cull radius, at least 3 cells per axis, each pair once via a half stencil) for large ones,
//! chosen by [`NeighbourSearch::Auto`]. Both give bit-identical results (tested).

mod batch;
mod bench;
mod cells;
mod eval;
pub mod robot_model;
mod torus;
mod world;

#[cfg(test)]
mod tests;

pub use batch::{AgentView, BatchEnv};
pub use bench::{bench_env, bench_env_spec, scaling_table, ScalingRow};
pub use eval::{
    run_episodes, run_episodes_i8, run_episodes_spec, EvalReport, FloatPolicy, Int8Policy,
    PaperEnv, StepInfo, EVAL_BATCH_ENVS,
};
pub use robot_model::RobotModel;
pub use torus::Torus;

pub use firmware::history::History;
pub use policy_format::{ActionSpec, ObservationSpec, TaskKind};

/// Bytes of each agent's history ring: enough for the paper's `η = 10` frames of 26 elements
/// and for smaller robot presets.
pub const HISTORY_CAP: usize = 512;

/// From this many agents on, [`NeighbourSearch::Auto`] uses the cell list. Measured with
/// `bench_env --scaling` (README table): below it scanning all pairs (vectorized, each pair
/// once) is as fast or faster on both tori; at 256 agents the two are at parity or the grid
/// wins, and beyond it the pair scan grows faster. On these small tori the firmware histogram,
/// not the search, dominates the cost of large swarms (in-range neighbours grow with M too).
pub const CELL_LIST_MIN_AGENTS: usize = 256;

/// How neighbours are found each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NeighbourSearch {
    /// The cell list from [`CELL_LIST_MIN_AGENTS`] agents on, all pairs below.
    #[default]
    Auto,
    /// Every agent against every other.
    AllPairs,
    /// A uniform grid (falls back to all pairs where the torus has fewer than 3 cells a side).
    CellList,
}

/// What the critic's global state holds (layouts in the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CriticState {
    /// Poses (and latches and the target) on the torus, as circle coordinates: the paper's `s`.
    #[default]
    Poses,
    /// Poses plus pairwise (and agent–target) distances.
    PosesAndDistances,
    /// [`CriticState::PosesAndDistances`] plus each agent's motor multipliers for the episode
    /// (`turn_left`, `turn_right`, `speed`: its actual turn and forward rates over what its
    /// schedule assumes, [`robot_model::AgentTraits`]). Privileged: no robot knows its own,
    /// but a critic that does values one action differently for a slow and a fast robot
    /// instead of averaging over them (an asymmetric actor-critic).
    PosesDistancesAndMotors,
}

/// Everything that defines one environment of the paper world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldSpec {
    /// Which task.
    pub task: TaskKind,
    /// Agents M per environment.
    pub agents: usize,
    /// Torus side L in world units (coordinates in `[-L/2, L/2)`).
    pub side: f32,
    /// Steps per episode T.
    pub horizon: usize,
    /// What the agents observe (frame layout, histogram, history length, comm radius).
    pub obs: ObservationSpec,
    /// Action bounds.
    pub action: ActionSpec,
    /// Graph task: an edge is a pair at distance within `[edge_band.0, edge_band.1]`.
    pub edge_band: (f32, f32),
    /// Weight of `Σ_i ‖a^i‖₂` in the reward.
    pub action_penalty: f32,
    /// Neighbour search strategy.
    pub search: NeighbourSearch,
    /// What the critic's state holds.
    pub critic_state: CriticState,
    /// Kilobot effects folded into the paper step ([`robot_model`]); [`RobotModel::NONE`] is the
    /// paper's world.
    pub robot: RobotModel,
    /// Side of the square, centred on the origin, that agents (and the target) start in;
    /// `None`: the paper's start, uniform over the whole torus (the open arena: its start
    /// square). A small square starts the swarm gathered, within range of one another.
    pub start_square: Option<f32>,
}

impl WorldSpec {
    /// The paper's setting for `task` with `agents` agents: L = 20 (graph) or 30
    /// (localization), T = 500, K = 21, η = 10, d = 4, σ = 0.25, band [1.5, 3], penalty 0.05.
    pub fn paper(task: TaskKind, agents: usize) -> Self {
        WorldSpec {
            task,
            agents,
            side: match task {
                TaskKind::Graph => 20.0,
                TaskKind::Localization => 30.0,
            },
            horizon: 500,
            obs: ObservationSpec::paper(task),
            action: ActionSpec::PAPER,
            edge_band: (1.5, 3.0),
            action_penalty: 0.05,
            search: NeighbourSearch::Auto,
            critic_state: CriticState::Poses,
            robot: RobotModel::NONE,
            start_square: None,
        }
    }

    /// The critic's state length for this spec ([`state_dim`]).
    pub fn state_dim(&self) -> usize {
        let m = self.agents;
        let extra = match (self.critic_state, self.task) {
            (CriticState::Poses, _) => 0,
            (CriticState::PosesAndDistances, TaskKind::Graph) => m * (m - 1) / 2,
            (CriticState::PosesAndDistances, TaskKind::Localization) => m * (m - 1) / 2 + m,
            (CriticState::PosesDistancesAndMotors, TaskKind::Graph) => m * (m - 1) / 2 + 3 * m,
            (CriticState::PosesDistancesAndMotors, TaskKind::Localization) => {
                m * (m - 1) / 2 + 4 * m
            }
        };
        state_dim(self.task, m) + extra
    }

    /// The actor's input length (η × frame length).
    pub fn input_len(&self) -> usize {
        self.obs.input_len()
    }

    /// Checks the spec can be simulated.
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(self.agents >= 1, "at least one agent");
        anyhow::ensure!(self.agents <= u32::MAX as usize, "too many agents");
        anyhow::ensure!(
            self.side.is_finite() && self.side > 0.0,
            "torus side must be positive"
        );
        anyhow::ensure!(self.horizon >= 1, "horizon must be at least one step");
        if let Some(s) = self.start_square {
            anyhow::ensure!(
                s.is_finite() && s > 0.0 && (self.robot.open_arena || s <= self.side),
                "start square side {s} must be positive and at most the torus side {}",
                self.side
            );
        }
        anyhow::ensure!(
            self.obs.task_features == self.task.task_features(),
            "observation spec has {} task features, task {:?} needs {}",
            self.obs.task_features,
            self.task,
            self.task.task_features()
        );
        anyhow::ensure!(
            self.obs.action_features == 2,
            "frames end with [a_r, a_phi]"
        );
        anyhow::ensure!(
            (2..=firmware::histogram::MAX_BINS as u8).contains(&self.obs.bins),
            "histogram bins must be within 2..={}",
            firmware::histogram::MAX_BINS
        );
        anyhow::ensure!(
            self.obs.history >= 1 && self.obs.input_len() <= HISTORY_CAP,
            "history of {} elements does not fit {HISTORY_CAP}",
            self.obs.input_len()
        );
        anyhow::ensure!(
            self.obs.comm_radius_q8 > 0,
            "communication radius must be positive"
        );
        self.robot.validate()?;
        Ok(())
    }
}

/// The critic's global state length with [`CriticState::Poses`]: `6 M` for the graph task,
/// `7 M + 4` for localization (layout in the module documentation).
pub fn state_dim(task: TaskKind, agents: usize) -> usize {
    match task {
        TaskKind::Graph => 6 * agents,
        TaskKind::Localization => 7 * agents + 4,
    }
}
