//! The transition batch an update learns from.

use super::bounds::ACTION_DIM;
use super::{DdpgConfig, UpdateError};
use rand_core::RngCore;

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
    /// see the notes of [`crate::ddpg`]).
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
