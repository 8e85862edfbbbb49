//! Which configs can train: a bad value is a [`BadInput`] naming the field.

use super::schema::{Observation, Task, TrainConfig};
use crate::BadInput;

impl TrainConfig {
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
        if self.actor_layout == policy_format::ActorLayout::Streaming && self.actor_code_width == 0
        {
            return bad("actor_code_width must be at least 1 for a streaming actor");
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
}
