//! The guided DDPG update (paper, Section 3): a central critic `Q(s, a¹..aᴹ)` on the global
//! state and the joint action, and one actor `μ(h)` shared by every agent, acting on that
//! agent's history only. Target copies of both follow by soft updates.
//!
//! Terminal flags: the tasks end only by the time limit T = 500, which is not a state the agents
//! can see, so a trainer should store `done = 0` at a time-limit end and keep bootstrapping
//! (cutting it would teach the critic that the last steps of every episode are worth less).
//! `done = 1` is kept for tasks with true terminal states; it zeroes the bootstrap term.

mod bounds;
mod config;
#[cfg(test)]
mod tests;

pub use bounds::{invert_gradients, ActionBounds, ACTION_DIM};
pub use config::{Batch, DdpgConfig};

use crate::nn::{self, Adam, AdamConfig, Compute, Mlp, Workspace};
use policy_format::quant::FloatMlp;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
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
    /// `mean_b Q(s_b, μ(h_b))` under the updated critic, before the actor step.
    pub actor_q: f32,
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

/// The second critic of [`DdpgConfig::twin_critics`], writable: online, target, optimiser.
pub type TwinParts<'a> = (&'a mut Mlp, &'a mut Mlp, &'a mut Adam);

/// Writable views of a learner's networks and optimisers ([`GuidedDdpg::parts_mut`]).
#[derive(Debug)]
pub struct LearnerParts<'a> {
    /// The online actor.
    pub actor: &'a mut Mlp,
    /// The online critic.
    pub critic: &'a mut Mlp,
    /// The target actor.
    pub actor_target: &'a mut Mlp,
    /// The target critic.
    pub critic_target: &'a mut Mlp,
    /// The actor's Adam state.
    pub actor_opt: &'a mut Adam,
    /// The critic's Adam state.
    pub critic_opt: &'a mut Adam,
    /// The second critic, with twin critics.
    pub twin: Option<TwinParts<'a>>,
}

/// TD3's second critic: trained on the same targets as the first; its target network's value
/// caps the bootstrap (the smaller of the two), which keeps the critic from chasing its own
/// overestimates.
#[derive(Debug, Clone)]
struct Twin {
    critic: Mlp,
    target: Mlp,
    opt: Adam,
    work: Workspace,
    work_target: Workspace,
    grads: Vec<f32>,
}

/// Preallocated buffers for one batch size, so an update never allocates.
#[derive(Debug, Clone)]
struct Scratch {
    actor: Workspace,
    actor_target: Workspace,
    critic: Workspace,
    critic_target: Workspace,
    /// `[B][S + 2M]`: a state joined with a joint action, the critic's input.
    critic_input: Vec<f32>,
    critic_grads: Vec<f32>,
    actor_grads: Vec<f32>,
    /// `[B]`: ∂loss/∂Q per transition.
    d_q: Vec<f32>,
    /// `[B]`: the bootstrap targets y.
    targets: Vec<f32>,
    /// `[B]`: the target critics' values at the next states.
    next_q: Vec<f32>,
    /// `[B·M][2]`: ∂/∂a per agent and action component.
    d_actions: Vec<f32>,
}

/// The learner: networks, their targets, optimisers and scratch.
#[derive(Debug, Clone)]
pub struct GuidedDdpg {
    config: DdpgConfig,
    actor: Mlp,
    actor_target: Mlp,
    critic: Mlp,
    critic_target: Mlp,
    actor_opt: Adam,
    critic_opt: Adam,
    twin: Option<Twin>,
    compute: Compute,
    scratch: Scratch,
    updates: u64,
}

/// Writes `[state | joint action]` rows: `states` is `[B][S]`, `actions` `[B][A]`.
fn join_rows(dst: &mut [f32], states: &[f32], actions: &[f32], s: usize, a: usize) {
    for ((row, st), ac) in dst
        .chunks_exact_mut(s + a)
        .zip(states.chunks_exact(s))
        .zip(actions.chunks_exact(a))
    {
        row[..s].copy_from_slice(st);
        row[s..].copy_from_slice(ac);
    }
}

