//! Every hyperparameter of a training run in one serde struct ([`TrainConfig`]), its two
//! presets, and the TOML layering: preset defaults, then a config file, then command-line flags.
//! The resolved config is saved as `config.toml` in the run directory.

use crate::BadInput;
use policy_format::TaskKind;
use serde::{Deserialize, Serialize};
use sim_harness::kilobot::Units;
use sim_harness::paper::{CriticState, RobotModel, WorldSpec};
use std::path::Path;

/// Which of the paper's tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// A robot-sized actor ([`policy_format::FIRMWARE_ACTOR_HIDDEN`]) with settings tuned to
    /// learn in minutes on two cores.
    Firmware,
    /// The paper's networks and hyperparameters (Section 4.3).
    Paper,
}

/// What the critic sees besides the joint action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TrainWorld {
    /// The paper's world: point agents that turn in place and observe the present.
    #[default]
    Paper,
    /// The paper world with the Kilobot's effects folded into each step
    /// ([`RobotModel::kilobot`]: 33 mm bodies, leg pivots, motor spread and noise, distance
    /// noise, sensing lag), so the policy learns what the robot will meet.
    Kilobot,
}

impl TrainWorld {
    /// The paper world's robot model for this world, at the unit bridge of `obs`.
    pub fn robot_model(self, obs: &policy_format::ObservationSpec) -> RobotModel {
        match self {
            TrainWorld::Paper => RobotModel::NONE,
            TrainWorld::Kilobot => RobotModel::kilobot(Units::from_obs(obs).mm_per_unit as f32),
        }
    }
}

/// One training run, fully specified. Episodes count single-environment episodes; the `E`
/// parallel environments finish `E` of them at once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Which task.
    pub task: Task,
    /// Agents M per environment.
    pub agents: usize,
    /// Where the defaults came from (informational once resolved).
    pub preset: Preset,
    /// Seeds networks, environments, exploration and replay sampling.
    pub seed: u64,
    /// Stop once this many episodes have run (rounded up to whole batches of `envs`).
    pub episodes: usize,
    /// Also stop (at the next batch boundary) after this many minutes of wall time; 0 = none.
    pub minutes: f64,
    /// Parallel environments E stepped in lockstep.
    pub envs: usize,
    /// Steps per episode T (the paper: 500).
    pub horizon: usize,
    /// Actor hidden widths.
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths.
    pub critic_hidden: Vec<usize>,
    /// Actor Adam learning rate.
    pub lr_actor: f32,
    /// Critic Adam learning rate.
    pub lr_critic: f32,
    /// Soft target rate τ.
    pub tau: f32,
    /// Discount γ.
    pub gamma: f32,
    /// Transitions per update.
    pub batch: usize,
    /// Replay memory size in transitions (the paper: 500,000).
    pub replay_capacity: usize,
    /// Transitions collected with uniformly random actions before the first update.
    pub warmup_transitions: usize,
    /// Exploration: Gaussian noise on each action component with standard deviation
    /// `noise_std × (high − low)` of that component, then clipped to the bounds.
    pub noise_std: f32,
    /// The noise's standard deviation (same units) after `noise_decay_episodes`.
    pub noise_std_final: f32,
    /// Episodes over which the noise decays linearly from `noise_std` to `noise_std_final`.
    pub noise_decay_episodes: usize,
    /// Rewards are multiplied by this before they reach the critic (reported returns are not).
    pub reward_scale: f32,
    /// Learner updates per lockstep environment step (one step yields `envs` transitions).
    pub updates_per_step: usize,
    /// Evaluate (and checkpoint) every this many episodes.
    pub eval_every: usize,
    /// Checkpoint every this many episodes (at the first evaluation after each multiple), and
    /// always at the end.
    pub checkpoint_every: usize,
    /// Noise-free episodes per evaluation (the paper: 50).
    pub eval_episodes: usize,
    /// Seed of the evaluation episodes (the same episodes at every evaluation).
    pub eval_seed: u64,
    /// 2: environment steps and learner updates run on two threads at once; 1: in sequence.
    /// Results are identical either way.
    pub threads: usize,
    /// The guided critic on the state, or the non-guided baseline on histories.
    pub critic_input: CriticInput,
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
    /// `world = "kilobot"`.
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
    /// `world = "kilobot"` (the robot stage, `RUN/robot/`; [`TrainConfig::robot_stage`]) and
    /// export that policy; 0 skips the stage.
    #[serde(default)]
    pub robot_finetune_episodes: usize,
    /// TD3's target policy smoothing: Gaussian noise with this sd (a fraction of each
    /// action's range, clipped at two sd) on the target actions; 0: the paper's DDPG.
    #[serde(default)]
    pub target_noise: f32,
    /// Update the actor (and its target) on every N-th update only, the critic on all
    /// (TD3's delayed policy updates); 1: the paper's DDPG.
    #[serde(default = "one")]
    pub actor_every: usize,
    /// Keep the checkpoints of this many best evaluations (`RUN/candidates/`) and export the
    /// one whose int8 image scores highest as firmware in the Kilobot world on validation
    /// episodes (`export::select`); 0: export `best.safetensors`. The robot stage keeps
    /// [`ROBOT_STAGE_CANDIDATES`]: its evaluations are in the robot model, a step away from the
    /// Kilobot world the firmware runs in.
    #[serde(default)]
    pub robot_selection_candidates: usize,
    /// Evaluate on this many agents instead of `agents` (0: the training swarm). The shared
    /// actor runs on any swarm size, so `best.safetensors` and the learning curve can then
    /// follow how it transfers, e.g. 8 for a 6-agent run (the paper's Fig. 3 setting).
    #[serde(default)]
    pub eval_agents: usize,
    /// TD3's clipped double-Q (`ddpg::DdpgConfig::twin_critics`): a second critic, and the
    /// smaller target value in the bootstrap; false: the paper's single critic.
    #[serde(default)]
    pub twin_critics: bool,
}

