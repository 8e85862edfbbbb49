//! The hyperparameter values, each written once: the two presets (the paper's and the
//! robot-sized firmware preset, documented field by field in [`super::schema`]), the tiny run
//! tests use, and the robot stage derived from a run.

use super::schema::{CriticInput, Observation, Preset, Task, TrainConfig, TrainWorld};
use crate::train::metrics::BestBy;
use std::path::Path;

/// Candidates the robot stage keeps for the Kilobot-world selection.
pub const ROBOT_STAGE_CANDIDATES: usize = 8;

/// The actor's output layer starts uniform in ±this (the paper: 3e-3, Section 4.4); the hidden
/// layers start uniform in ±1/√fan-in (the paper's too, in `nn`).
pub const ACTOR_OUTPUT_INIT: f32 = 3e-3;
/// The critic's output layer starts uniform in ±this (the paper: 3e-4, Section 4.4).
pub const CRITIC_OUTPUT_INIT: f32 = 3e-4;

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
            // Dense: the streaming actor (2.7x fewer MACs, half the image) matches it on 4
            // agents but not on the 3 → 6 curriculum (results/FINDINGS.md, "The streaming
            // actor"); `actor_layout = "streaming"` or `--actor-layout streaming` picks it.
            actor_layout: policy_format::ActorLayout::Dense,
            actor_code_width: super::schema::DEFAULT_CODE_WIDTH,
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
            // made of, which the critic learns from in fewer episodes than poses alone.
            critic_input: CriticInput::StateAndDistances,
            critic_motors: false,
            observation: Observation::Full,
            checkpoint_replay: true,
            world: TrainWorld::Paper,
            init_from: None,
            init_actor_only: false,
            critic_warmup_updates: 0,
            // Long enough for the fine-tuned policy's evaluations in the robot model to peak
            // before the stage ends.
            robot_finetune_episodes: 1000,
            target_noise: 0.0,
            actor_every: 1,
            robot_selection_candidates: 0,
            best_by: BestBy::Headline,
            eval_agents: 0,
            twin_critics: false,
            robot_worlds: None,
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

    /// The robot stage of this run (`None` when it has none: `robot_finetune_episodes` is 0 or
    /// the run already trains in the robot model): the same run fine-tuned from `best` in
    /// `world = "robot-model"` for `robot_finetune_episodes` episodes, with gentler exploration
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
            world: TrainWorld::RobotModel,
            init_from: Some(best.to_path_buf()),
            // The robot stage continues this run's swarm: its critic carries over too.
            init_actor_only: false,
            robot_finetune_episodes: 0,
            robot_selection_candidates: ROBOT_STAGE_CANDIDATES,
            ..self.clone()
        })
    }
}
