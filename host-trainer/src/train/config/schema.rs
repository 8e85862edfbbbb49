//! What a training run is: every hyperparameter in one serde struct ([`TrainConfig`]) and the
//! choices it is made of. Each field is documented here, once, with the paper's value and
//! where it comes from (Hüttenrauch et al., Section 4.4 "Hyper Parameter Setup" unless said
//! otherwise) or "not stated: chosen"; the values themselves are written once, in
//! [`super::presets`].

pub use crate::train::metrics::BestBy;
use policy_format::TaskKind;
use serde::{Deserialize, Serialize};

/// Which of the paper's tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// Task 1: build a graph.
    Graph,
    /// Task 2: localize a target.
    Localization,
}

impl Task {
    /// The world's task kind.
    pub fn kind(self) -> TaskKind {
        match self {
            Task::Graph => TaskKind::Graph,
            Task::Localization => TaskKind::Localization,
        }
    }

    /// From the world's task kind.
    pub fn from_kind(kind: TaskKind) -> Self {
        match kind {
            TaskKind::Graph => Task::Graph,
            TaskKind::Localization => Task::Localization,
        }
    }

    /// Lower-case name (`graph`, `localization`).
    pub fn name(self) -> &'static str {
        match self {
            Task::Graph => "graph",
            Task::Localization => "localization",
        }
    }
}

/// Where the hyperparameter defaults come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// A robot-sized actor ([`policy_format::FIRMWARE_ACTOR_HIDDEN`]) with settings tuned to
    /// learn in minutes on two cores.
    Firmware,
    /// The paper's networks and hyperparameters (Section 4.4).
    Paper,
}

/// What the critic sees besides the joint action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CriticInput {
    /// The guided critic `Q(s, a)` on the global state (the paper's method): poses.
    State,
    /// The guided critic on the global state with every pair's (and agent–target) distance
    /// added: the same information, in the form the reward is computed from.
    StateAndDistances,
    /// The non-guided baseline `Q(h, a)` on the concatenated agent histories (Section 4.6).
    Histories,
}

/// What the actor observes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Observation {
    /// The full history: task features, histogram, previous actions.
    Full,
    /// The paper's no-communication localization baseline `õ = [l, d_T]`: every other input
    /// (histogram, `b`, previous actions) is zeroed, and the first actor layer's weights for
    /// those inputs start (and so stay) at zero, so the trained network ignores them even when
    /// given a full history (an exported image behaves the same).
    NoCommunication,
}

/// The world the agents train in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrainWorld {
    /// The paper's world: point agents that turn in place and observe the present.
    #[default]
    Paper,
    /// The robot model: the paper world with the Kilobot's effects folded into each step
    /// (`sim_harness::paper::RobotModel::kilobot`: 33 mm bodies, leg pivots, motor spread and
    /// noise, distance noise, sensing lag), so the policy learns what the robot will meet.
    /// Configs and checkpoints written before the name still say `"kilobot"`.
    #[serde(alias = "kilobot")]
    RobotModel,
}