/// Candidates the robot stage keeps for the Kilobot-world selection.
pub const ROBOT_STAGE_CANDIDATES: usize = 8;

fn one() -> usize {
    1
}

impl TrainConfig {
    /// The defaults of `preset` for `task` with `agents` agents.
    pub fn preset(preset: Preset, task: Task, agents: usize) -> Self {
        let firmware = TrainConfig {
            task,
            agents,
            preset,
            seed: 0,
            episodes: 1600,
            minutes: 9.5,
            envs: 8,
            horizon: 500,
            actor_hidden: policy_format::FIRMWARE_ACTOR_HIDDEN.to_vec(),
            critic_hidden: vec![256, 256],
            lr_actor: 3e-4,
            lr_critic: 1e-3,
            tau: 5e-3,
            gamma: 0.99,
            batch: 64,
            replay_capacity: 500_000,
            warmup_transitions: 8_000,
            noise_std: 0.15,
            noise_std_final: 0.05,
            noise_decay_episodes: 1500,
            reward_scale: 0.1,
            updates_per_step: 2,
            eval_every: 20,
            checkpoint_every: 100,
            eval_episodes: 50,
            eval_seed: 1_000_003,
            threads: 2,
            // Poses plus pairwise distances: the same global state in the form the reward is
            // made of. On graph-4 it learned 1.5x faster per episode than poses alone (best
            // eval 4.84 vs 3.14 edges within 1,500 episodes; README, "Guided, with distances").
            critic_input: CriticInput::StateAndDistances,
            observation: Observation::Full,
            checkpoint_replay: true,
            world: TrainWorld::Paper,
            init_from: None,
            init_actor_only: false,
            critic_warmup_updates: 0,
            // Graph-4, seed 0: the stage doubled the firmware's Kilobot-world return (README,
            // "Training for the robot"); its best evaluation came at episode 864.
            robot_finetune_episodes: 1000,
            target_noise: 0.0,
            actor_every: 1,
            robot_selection_candidates: 0,
            eval_agents: 0,
            twin_critics: false,
        };
        match preset {
            Preset::Firmware => firmware,
            Preset::Paper => TrainConfig {
                actor_hidden: vec![1024, 512, 256, 128],
                critic_hidden: vec![512, 256, 128],
                lr_actor: 1e-4,
                lr_critic: 1e-4,
                tau: 1e-4,
                batch: 32,
                reward_scale: 1.0,
                minutes: 0.0,
                critic_input: CriticInput::State,
                robot_finetune_episodes: 0,
                ..firmware
            },
        }
    }

