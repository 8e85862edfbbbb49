//! Guided DDPG (paper, Section 3): a central critic `Q(s, a¹..aᴹ)` on the global state and the
//! joint action, and one actor `μ(h)` shared by every agent, acting on that agent's history
//! only. Target copies of both follow by soft updates. Optional TD3 pieces (twin critics,
//! target policy smoothing, delayed actor updates) are off in the paper's configuration.
//!
//! Where each part lives:
//! - [`learner`]: the update, top to bottom: sample → prepare → target noise → critic step(s)
//!   → actor step → soft updates, with the equations beside the code;
//! - [`critic_input`]: what the critic sees (guided state, state with distances, or the
//!   non-guided baseline's histories) and how a sampled batch is prepared for it;
//! - [`exploration`]: acting while training: uniform random actions during warm-up, then the
//!   actor's actions with Gaussian noise on a decaying schedule;
//! - [`bounds`]: the action bounds, enforced by inverting gradients;
//! - [`batch`]: the transition batch; [`config`]: every hyperparameter, built from the run's
//!   [`TrainConfig`](crate::train::TrainConfig);
//! - [`parts`]: read and write access to the networks (checkpoints, rollouts, warm starts).
//!
//! Terminal flags: the tasks end only by the time limit T = 500, which is not a state the agents
//! can see, so a trainer should store `done = 0` at a time-limit end and keep bootstrapping
//! (cutting it would teach the critic that the last steps of every episode are worth less).
//! `done = 1` is kept for tasks with true terminal states; it zeroes the bootstrap term.

pub mod batch;
pub mod bounds;
pub mod config;
pub mod critic_input;
pub mod exploration;
pub mod learner;
pub mod parts;
#[cfg(test)]
mod tests;

pub use batch::Batch;
pub use bounds::{invert_gradients, ActionBounds, ACTION_DIM};
pub use config::DdpgConfig;
pub use exploration::Exploration;
pub use learner::GuidedDdpg;
pub use parts::{LearnerParts, TwinParts};

use std::fmt;

/// What one update reports for logging.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// `mean_b (Q(s_b, a_b) − y_b)²` before the critic step.
    pub critic_loss: f32,
    /// `mean_b Q(s_b, a_b)` before the critic step.
    pub mean_q: f32,
    /// `mean_b y_b`, the bootstrapped targets.
    pub mean_target: f32,
    /// `mean_b Q(s_b, μ(h_b))` under the updated critic, before the actor step (0 when the
    /// update had no actor step).
    pub actor_q: f32,
}

/// Sums over the updates of one [`GuidedDdpg::learn`] call, for logging.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LearnStats {
    /// `Σ critic_loss` of [`UpdateStats`].
    pub critic_loss: f64,
    /// `Σ mean_q` of [`UpdateStats`].
    pub mean_q: f64,
}

/// Why an update was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum UpdateError {
    /// A batch array has the wrong length for the configuration.
    BatchShape(String),
    /// A loss or gradient was NaN or infinite; the named network and its target were left
    /// untouched (a failed actor step comes after a completed critic step).
    NonFinite(&'static str),
}

impl fmt::Display for UpdateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BatchShape(what) => write!(f, "batch shape: {what}"),
            Self::NonFinite(stage) => write!(f, "non-finite values in the {stage}"),
        }
    }
}

impl std::error::Error for UpdateError {}
