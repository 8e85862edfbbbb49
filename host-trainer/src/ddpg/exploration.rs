//! Acting while training. During warm-up (the first `warmup_transitions` transitions) every
//! action is drawn uniformly from the bounds, so the replay memory starts with a spread of
//! behaviour the untrained actor would not produce. After it, each action is the actor's plus
//! Gaussian noise, `a = clip(μ(h) + σ(e)·(high − low)·N(0, 1), low, high)` per component, with
//! `σ(e)` falling linearly from `noise_std` to `noise_std_final` over the first
//! `noise_decay_episodes` episodes and staying there.

use super::bounds::{ActionBounds, ACTION_DIM};
use crate::train::TrainConfig;
use rand_core::RngCore;
use sim_harness::rng::{normal_f32, unit_f32};

/// The exploration schedule of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exploration {
    /// The bounds actions are drawn in and clipped to.
    pub bounds: ActionBounds,
    /// Transitions collected with uniformly random actions.
    pub warmup_transitions: u64,
    /// The noise's sd, a fraction of each action's range, at episode 0.
    pub noise_std: f32,
    /// The noise's sd after `noise_decay_episodes`.
    pub noise_std_final: f32,
    /// Episodes of the linear decay (0: `noise_std_final` from the start).
    pub noise_decay_episodes: u64,
}

impl Exploration {
    /// The schedule of the run `train`.
    pub fn from_train(train: &TrainConfig) -> Self {
        Self {
            bounds: ActionBounds::paper(),
            warmup_transitions: train.warmup_transitions as u64,
            noise_std: train.noise_std,
            noise_std_final: train.noise_std_final,
            noise_decay_episodes: train.noise_decay_episodes as u64,
        }
    }

    /// Whether the next action is a warm-up one, after `transitions` transitions.
    pub fn warming_up(&self, transitions: u64) -> bool {
        transitions < self.warmup_transitions
    }

    /// The noise's sd `σ(e)` (a fraction of each action's range) during episode `episode`.
    pub fn noise_at(&self, episode: u64) -> f32 {
        if self.noise_decay_episodes == 0 {
            return self.noise_std_final;
        }
        let f = (episode as f32 / self.noise_decay_episodes as f32).min(1.0);
        self.noise_std + (self.noise_std_final - self.noise_std) * f
    }

    /// Writes one step's actions `[rows][2]` into `actions`, after `transitions` transitions
    /// and `episode` episodes: uniform random ones during warm-up, otherwise `policy`'s raw
    /// actions (it writes them into the slice it is given) with noise, clipped.
    pub fn act(
        &self,
        transitions: u64,
        episode: u64,
        rng: &mut impl RngCore,
        actions: &mut [f32],
        policy: impl FnOnce(&mut [f32]),
    ) {
        let b = &self.bounds;
        if self.warming_up(transitions) {
            for a in actions.chunks_exact_mut(ACTION_DIM) {
                for (j, v) in a.iter_mut().enumerate() {
                    *v = b.low[j] + unit_f32(rng) * (b.high[j] - b.low[j]);
                }
            }
            return;
        }
        policy(actions);
        let sd = self.noise_at(episode);
        for a in actions.chunks_exact_mut(ACTION_DIM) {
            for (j, v) in a.iter_mut().enumerate() {
                *v += sd * (b.high[j] - b.low[j]) * normal_f32(rng);
            }
            b.clamp(a);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::{Preset, Task};
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn schedule() -> Exploration {
        Exploration::from_train(&TrainConfig::preset(Preset::Firmware, Task::Graph, 4))
    }

    #[test]
    fn noise_decays_linearly_then_stays() {
        let x = schedule();
        assert_eq!(x.noise_at(0), x.noise_std);
        let half = x.noise_at(x.noise_decay_episodes / 2);
        assert!((half - 0.5 * (x.noise_std + x.noise_std_final)).abs() < 1e-6);
        let end = x.noise_at(10 * x.noise_decay_episodes);
        assert!((end - x.noise_std_final).abs() < 1e-6);
        let flat = Exploration {
            noise_decay_episodes: 0,
            ..x
        };
        assert_eq!(flat.noise_at(0), x.noise_std_final);
    }

    #[test]
    fn warm_up_ignores_the_policy_and_later_actions_are_noisy_and_clipped() {
        let x = schedule();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut actions = vec![0.0; 400];
        x.act(0, 0, &mut rng, &mut actions, |_| {
            panic!("no policy during warm-up")
        });
        let inside = |a: &[f32]| {
            a.chunks_exact(2)
                .all(|a| (0.0..=1.0).contains(&a[0]) && (-3.15..=3.15).contains(&a[1]))
        };
        assert!(inside(&actions));
        assert!(actions.iter().step_by(2).any(|&v| v > 0.9));
        let after = x.warmup_transitions;
        // A policy on the upper drive bound: noise pushes half of them out, clipping back.
        x.act(after, 0, &mut rng, &mut actions, |out| {
            for a in out.chunks_exact_mut(2) {
                a.copy_from_slice(&[1.0, 0.0]);
            }
        });
        assert!(inside(&actions));
        let drive: Vec<f32> = actions.iter().step_by(2).copied().collect();
        assert!(drive.contains(&1.0) && drive.iter().any(|&v| v < 1.0));
        assert!(actions.iter().skip(1).step_by(2).any(|&v| v != 0.0));
    }
}