    /// `preset` defaults overridden by the fields of a TOML document (any subset of the
    /// fields; unknown keys are an error). A `preset`, `task` or `agents` key in the document
    /// picks the defaults when the corresponding argument is `None`.
    pub fn from_toml_layers(
        toml_text: Option<&str>,
        preset: Option<Preset>,
        task: Option<Task>,
        agents: Option<usize>,
    ) -> anyhow::Result<Self> {
        let table: toml::Table = match toml_text {
            Some(text) => {
                toml::from_str(text).map_err(|e| BadInput(format!("config: {}", one_line(&e))))?
            }
            None => toml::Table::new(),
        };
        let pick =
            |key: &str| -> anyhow::Result<Option<toml::Value>> { Ok(table.get(key).cloned()) };
        let preset = match (preset, pick("preset")?) {
            (Some(p), _) => p,
            (None, Some(v)) => v
                .try_into()
                .map_err(|e| BadInput(format!("config: preset: {}", one_line(&e))))?,
            (None, None) => Preset::Firmware,
        };
        let task = match (task, pick("task")?) {
            (Some(t), _) => t,
            (None, Some(v)) => v
                .try_into()
                .map_err(|e| BadInput(format!("config: task: {}", one_line(&e))))?,
            (None, None) => Task::Graph,
        };
        let agents = match (agents, pick("agents")?) {
            (Some(a), _) => a,
            (None, Some(v)) => v
                .try_into()
                .map_err(|e| BadInput(format!("config: agents: {}", one_line(&e))))?,
            (None, None) => 4,
        };
        let base = Self::preset(preset, task, agents);
        let mut merged = toml::Table::try_from(&base)?;
        for (k, v) in table {
            merged.insert(k, v);
        }
        merged.insert("preset".into(), toml::Value::try_from(preset)?);
        merged.insert("task".into(), toml::Value::try_from(task)?);
        merged.insert("agents".into(), toml::Value::Integer(agents as i64));
        let config: TrainConfig = merged
            .try_into()
            .map_err(|e| BadInput(format!("config: {}", one_line(&e))))?;
        config.validate()?;
        Ok(config)
    }

