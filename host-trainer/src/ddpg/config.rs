//! The learner's hyperparameters, taken from the run's [`TrainConfig`] (whose presets are the
//! one place the paper's values are written).

use super::bounds::{ActionBounds, ACTION_DIM};
use super::critic_input::critic_state_dim;
use crate::nn::{FrameEncoder, MlpSpec};
use crate::train::config::{ACTOR_OUTPUT_INIT, CRITIC_OUTPUT_INIT};
use crate::train::{CriticInput, TrainConfig};

/// Every hyperparameter of the update, in one place.
#[derive(Debug, Clone, PartialEq)]
pub struct DdpgConfig {
    /// Agents M in the swarm (the critic sees all of them).
    pub agents: usize,
    /// The critic's state size S (the global state, or all M histories for the non-guided
    /// critic; [`critic_state_dim`]).
    pub state_dim: usize,
    /// One agent's history size H (η frames).
    pub history_dim: usize,
    /// Actor hidden widths.
    pub actor_hidden: Vec<usize>,
    /// The streaming actor's frame encoder, `None` for the dense actor.
    pub actor_frame_encoder: Option<FrameEncoder>,
    /// Critic hidden widths.
    pub critic_hidden: Vec<usize>,
    /// Discount γ.
    pub gamma: f32,
    /// Soft target rate τ.
    pub tau: f32,
    /// Actor learning rate.
    pub lr_actor: f32,
    /// Critic learning rate.
    pub lr_critic: f32,
    /// Transitions per update.
    pub batch: usize,
    /// Bounds enforced by inverting gradients.
    pub bounds: ActionBounds,
    /// Actor output layer init bound.
    pub actor_output_init: f32,
    /// Critic output layer init bound.
    pub critic_output_init: f32,
    /// What the critic sees besides the joint action.
    pub critic_input: CriticInput,
    /// TD3's clipped double-Q: a second critic trained on the same targets, and the smaller
    /// of the two target critics' values in the bootstrap (the paper: one critic).
    pub twin_critics: bool,
    /// TD3's target policy smoothing: the sd of the Gaussian noise on the target actions, as a
    /// fraction of each action's range (clipped at two sd); 0: the paper's DDPG.
    pub target_noise: f32,
    /// The actor (and its target) steps on every N-th update only, the critic on all (TD3's
    /// delayed policy updates); 1: the paper's DDPG.
    pub actor_every: usize,
    /// Updates at the start that train only the critic, so the actor follows a critic that
    /// has learned the world first.
    pub critic_warmup_updates: usize,
}

impl DdpgConfig {
    /// The learner of the run `train`, in a world with `state_dim` global state values and
    /// `history_dim` history values per agent.
    pub fn from_train(train: &TrainConfig, state_dim: usize, history_dim: usize) -> Self {
        Self {
            agents: train.agents,
            state_dim: critic_state_dim(train.critic_input, state_dim, train.agents, history_dim),
            history_dim,
            actor_hidden: train.actor_hidden.clone(),
            actor_frame_encoder: match train.actor_layout {
                policy_format::ActorLayout::Dense => None,
                policy_format::ActorLayout::Streaming => Some(FrameEncoder {
                    frames: train.world_spec(train.agents).obs.history as usize,
                    code: train.actor_code_width,
                }),
            },
            critic_hidden: train.critic_hidden.clone(),
            gamma: train.gamma,
            tau: train.tau,
            lr_actor: train.lr_actor,
            lr_critic: train.lr_critic,
            batch: train.batch,
            bounds: ActionBounds::paper(),
            actor_output_init: ACTOR_OUTPUT_INIT,
            critic_output_init: CRITIC_OUTPUT_INIT,
            critic_input: train.critic_input,
            twin_critics: train.twin_critics,
            target_noise: train.target_noise,
            actor_every: train.actor_every,
            critic_warmup_updates: train.critic_warmup_updates,
        }
    }

    /// The actor: one agent's history in, `[a_r, a_φ]` out.
    pub fn actor_spec(&self) -> MlpSpec {
        MlpSpec {
            inputs: self.history_dim,
            hidden: self.actor_hidden.clone(),
            outputs: ACTION_DIM,
            output_init: self.actor_output_init,
            frame_encoder: self.actor_frame_encoder,
        }
    }

    /// The critic: the critic state and the joint action in, one value out.
    pub fn critic_spec(&self) -> MlpSpec {
        MlpSpec {
            inputs: self.state_dim + self.agents * ACTION_DIM,
            hidden: self.critic_hidden.clone(),
            outputs: 1,
            output_init: self.critic_output_init,
            frame_encoder: None,
        }
    }
}
