//! Hyperparameters and the transition batch.

use super::bounds::{ActionBounds, ACTION_DIM};
use super::UpdateError;
use crate::nn::MlpSpec;
use rand_core::RngCore;

/// Every hyperparameter of the update, in one place.
#[derive(Debug, Clone, PartialEq)]
pub struct DdpgConfig {
    /// Agents M in the swarm (the critic sees all of them).
    pub agents: usize,
    /// Global state size S.
    pub state_dim: usize,
    /// One agent's history size H (η frames).
    pub history_dim: usize,
    /// Actor hidden widths (paper: 1024, 512, 256, 128).
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths (paper: 512, 256, 128).
    pub critic_hidden: Vec<usize>,
    /// Discount γ (not stated in the paper; 0.99).
    pub gamma: f32,
    /// Soft target rate τ (paper: 1e-4).
    pub tau: f32,
    /// Actor learning rate (paper: 1e-4).
    pub lr_actor: f32,
    /// Critic learning rate (paper: 1e-4).
    pub lr_critic: f32,
    /// Transitions per update (paper: 32).
    pub batch: usize,
    /// Bounds enforced by inverting gradients.
    pub bounds: ActionBounds,
    /// Actor output layer init bound (paper: 3e-3).
    pub actor_output_init: f32,
    /// Critic output layer init bound (paper: 3e-4).
    pub critic_output_init: f32,
    /// TD3's clipped double-Q: a second critic trained on the same targets, and the smaller
    /// of the two target critics' values in the bootstrap (the paper: one critic).
    pub twin_critics: bool,
}

impl DdpgConfig {
    /// The paper's networks and hyperparameters.
    pub fn paper(agents: usize, state_dim: usize, history_dim: usize) -> Self {
        Self {
            agents,
            state_dim,
            history_dim,
            actor_hidden: vec![1024, 512, 256, 128],
            critic_hidden: vec![512, 256, 128],
            gamma: 0.99,
            tau: 1e-4,
            lr_actor: 1e-4,
            lr_critic: 1e-4,
            batch: 32,
            bounds: ActionBounds::paper(),
            actor_output_init: 3e-3,
            critic_output_init: 3e-4,
            twin_critics: false,
        }
    }

    /// The paper's settings with an actor small enough for a Kilobot
    /// ([`policy_format::FIRMWARE_ACTOR_HIDDEN`]).
    pub fn firmware(agents: usize, state_dim: usize, history_dim: usize) -> Self {
        Self {
            actor_hidden: policy_format::FIRMWARE_ACTOR_HIDDEN.to_vec(),
            ..Self::paper(agents, state_dim, history_dim)
        }
    }

    /// The actor: one agent's history in, `[a_r, a_φ]` out.
    pub fn actor_spec(&self) -> MlpSpec {
        MlpSpec {
            inputs: self.history_dim,
            hidden: self.actor_hidden.clone(),
            outputs: ACTION_DIM,
            output_init: self.actor_output_init,
        }
    }

    /// The critic: the global state and the joint action in, one value out.
    pub fn critic_spec(&self) -> MlpSpec {
        MlpSpec {
            inputs: self.state_dim + self.agents * ACTION_DIM,
            hidden: self.critic_hidden.clone(),
            outputs: 1,
            output_init: self.critic_output_init,
        }
    }
}

/// B transitions as flat row-major arrays (the replay buffer fills one and reuses it).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Batch {
    /// Global states, `[B][S]`.
    pub s: Vec<f32>,
    /// Every agent's history, `[B][M][H]`.
    pub h: Vec<f32>,
    /// Joint actions taken, `[B][M][2]`.
    pub a: Vec<f32>,
    /// Swarm rewards, `[B]`.
    pub r: Vec<f32>,
    /// Next global states, `[B][S]`.
    pub s2: Vec<f32>,
    /// Next histories, `[B][M][H]`.
    pub h2: Vec<f32>,
    /// 1 where the transition ended in a true terminal state, else 0 (a time-limit end is 0;
    /// see the module notes).
    pub done: Vec<f32>,
    /// Added to the target actions `μ'(h2)` before the critic target, then clamped to the
    /// bounds (TD3's target policy smoothing), `[B][M][2]`; zeros: plain DDPG.
    pub target_noise: Vec<f32>,
}

impl Batch {
    /// An all-zero batch shaped for `config`.
    pub fn zeros(config: &DdpgConfig) -> Self {
        let (b, m) = (config.batch, config.agents);
        Self {
            s: vec![0.0; b * config.state_dim],
            h: vec![0.0; b * m * config.history_dim],
            a: vec![0.0; b * m * ACTION_DIM],
            r: vec![0.0; b],
            s2: vec![0.0; b * config.state_dim],
            h2: vec![0.0; b * m * config.history_dim],
            done: vec![0.0; b],
            target_noise: vec![0.0; b * m * ACTION_DIM],
        }
    }

    /// A batch of uniform noise shaped for `config` (benchmarks and tests): states in
    /// `[−1, 1]`, histories in `[0, 1]`, actions inside the bounds, rewards in `[−1, 1]`,
    /// no terminal transitions.
    pub fn random(config: &DdpgConfig, rng: &mut impl RngCore) -> Self {
        let mut unit = || (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32;
        let mut batch = Self::zeros(config);
        for v in batch.s.iter_mut().chain(&mut batch.s2).chain(&mut batch.r) {
            *v = 2.0 * unit() - 1.0;
        }
        for v in batch.h.iter_mut().chain(&mut batch.h2) {
            *v = unit();
        }
        let b = &config.bounds;
        for a in batch.a.chunks_exact_mut(ACTION_DIM) {
            for (j, v) in a.iter_mut().enumerate() {
                *v = b.low[j] + unit() * (b.high[j] - b.low[j]);
            }
        }
        batch
    }

    /// Checks every array length against `config`.
    pub fn check(&self, config: &DdpgConfig) -> Result<(), UpdateError> {
        let (b, m) = (config.batch, config.agents);
        let expect = [
            ("s", self.s.len(), b * config.state_dim),
            ("h", self.h.len(), b * m * config.history_dim),
            ("a", self.a.len(), b * m * ACTION_DIM),
            ("r", self.r.len(), b),
            ("s2", self.s2.len(), b * config.state_dim),
            ("h2", self.h2.len(), b * m * config.history_dim),
            ("done", self.done.len(), b),
            ("target_noise", self.target_noise.len(), b * m * ACTION_DIM),
        ];
        for (name, got, want) in expect {
            if got != want {
                return Err(UpdateError::BatchShape(format!(
                    "{name} has {got} values, expected {want}"
                )));
            }
        }
        Ok(())
    }
}