    /// Reads a resolved config (a run directory's `config.toml`).
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
        let config: TrainConfig = toml::from_str(&text)
            .map_err(|e| BadInput(format!("{}: {}", path.display(), one_line(&e))))?;
        config.validate()?;
        Ok(config)
    }

    /// The config as TOML.
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string(self)?)
    }

    /// Rejects settings that cannot train.
    pub fn validate(&self) -> anyhow::Result<()> {
        let bad = |what: &str| Err(BadInput(format!("config: {what}")).into());
        if self.agents == 0 {
            return bad("agents must be at least 1");
        }
        if self.envs == 0 || self.horizon == 0 || self.batch == 0 {
            return bad("envs, horizon and batch must be at least 1");
        }
        if self.eval_every == 0 || self.eval_episodes == 0 || self.checkpoint_every == 0 {
            return bad("eval_every, checkpoint_every and eval_episodes must be at least 1");
        }
        if self.actor_hidden.contains(&0) || self.critic_hidden.contains(&0) {
            return bad("hidden widths must be positive");
        }
        if !(self.threads == 1 || self.threads == 2) {
            return bad("threads must be 1 or 2");
        }
        if self.replay_capacity < 2 * self.envs {
            return bad("replay_capacity must hold at least two steps of every environment");
        }
        if self.observation == Observation::NoCommunication && self.task != Task::Localization {
            return bad("observation = no-communication is the localization baseline");
        }
        let floats = [
            self.lr_actor,
            self.lr_critic,
            self.tau,
            self.gamma,
            self.noise_std,
            self.noise_std_final,
            self.reward_scale,
        ];
        if floats.iter().any(|v| !v.is_finite()) {
            return bad("learning rates, tau, gamma, noise and reward_scale must be finite");
        }
        if self.actor_every == 0 {
            return bad("actor_every must be at least 1");
        }
        if !(self.target_noise.is_finite() && self.target_noise >= 0.0) {
            return bad("target_noise must be a finite number >= 0");
        }
        if self.init_actor_only && self.init_from.is_none() {
            return bad(
                "init_actor_only needs init_from (the checkpoint whose actor to start from)",
            );
        }
        if self.minutes < 0.0 || !self.minutes.is_finite() {
            return bad("minutes must be a finite number >= 0");
        }
        Ok(())
    }

    /// A run of the firmware preset small enough for tests and smoke checks (seconds in the
    /// test profile): T = 12, 2 environments, 8 episodes, tiny networks, an evaluation of 3
    /// episodes every 2 episodes, a checkpoint every 4.
    pub fn tiny(task: Task, agents: usize) -> Self {
        TrainConfig {
            episodes: 8,
            minutes: 0.0,
            envs: 2,
            horizon: 12,
            actor_hidden: vec![8],
            critic_hidden: vec![16],
            batch: 8,
            replay_capacity: 200,
            warmup_transitions: 20,
            noise_decay_episodes: 6,
            updates_per_step: 2,
            eval_every: 2,
            checkpoint_every: 4,
            eval_episodes: 3,
            robot_finetune_episodes: 0,
            ..TrainConfig::preset(Preset::Firmware, task, agents)
        }
    }

    /// Agents the evaluations run with: `eval_agents`, or `agents` when it is 0.
    pub fn evaluation_agents(&self) -> usize {
        if self.eval_agents == 0 {
            self.agents
        } else {
            self.eval_agents
        }
    }

    /// The paper world this run trains in, for `agents` agents (the critic state follows
    /// `critic_input`).
    pub fn world_spec(&self, agents: usize) -> WorldSpec {
        let paper = WorldSpec::paper(self.task.kind(), agents);
        WorldSpec {
            horizon: self.horizon,
            critic_state: match self.critic_input {
                CriticInput::StateAndDistances => CriticState::PosesAndDistances,
                CriticInput::State | CriticInput::Histories => CriticState::Poses,
            },
            robot: self.world.robot_model(&paper.obs),
            ..paper
        }
    }

    /// The robot stage of this run (`None` when it has none: `robot_finetune_episodes` is 0 or
    /// the run already trains in the Kilobot model): the same run fine-tuned from `best` in
    /// `world = "kilobot"` for `robot_finetune_episodes` episodes, with gentler exploration
    /// (0.08 decaying to 0.05 over 600 episodes) and no time limit.
    pub fn robot_stage(&self, best: &Path) -> Option<TrainConfig> {
        if self.robot_finetune_episodes == 0 || self.world != TrainWorld::Paper {
            return None;
        }
        Some(TrainConfig {
            episodes: self.robot_finetune_episodes,
            minutes: 0.0,
            noise_std: 0.08,
            noise_std_final: 0.05,
            noise_decay_episodes: 600,
            world: TrainWorld::Kilobot,
            init_from: Some(best.to_path_buf()),
            // The robot stage continues this run's swarm: its critic carries over too.
            init_actor_only: false,
            robot_finetune_episodes: 0,
            robot_selection_candidates: ROBOT_STAGE_CANDIDATES,
            ..self.clone()
        })
    }

    /// Exploration noise (fraction of each action range) during episode `episode`.
    pub fn noise_at(&self, episode: u64) -> f32 {
        if self.noise_decay_episodes == 0 {
            return self.noise_std_final;
        }
        let f = (episode as f32 / self.noise_decay_episodes as f32).min(1.0);
        self.noise_std + (self.noise_std_final - self.noise_std) * f
    }

    /// The default run directory name: `runs/<task>-<agents>-<preset>[-<variant>]-seed<seed>`
    /// (variants: the critic, `-nocomm`, `-kilobot`, `-curriculum` for an `init_actor_only` run,
    /// `-eval<N>` for evaluations on N agents).
    pub fn default_run_dir(&self) -> std::path::PathBuf {
        let mut name = format!(
            "{}-{}-{}",
            self.task.name(),
            self.agents,
            match self.preset {
                Preset::Firmware => "firmware",
                Preset::Paper => "paper",
            }
        );
        // The preset's own critic gets no suffix.
        match (self.critic_input, self.preset) {
            (CriticInput::Histories, _) => name.push_str("-nonguided"),
            (CriticInput::StateAndDistances, Preset::Paper) => name.push_str("-distances"),
            (CriticInput::State, Preset::Firmware) => name.push_str("-poses"),
            _ => {}
        }
        if self.observation == Observation::NoCommunication {
            name.push_str("-nocomm");
        }
        if self.world == TrainWorld::Kilobot {
            name.push_str("-kilobot");
        }
        if self.init_actor_only {
            name.push_str("-curriculum");
        }
        if self.evaluation_agents() != self.agents {
            name.push_str(&format!("-eval{}", self.evaluation_agents()));
        }
        std::path::Path::new("runs").join(format!("{name}-seed{}", self.seed))
    }
}

