//! Access to a learner's networks and optimisers from outside the update: checkpoints,
//! warm starts, rollouts and export.

use super::{DdpgConfig, GuidedDdpg};
use crate::nn::{Adam, Compute, Mlp, Workspace};
use crate::train::policy::zero_masked_columns;
use policy_format::quant::FloatMlp;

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

impl GuidedDdpg {
    /// Lets large matrix products use `compute`'s threads (results stay deterministic for a
    /// fixed thread count).
    pub fn set_compute(&mut self, compute: Compute) {
        self.compute = compute;
    }

    /// The no-communication baseline: every history the learner samples is multiplied by
    /// `mask` (one entry per history value), and the actor's (and its target's) first-layer
    /// weights of the masked inputs are zeroed. Those weights then get zero gradients, so they
    /// stay zero and the actor ignores the inputs even when given them. Call it after loading
    /// starting weights.
    pub fn mask_histories(&mut self, mask: Vec<f32>) {
        zero_masked_columns(&mut self.actor, &mask);
        zero_masked_columns(&mut self.actor_target, &mask);
        self.history_mask = Some(mask);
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
        &self.critic.online
    }

    /// The target actor `μ'`.
    pub fn actor_target(&self) -> &Mlp {
        &self.actor_target
    }

    /// The target critic `Q'`.
    pub fn critic_target(&self) -> &Mlp {
        &self.critic.target
    }

    /// The actor, writable (loading weights; call [`GuidedDdpg::sync_targets`] after).
    pub fn actor_mut(&mut self) -> &mut Mlp {
        &mut self.actor
    }

    /// The critic, writable (loading weights; call [`GuidedDdpg::sync_targets`] after).
    pub fn critic_mut(&mut self) -> &mut Mlp {
        &mut self.critic.online
    }

    /// Sets every target to an exact copy of its online network.
    pub fn sync_targets(&mut self) {
        self.actor_target.clone_from(&self.actor);
        self.critic.target.clone_from(&self.critic.online);
        if let Some(t) = &mut self.twin {
            t.target.clone_from(&t.online);
        }
    }

    /// The second critic, its target and its optimiser, with twin critics (checkpoints).
    pub fn twin(&self) -> Option<(&Mlp, &Mlp, &Adam)> {
        self.twin.as_ref().map(|t| (&t.online, &t.target, &t.opt))
    }

    /// Updates applied so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The optimisers of the actor and the critic (checkpoints).
    pub fn optimisers(&self) -> (&Adam, &Adam) {
        (&self.actor_opt, &self.critic.opt)
    }

    /// Every network and optimiser, writable, for restoring a checkpoint.
    pub fn parts_mut(&mut self) -> LearnerParts<'_> {
        LearnerParts {
            actor: &mut self.actor,
            critic: &mut self.critic.online,
            actor_target: &mut self.actor_target,
            critic_target: &mut self.critic.target,
            actor_opt: &mut self.actor_opt,
            critic_opt: &mut self.critic.opt,
            twin: self
                .twin
                .as_mut()
                .map(|t| (&mut t.online, &mut t.target, &mut t.opt)),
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
    /// `[rows][2]` raw (unclamped) actions; see [`super::ActionBounds::clamp`].
    pub fn act(&self, histories: &[f32], rows: usize) -> Vec<f32> {
        let mut work = Workspace::new(&self.actor, rows);
        self.actor
            .forward(&self.compute, histories, rows, &mut work)
            .to_vec()
    }
}