/// The mean squared error of `q` against `y`, with its gradient `∂loss/∂q = 2(q − y)/B` in
/// `d_q`.
fn squared_error_grad(q: &[f32], y: &[f32], d_q: &mut [f32]) -> f32 {
    let b = q.len() as f32;
    let mut loss = 0.0;
    for (g, (&qi, &yi)) in d_q.iter_mut().zip(q.iter().zip(y)) {
        let err = qi - yi;
        loss += err * err;
        *g = 2.0 * err / b;
    }
    loss / b
}

fn mean(values: &[f32]) -> f32 {
    values.iter().sum::<f32>() / values.len() as f32
}

impl GuidedDdpg {
    /// Fresh networks initialised as in the paper from `seed` (actor first, then critic);
    /// targets start as exact copies.
    pub fn new(config: DdpgConfig, seed: u64) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let actor = Mlp::new(&config.actor_spec(), &mut rng);
        let critic = Mlp::new(&config.critic_spec(), &mut rng);
        // Drawn after the paper's two networks, so a run without it starts the same.
        let twin = config.twin_critics.then(|| {
            let critic = Mlp::new(&config.critic_spec(), &mut rng);
            Twin {
                target: critic.clone(),
                opt: Adam::new(AdamConfig::with_lr(config.lr_critic), critic.params().len()),
                work: Workspace::new(&critic, config.batch),
                work_target: Workspace::new(&critic, config.batch),
                grads: vec![0.0; critic.params().len()],
                critic,
            }
        });
        let rows = config.batch * config.agents;
        let scratch = Scratch {
            actor: Workspace::new(&actor, rows),
            actor_target: Workspace::new(&actor, rows),
            critic: Workspace::new(&critic, config.batch),
            critic_target: Workspace::new(&critic, config.batch),
            critic_input: vec![0.0; config.batch * critic.inputs()],
            critic_grads: vec![0.0; critic.params().len()],
            actor_grads: vec![0.0; actor.params().len()],
            d_q: vec![0.0; config.batch],
            targets: vec![0.0; config.batch],
            next_q: vec![0.0; config.batch],
            d_actions: vec![0.0; rows * ACTION_DIM],
        };
        Self {
            actor_opt: Adam::new(AdamConfig::with_lr(config.lr_actor), actor.params().len()),
            critic_opt: Adam::new(AdamConfig::with_lr(config.lr_critic), critic.params().len()),
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            twin,
            compute: Compute::single(),
            scratch,
            updates: 0,
            config,
        }
    }

    /// Lets large matrix products use `compute`'s threads (results stay deterministic for a
    /// fixed thread count).
    pub fn set_compute(&mut self, compute: Compute) {
        self.compute = compute;
    }

    /// The hyperparameters.
    pub fn config(&self) -> &DdpgConfig {
        &self.config
    }

    /// The shared actor `μ`.
    pub fn actor(&self) -> &Mlp {
        &self.actor
    }

    /// The central critic `Q`.
    pub fn critic(&self) -> &Mlp {
        &self.critic
    }

    /// The target actor `μ'`.
    pub fn actor_target(&self) -> &Mlp {
        &self.actor_target
    }

    /// The target critic `Q'`.
    pub fn critic_target(&self) -> &Mlp {
        &self.critic_target
    }

    /// The actor, writable (loading weights; call [`GuidedDdpg::sync_targets`] after).
    pub fn actor_mut(&mut self) -> &mut Mlp {
        &mut self.actor
    }

    /// The critic, writable (loading weights; call [`GuidedDdpg::sync_targets`] after).
    pub fn critic_mut(&mut self) -> &mut Mlp {
        &mut self.critic
    }

    /// Sets both targets to exact copies of the online networks.
    pub fn sync_targets(&mut self) {
        self.actor_target.clone_from(&self.actor);
        self.critic_target.clone_from(&self.critic);
        if let Some(t) = &mut self.twin {
            t.target.clone_from(&t.critic);
        }
    }

    /// The second critic, its target and its optimiser, with twin critics (checkpoints).
    pub fn twin(&self) -> Option<(&Mlp, &Mlp, &Adam)> {
        self.twin.as_ref().map(|t| (&t.critic, &t.target, &t.opt))
    }

    /// Updates applied so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The optimisers of the actor and the critic (checkpoints).
    pub fn optimisers(&self) -> (&Adam, &Adam) {
        (&self.actor_opt, &self.critic_opt)
    }

    /// Every network and optimiser, writable, for restoring a checkpoint.
    pub fn parts_mut(&mut self) -> LearnerParts<'_> {
        LearnerParts {
            actor: &mut self.actor,
            critic: &mut self.critic,
            actor_target: &mut self.actor_target,
            critic_target: &mut self.critic_target,
            actor_opt: &mut self.actor_opt,
            critic_opt: &mut self.critic_opt,
            twin: self
                .twin
                .as_mut()
                .map(|t| (&mut t.critic, &mut t.target, &mut t.opt)),
        }
    }

    /// Sets the update counter (restoring a checkpoint).
    pub fn set_updates(&mut self, updates: u64) {
        self.updates = updates;
    }

    /// The actor as the exporter's float reference network.
    pub fn actor_float_mlp(&self) -> FloatMlp {
        self.actor.to_float_mlp()
    }

    /// Actor forward without gradients, for rollouts: `histories` is `[rows][H]`, the result
    /// `[rows][2]` raw (unclamped) actions; see [`ActionBounds::clamp`].
    pub fn act(&self, histories: &[f32], rows: usize) -> Vec<f32> {
        let mut work = Workspace::new(&self.actor, rows);
        self.actor
            .forward(&self.compute, histories, rows, &mut work)
            .to_vec()
    }

    /// One guided DDPG update on `batch`: a critic step, an actor step through the updated
    /// critic, and soft updates of both targets.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, UpdateError> {
        self.update_parts(batch, true)
    }

    /// The critic step of [`Self::update`] and its target's soft update only; the actor and
    /// its target stay as they are (`actor_q` reports 0). Fine-tuning in a new world starts
    /// with these, so the actor follows a critic that has seen the new world.
    pub fn update_critic(&mut self, batch: &Batch) -> Result<UpdateStats, UpdateError> {
        self.update_parts(batch, false)
    }

    fn update_parts(&mut self, batch: &Batch, actor: bool) -> Result<UpdateStats, UpdateError> {
        batch.check(&self.config)?;
        let c = &self.config;
        let (b, m) = (c.batch, c.agents);
        let (s_dim, a_dim) = (c.state_dim, m * ACTION_DIM);
        let compute = self.compute;
        let sc = &mut self.scratch;

        // ---- Critic step -------------------------------------------------------------
        // Target actions μ'(h2) for all B·M next histories in one pass.
        let next_actions =
            self.actor_target
                .forward(&compute, &batch.h2, b * m, &mut sc.actor_target);
        join_rows(&mut sc.critic_input, &batch.s2, next_actions, s_dim, a_dim);
        if batch.target_noise.iter().any(|&v| v != 0.0) {
            for (row, noise) in sc
                .critic_input
                .chunks_exact_mut(s_dim + a_dim)
                .zip(batch.target_noise.chunks_exact(a_dim))
            {
                for (k, (a, n)) in row[s_dim..].iter_mut().zip(noise).enumerate() {
                    let j = k % ACTION_DIM;
                    *a = (*a + n).clamp(c.bounds.low[j], c.bounds.high[j]);
                }
            }
        }
        let next_q =
            self.critic_target
                .forward(&compute, &sc.critic_input, b, &mut sc.critic_target);
        sc.next_q.copy_from_slice(next_q);
        if let Some(t) = &mut self.twin {
            let next_q2 = t
                .target
                .forward(&compute, &sc.critic_input, b, &mut t.work_target);
            for (q, &q2) in sc.next_q.iter_mut().zip(next_q2) {
                *q = q.min(q2);
            }
        }
        // y = r + γ(1 − done)Q'(s2, μ'(h2)).
        for (i, y) in sc.targets.iter_mut().enumerate() {
            *y = batch.r[i] + c.gamma * (1.0 - batch.done[i]) * sc.next_q[i];
        }
        let mean_target = mean(&sc.targets);

        join_rows(&mut sc.critic_input, &batch.s, &batch.a, s_dim, a_dim);
        let q = self
            .critic
            .forward(&compute, &sc.critic_input, b, &mut sc.critic);
        let mean_q = mean(q);
        let critic_loss = squared_error_grad(q, &sc.targets, &mut sc.d_q);
        if !critic_loss.is_finite() {
            return Err(UpdateError::NonFinite("critic loss"));
        }
        self.critic.backward(
            &compute,
            &mut sc.critic,
            &sc.d_q,
            Some(&mut sc.critic_grads),
            None,
        );
        if !nn::all_finite(&sc.critic_grads) {
            return Err(UpdateError::NonFinite("critic gradient"));
        }
        // The target update is fused into the optimiser pass (memory-bound at the paper's sizes);
        // the actor step only reads the online critic, so this equals updating it at the end.
        self.critic_opt.step_and_track(
            self.critic.params_mut(),
            &sc.critic_grads,
            self.critic_target.params_mut(),
            c.tau,
        );
        if let Some(t) = &mut self.twin {
            // The same regression for the second critic (`critic_input` still holds [s | a]).
            let q2 = t.critic.forward(&compute, &sc.critic_input, b, &mut t.work);
            if !squared_error_grad(q2, &sc.targets, &mut sc.d_q).is_finite() {
                return Err(UpdateError::NonFinite("twin critic loss"));
            }
            t.critic
                .backward(&compute, &mut t.work, &sc.d_q, Some(&mut t.grads), None);
            if !nn::all_finite(&t.grads) {
                return Err(UpdateError::NonFinite("twin critic gradient"));
            }
            t.opt.step_and_track(
                t.critic.params_mut(),
                &t.grads,
                t.target.params_mut(),
                c.tau,
            );
        }
        if !actor {
            self.updates += 1;
            return Ok(UpdateStats {
                critic_loss,
                mean_q,
                mean_target,
                actor_q: 0.0,
            });
        }

        // ---- Actor step --------------------------------------------------------------
        // Every agent's action from its own history, through the one shared actor.
        let actions = self.actor.forward(&compute, &batch.h, b * m, &mut sc.actor);
        join_rows(&mut sc.critic_input, &batch.s, actions, s_dim, a_dim);
        let actor_q = mean(
            self.critic
                .forward(&compute, &sc.critic_input, b, &mut sc.critic),
        );
        // ∂(mean_b Q)/∂a: seed 1/B per transition, keep only the action columns. The critic's
        // parameters get no gradient here.
        sc.d_q.fill(1.0 / b as f32);
        self.critic.backward(
            &compute,
            &mut sc.critic,
            &sc.d_q,
            None,
            Some((&mut sc.d_actions, s_dim, a_dim)),
        );
        // [B][2M] is [B·M][2]: row b·M + i is agent i of transition b, as in `actions`.
        invert_gradients(&mut sc.d_actions, actions, &c.bounds);
        // We ascend Q, so the actor descends −Q. Backprop over all B·M rows sums the agents'
        // contributions into the shared parameters (the paper's Σᵢ), already averaged over B.
        for g in &mut sc.d_actions {
            *g = -*g;
        }
        if !nn::all_finite(&sc.d_actions) {
            return Err(UpdateError::NonFinite("action gradient"));
        }
        self.actor.backward(
            &compute,
            &mut sc.actor,
            &sc.d_actions,
            Some(&mut sc.actor_grads),
            None,
        );
        if !nn::all_finite(&sc.actor_grads) {
            return Err(UpdateError::NonFinite("actor gradient"));
        }
        self.actor_opt.step_and_track(
            self.actor.params_mut(),
            &sc.actor_grads,
            self.actor_target.params_mut(),
            c.tau,
        );
        self.updates += 1;
        Ok(UpdateStats {
            critic_loss,
            mean_q,
            mean_target,
            actor_q,
        })
    }
}