/// An error message on one line.
pub fn one_line(e: &dyn std::fmt::Display) -> String {
    e.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip_through_toml() {
        for preset in [Preset::Firmware, Preset::Paper] {
            let c = TrainConfig::preset(preset, Task::Localization, 16);
            let back: TrainConfig = toml::from_str(&c.to_toml().unwrap()).unwrap();
            assert_eq!(back, c);
        }
        let fw = TrainConfig::preset(Preset::Firmware, Task::Graph, 4);
        assert_eq!(
            fw.actor_hidden,
            policy_format::FIRMWARE_ACTOR_HIDDEN.to_vec()
        );
        let paper = TrainConfig::preset(Preset::Paper, Task::Graph, 4);
        assert_eq!(paper.actor_hidden, [1024, 512, 256, 128]);
        assert_eq!(paper.critic_hidden, [512, 256, 128]);
        assert_eq!((paper.batch, paper.lr_actor, paper.tau), (32, 1e-4, 1e-4));
        assert_eq!(paper.replay_capacity, 500_000);
    }

    #[test]
    fn a_file_overrides_fields_and_flags_pick_the_preset() {
        let text = "preset = \"paper\"\nbatch = 7\nagents = 6\n";
        let c = TrainConfig::from_toml_layers(Some(text), None, None, None).unwrap();
        assert_eq!(
            (c.preset, c.batch, c.agents, c.tau),
            (Preset::Paper, 7, 6, 1e-4)
        );
        let c = TrainConfig::from_toml_layers(Some(text), Some(Preset::Firmware), None, Some(3))
            .unwrap();
        assert_eq!((c.preset, c.batch, c.agents), (Preset::Firmware, 7, 3));
    }

    #[test]
    fn bad_files_are_input_errors() {
        for text in ["batch = \"x\"", "no_such_field = 1", "[[", "agents = 0"] {
            let e = TrainConfig::from_toml_layers(Some(text), None, None, None).unwrap_err();
            assert!(e.downcast_ref::<BadInput>().is_some(), "{text}: {e}");
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }

    #[test]
    fn noise_decays_linearly() {
        let c = TrainConfig::preset(Preset::Firmware, Task::Graph, 4);
        assert_eq!(c.noise_at(0), c.noise_std);
        let end = c.noise_at(10 * c.noise_decay_episodes as u64);
        assert!((end - c.noise_std_final).abs() < 1e-6);
    }
}
