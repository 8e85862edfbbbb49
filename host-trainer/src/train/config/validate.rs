//! Which configs can train: every field has a range, and a value outside it is a [`BadInput`]
//! that names the field (and its flag, where it has one), the value and the range. Sizes with
//! no sane use are refused here, before any work starts ([`crate::limits`]).

use super::schema::{CriticInput, Observation, Task, TrainConfig};
use crate::limits::{
    MAX_AGENTS, MAX_BATCH, MAX_ENVS, MAX_HIDDEN_LAYERS, MAX_HIDDEN_WIDTH, MAX_HORIZON,
    MAX_REPLAY_CAPACITY, MAX_UPDATES_PER_STEP,
};
use crate::BadInput;

/// A field's name as a message shows it: `agents (--agents)` where a flag sets it too.
fn label(field: &str) -> String {
    let flag = match field {
        "agents" => "--agents",
        "episodes" => "--episodes",
        "minutes" => "--minutes",
        "eval_agents" => "--eval-agents",
        "robot_finetune_episodes" => "--robot-episodes",
        _ => return field.to_string(),
    };
    format!("{field} ({flag})")
}

fn bad(field: &str, value: impl std::fmt::Display, range: &str) -> anyhow::Result<()> {
    Err(BadInput(format!(
        "config: {} = {value}: must be {range}",
        label(field)
    ))
    .into())
}

fn count(field: &str, value: usize, min: usize, max: usize) -> anyhow::Result<()> {
    if value < min || value > max {
        let range = if max == usize::MAX {
            format!("at least {min}")
        } else {
            format!("in {min}..={max}")
        };
        return bad(field, value, &range);
    }
    Ok(())
}

/// `value` (an f32 or f64, shown as written) must be finite and `ok`.
fn real<T: Into<f64> + Copy + std::fmt::Display>(
    field: &str,
    value: T,
    ok: bool,
    range: &str,
) -> anyhow::Result<()> {
    if !value.into().is_finite() || !ok {
        return bad(field, value, range);
    }
    Ok(())
}

fn widths(field: &str, widths: &[usize]) -> anyhow::Result<()> {
    if widths.len() > MAX_HIDDEN_LAYERS {
        return bad(
            field,
            format!("{widths:?}"),
            &format!("at most {MAX_HIDDEN_LAYERS} layers"),
        );
    }
    if let Some(w) = widths.iter().find(|&&w| w == 0 || w > MAX_HIDDEN_WIDTH) {
        return bad(
            field,
            format!("{widths:?}"),
            &format!("widths in 1..={MAX_HIDDEN_WIDTH} (not {w})"),
        );
    }
    Ok(())
}

impl TrainConfig {
    /// Rejects settings that cannot train, or could only train to no use.
    pub fn validate(&self) -> anyhow::Result<()> {
        count("agents", self.agents, 1, MAX_AGENTS)?;
        if self.eval_agents != 0 {
            count("eval_agents", self.eval_agents, 1, MAX_AGENTS)?;
        }
        count("episodes", self.episodes, 1, usize::MAX)?;
        count("envs", self.envs, 1, MAX_ENVS)?;
        // One step gives no transition to learn from: a transition needs a next state.
        count("horizon", self.horizon, 2, MAX_HORIZON)?;
        widths("actor_hidden", &self.actor_hidden)?;
        widths("critic_hidden", &self.critic_hidden)?;
        if self.actor_layout == policy_format::ActorLayout::Streaming {
            count(
                "actor_code_width",
                self.actor_code_width,
                1,
                MAX_HIDDEN_WIDTH,
            )?;
        }
        count("batch", self.batch, 1, MAX_BATCH)?;
        count(
            "replay_capacity",
            self.replay_capacity,
            1,
            MAX_REPLAY_CAPACITY,
        )?;
        if self.replay_capacity < 2 * self.envs {
            let range = format!(
                "at least two steps of every environment (2 × envs = {})",
                2 * self.envs
            );
            return bad("replay_capacity", self.replay_capacity, &range);
        }
        if self.batch > self.replay_capacity {
            let range = format!(
                "at most replay_capacity = {} (a batch is drawn from the memory)",
                self.replay_capacity
            );
            return bad("batch", self.batch, &range);
        }
        count(
            "updates_per_step",
            self.updates_per_step,
            1,
            MAX_UPDATES_PER_STEP,
        )?;
        count("eval_every", self.eval_every, 1, usize::MAX)?;
        count("checkpoint_every", self.checkpoint_every, 1, usize::MAX)?;
        count(
            "eval_episodes",
            self.eval_episodes,
            1,
            crate::limits::MAX_EPISODES,
        )?;
        count("actor_every", self.actor_every, 1, usize::MAX)?;
        count("threads", self.threads, 1, 2)?;
        let lr = |field, v: f32| real(field, v, v > 0.0 && v <= 1.0, "in (0, 1]");
        lr("lr_actor", self.lr_actor)?;
        lr("lr_critic", self.lr_critic)?;
        let tau = self.tau;
        real("tau", tau, tau > 0.0 && tau <= 1.0, "in (0, 1]")?;
        let gamma = self.gamma;
        real("gamma", gamma, (0.0..1.0).contains(&gamma), "in [0, 1)")?;
        for (field, v) in [
            ("noise_std", self.noise_std),
            ("noise_std_final", self.noise_std_final),
            ("target_noise", self.target_noise),
        ] {
            real(field, v, v >= 0.0, "a finite number >= 0")?;
        }
        let scale = self.reward_scale;
        real(
            "reward_scale",
            scale,
            scale != 0.0,
            "a finite number other than 0",
        )?;
        let minutes = self.minutes;
        real("minutes", minutes, minutes >= 0.0, "a finite number >= 0")?;
        if self.observation == Observation::NoCommunication && self.task != Task::Localization {
            return Err(BadInput(
                "config: observation = no-communication is the localization baseline".into(),
            )
            .into());
        }
        if self.init_actor_only && self.init_from.is_none() {
            return Err(BadInput(
                "config: init_actor_only needs init_from (the checkpoint whose actor to start from)"
                    .into(),
            )
            .into());
        }
        if self.critic_motors && self.critic_input != CriticInput::StateAndDistances {
            return Err(BadInput(
                "config: critic_motors needs critic_input = \"state-and-distances\" (the motors follow the distances)"
                    .into(),
            )
            .into());
        }
        if let Some(mix) = &self.robot_worlds {
            mix.validate()?;
        }
        Ok(())
    }
}