/// One training run, fully specified. Episodes count single-environment episodes; the `E`
/// parallel environments finish `E` of them at once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Which task (the paper: Task 1, building a graph, Section 4.2; Task 2, localizing a
    /// target, Section 4.3).
    pub task: Task,
    /// Agents M per environment (the paper trains 4 to 16 and evaluates on up to 20, Section 4.5).
    pub agents: usize,
    /// Where the defaults came from (informational once resolved).
    pub preset: Preset,
    /// Seeds networks, environments, exploration and replay sampling (not stated: chosen, 0).
    pub seed: u64,
    /// Stop once this many episodes have run (rounded up to whole batches of `envs`). Not
    /// stated (the paper's learning curves run to a few thousand): chosen.
    pub episodes: usize,
    /// Also stop (at the next batch boundary) after this many minutes of wall time; 0 = none
    /// (not in the paper: a budget for the firmware preset).
    pub minutes: f64,
    /// Parallel environments E stepped in lockstep (not stated: chosen).
    pub envs: usize,
    /// Steps per episode T (the paper: 500, Section 4.5).
    pub horizon: usize,
    /// Actor hidden widths (the paper: 1024, 512, 256, 128 with ELU; the firmware preset:
    /// [`policy_format::FIRMWARE_ACTOR_HIDDEN`], what a Kilobot holds).
    pub actor_hidden: Vec<usize>,
    /// How the actor reads the history (not in the paper): `dense`, every hidden layer over
    /// the whole history; `streaming`, a frame encoder of `actor_code_width` values shared
    /// over the η frames, then `actor_hidden` over the η codes (the robot encodes one frame
    /// per step and keeps the codes of the others).
    #[serde(default, skip_serializing_if = "is_dense")]
    pub actor_layout: policy_format::ActorLayout,
    /// Code values per frame of the streaming actor's frame encoder.
    #[serde(
        default = "default_code_width",
        skip_serializing_if = "is_default_code_width"
    )]
    pub actor_code_width: usize,
    /// Critic hidden widths (the paper: 512, 256, 128 with ELU).
    pub critic_hidden: Vec<usize>,
    /// Actor Adam learning rate (the paper: 1e-4).
    pub lr_actor: f32,
    /// Critic Adam learning rate (the paper: 1e-4).
    pub lr_critic: f32,
    /// Soft target rate τ (the paper: 1e-4).
    pub tau: f32,
    /// Discount γ (not stated: chosen, 0.99).
    pub gamma: f32,
    /// Transitions per update (the paper: 32).
    pub batch: usize,
    /// Replay memory size in transitions (the paper: the last 500,000).
    pub replay_capacity: usize,
    /// Transitions collected with uniformly random actions before the first update (the
    /// paper has a warm-up phase, Section 2.1, of unstated length: chosen).
    pub warmup_transitions: usize,
    /// Exploration (not stated: chosen): Gaussian noise on each action component with standard deviation
    /// `noise_std × (high − low)` of that component, then clipped to the bounds.
    pub noise_std: f32,
    /// The noise's standard deviation (same units) after `noise_decay_episodes`.
    pub noise_std_final: f32,
    /// Episodes over which the noise decays linearly from `noise_std` to `noise_std_final`.
    pub noise_decay_episodes: usize,
    /// Rewards are multiplied by this before they reach the critic (reported returns are not;
    /// the paper: none, 1).
    pub reward_scale: f32,
    /// Learner updates per lockstep environment step (one step yields `envs` transitions; not
    /// stated: chosen).
    pub updates_per_step: usize,
    /// Evaluate (and checkpoint) every this many episodes (the paper: 20, Section 4.5).
    pub eval_every: usize,
    /// Checkpoint every this many episodes (at the first evaluation after each multiple), and
    /// always at the end.
    pub checkpoint_every: usize,
    /// Noise-free episodes per evaluation (the paper: 50, Section 4.5).
    pub eval_episodes: usize,
    /// Seed of the evaluation episodes (the same episodes at every evaluation).
    pub eval_seed: u64,
    /// 2: environment steps and learner updates run on two threads at once; 1: in sequence.
    /// Results are identical either way.
    pub threads: usize,
    /// The guided critic on the state, or the non-guided baseline on histories.
    pub critic_input: CriticInput,
    /// With `critic_input = "state-and-distances"`: the critic also sees each agent's motor
    /// multipliers (its actual turn and forward rates over its schedule's,
    /// `sim_harness::paper::CriticState::PosesDistancesAndMotors`). Only the critic: the
    /// actor, and so the robot, never sees them. Its critic has another input size, so a
    /// fine-tune from a checkpoint without it takes `init_actor_only`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub critic_motors: bool,
    /// Full observations, or the no-communication baseline.
    pub observation: Observation,
    /// Save the replay memory with every checkpoint (`replay.safetensors`), so `--resume`
    /// continues bit for bit; without it a resumed run refills the memory by fresh collection.
    pub checkpoint_replay: bool,
    /// The training world (configs written before it existed train in the paper world).
    #[serde(default)]
    pub world: TrainWorld,
    /// Start from this checkpoint's four networks (same shapes) instead of fresh ones, with
    /// fresh optimisers, replay and episode count: fine-tuning, e.g. a paper-world policy in
    /// `world = "robot-model"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<std::path::PathBuf>,
    /// With `init_from`: take only its actor (and actor target), with fresh critics, so the
    /// checkpoint may come from another swarm size: a curriculum over swarm sizes. Pair it
    /// with `critic_warmup_updates`, so the new critic learns the actor's value first.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub init_actor_only: bool,
    /// Updates at the start that train only the critic (the actor waits for a critic that
    /// knows the world; meant for `init_from` runs, where a critic from another world would
    /// otherwise pull a good actor apart in the first few thousand updates).
    #[serde(default)]
    pub critic_warmup_updates: usize,
    /// After a paper-world run, fine-tune its best checkpoint for this many episodes in
    /// `world = "robot-model"` (the robot stage, `RUN/robot/`; `TrainConfig::robot_stage`) and
    /// export that policy; 0 skips the stage.
    #[serde(default)]
    pub robot_finetune_episodes: usize,
    /// TD3's target policy smoothing (not in the paper): Gaussian noise with this sd (a fraction of each
    /// action's range, clipped at two sd) on the target actions; 0: the paper's DDPG.
    #[serde(default)]
    pub target_noise: f32,
    /// Update the actor (and its target) on every N-th update only, the critic on all
    /// (TD3's delayed policy updates, not in the paper); 1: the paper's DDPG.
    #[serde(default = "one")]
    pub actor_every: usize,
    /// Keep the checkpoints of this many best evaluations (`RUN/candidates/`) and export the
    /// one whose int8 image scores highest as firmware in the Kilobot world on validation
    /// episodes (`export::select`); 0: export `best.safetensors`. The robot stage keeps
    /// [`super::ROBOT_STAGE_CANDIDATES`]: its evaluations are in the robot model, a step away from the
    /// Kilobot world the firmware runs in.
    #[serde(default)]
    pub robot_selection_candidates: usize,
    /// Which evaluation figure picks `best.safetensors` and the kept candidates:
    /// `"headline"` (the default: edges over the last 100 steps, or the localized fraction
    /// at the end) or `"return"` (the mean return).
    #[serde(default, skip_serializing_if = "BestBy::is_headline")]
    pub best_by: BestBy,
    /// Evaluate on this many agents instead of `agents` (0: the training swarm). The shared
    /// actor runs on any swarm size, so `best.safetensors` and the learning curve can then
    /// follow how it transfers, e.g. 8 for a 6-agent run (the paper's Fig. 3 setting).
    #[serde(default)]
    pub eval_agents: usize,
    /// TD3's clipped double-Q (`ddpg::DdpgConfig::twin_critics`): a second critic, and the
    /// smaller target value in the bootstrap; false: the paper's single critic.
    #[serde(default)]
    pub twin_critics: bool,
    /// The worlds the robot stage trains and selects over (`[robot_worlds]`, see
    /// [`super::mix::WorldMix`]): arenas, turn and forward rates, IR loss, distance noise.
    /// Absent: the robot model's defaults for training, the default Kilobot world for the
    /// selection.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_worlds: Option<super::mix::WorldMix>,
}

/// The streaming actor's default code width: [`policy_format::FIRMWARE_STREAMING_CODE_WIDTH`]
/// values per frame (the η = 10 codes are then 70 inputs for the first dense layer, against
/// the dense actor's 230).
pub const DEFAULT_CODE_WIDTH: usize = policy_format::FIRMWARE_STREAMING_CODE_WIDTH;

fn default_code_width() -> usize {
    DEFAULT_CODE_WIDTH
}

fn is_default_code_width(width: &usize) -> bool {
    *width == DEFAULT_CODE_WIDTH
}

fn is_dense(layout: &policy_format::ActorLayout) -> bool {
    *layout == policy_format::ActorLayout::Dense
}

/// The default of `actor_every` for configs written before it existed.
fn one() -> usize {
    1
}
