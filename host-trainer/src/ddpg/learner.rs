//! The guided DDPG learner, top to bottom. One learning step ([`GuidedDdpg::learn`]):
//!
//! 1. **sample** B transitions `(s, h, a, r, s', h')` uniformly from the replay memory;
//! 2. **prepare** them for the critic's input and the actor's observation
//!    ([`critic_input::prepare`]);
//! 3. **target noise** (TD3's target policy smoothing, off in the paper):
//!    `ε ~ clip(N(0, σ̃·range), ±2σ̃·range)` per target action;
//! 4. **critic step(s)**: regress `Q(s, a)` on `y = r + γ (1 − done) Q'(s', μ'(h') + ε)`
//!    (with twin critics both regress on `y` with `Q' = min(Q'₁, Q'₂)`);
//! 5. **actor step** (skipped during the critic warm-up and between delayed updates): ascend
//!    `J = 1/B Σ_b Q(s_b, μ(h¹_b)..μ(hᴹ_b))` with the bounds enforced by inverting gradients;
//! 6. **soft updates** of the targets that stepped: `θ' ← τθ + (1 − τ)θ'`.

use super::bounds::{invert_gradients, ACTION_DIM};
use super::critic_input;
use super::{ActionBounds, Batch, DdpgConfig, LearnStats, UpdateError, UpdateStats};
use crate::nn::{self, Adam, AdamConfig, Compute, Mlp, Workspace};
use crate::replay::Replay;
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sim_harness::rng::normal_f32;

/// The learner: the shared actor, the central critic (and the twin), their targets and
/// optimisers, the batch it samples into and the scratch of one update, so learning never
/// allocates.
#[derive(Debug, Clone)]
pub struct GuidedDdpg {
    pub(super) config: DdpgConfig,
    pub(super) actor: Mlp,
    pub(super) actor_target: Mlp,
    pub(super) actor_opt: Adam,
    pub(super) critic: Critic,
    /// TD3's second critic ([`DdpgConfig::twin_critics`]): trained on the same targets; its
    /// target's value caps the bootstrap, which keeps the critic from chasing its own
    /// overestimates.
    pub(super) twin: Option<Critic>,
    /// The no-communication baseline's actor-input mask ([`GuidedDdpg::mask_histories`]).
    pub(super) history_mask: Option<Vec<f32>>,
    pub(super) compute: Compute,
    pub(super) scratch: Scratch,
    pub(super) batch: Batch,
    pub(super) updates: u64,
}

/// One critic `Q` with its target `Q'`, optimiser and buffers.
#[derive(Debug, Clone)]
pub(super) struct Critic {
    pub(super) online: Mlp,
    pub(super) target: Mlp,
    pub(super) opt: Adam,
    work: Workspace,
    work_target: Workspace,
    grads: Vec<f32>,
}

/// Buffers of the actor side and the shared rows of one update.
#[derive(Debug, Clone)]
pub(super) struct Scratch {
    actor: Workspace,
    actor_target: Workspace,
    /// `[B][S + 2M]`: a state joined with a joint action, the critic's input.
    critic_input: Vec<f32>,
    pub(super) actor_grads: Vec<f32>,
    /// `[B]`: ∂loss/∂Q per transition.
    d_q: Vec<f32>,
    /// `[B]`: the bootstrap targets y.
    targets: Vec<f32>,
    /// `[B]`: the target critics' values at the next states.
    next_q: Vec<f32>,
    /// `[B·M][2]`: ∂/∂a per agent and action component.
    d_actions: Vec<f32>,
}

impl Critic {
    fn new(net: Mlp, lr: f32, batch: usize) -> Self {
        Self {
            target: net.clone(),
            opt: Adam::new(AdamConfig::with_lr(lr), net.params().len()),
            work: Workspace::new(&net, batch),
            work_target: Workspace::new(&net, batch),
            grads: vec![0.0; net.params().len()],
            online: net,
        }
    }
}

impl GuidedDdpg {
    /// Fresh networks initialised as in the paper from `seed` (actor first, then critic, then
    /// the twin, so a run without it starts the same); targets start as exact copies.
    pub fn new(config: DdpgConfig, seed: u64) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let actor = Mlp::new(&config.actor_spec(), &mut rng);
        let critic = Mlp::new(&config.critic_spec(), &mut rng);
        let twin = config
            .twin_critics
            .then(|| Mlp::new(&config.critic_spec(), &mut rng));
        let rows = config.batch * config.agents;
        let scratch = Scratch {
            actor: Workspace::new(&actor, rows),
            actor_target: Workspace::new(&actor, rows),
            critic_input: vec![0.0; config.batch * critic.inputs()],
            actor_grads: vec![0.0; actor.params().len()],
            d_q: vec![0.0; config.batch],
            targets: vec![0.0; config.batch],
            next_q: vec![0.0; config.batch],
            d_actions: vec![0.0; rows * ACTION_DIM],
        };
        Self {
            actor_opt: Adam::new(AdamConfig::with_lr(config.lr_actor), actor.params().len()),
            actor_target: actor.clone(),
            actor,
            critic: Critic::new(critic, config.lr_critic, config.batch),
            twin: twin.map(|net| Critic::new(net, config.lr_critic, config.batch)),
            history_mask: None,
            compute: Compute::single(),
            scratch,
            batch: Batch::zeros(&config),
            updates: 0,
            config,
        }
    }

    /// `updates` learning steps on minibatches drawn from `replay` (which must hold at least
    /// one transition) with `rng`. Stops at the first refused update; its error is returned
    /// and [`GuidedDdpg::updates`] counts the updates before it.
    pub fn learn(
        &mut self,
        replay: &Replay,
        rng: &mut Xoshiro256PlusPlus,
        updates: usize,
    ) -> Result<LearnStats, UpdateError> {
        let mut batch = std::mem::take(&mut self.batch);
        let mut sums = LearnStats::default();
        let result = (0..updates).try_for_each(|_| {
            let stats = self.learn_step(&mut batch, replay, rng)?;
            sums.critic_loss += stats.critic_loss as f64;
            sums.mean_q += stats.mean_q as f64;
            Ok(())
        });
        self.batch = batch;
        result.map(|()| sums)
    }

    fn learn_step(
        &mut self,
        batch: &mut Batch,
        replay: &Replay,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<UpdateStats, UpdateError> {
        let c = &self.config;
        // 1. Sample.
        replay.sample(c.batch, rng, batch);
        // 2. Prepare: masked histories; the non-guided critic's state.
        critic_input::prepare(batch, c.critic_input, self.history_mask.as_deref());
        // 3. Target policy smoothing.
        if c.target_noise > 0.0 {
            draw_target_noise(&mut batch.target_noise, c.target_noise, &c.bounds, rng);
        }
        // 4.–6. The actor waits out the critic warm-up, then steps every `actor_every` updates.
        let n = self.updates;
        let actor_step =
            n >= c.critic_warmup_updates as u64 && n.is_multiple_of(c.actor_every.max(1) as u64);
        self.update_parts(batch, actor_step)
    }

    /// One guided DDPG update on `batch`: the critic step(s), an actor step through the updated
    /// critic, and soft updates of all targets.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, UpdateError> {
        self.update_parts(batch, true)
    }

    /// The critic step(s) of [`Self::update`] and their targets' soft updates only; the actor
    /// and its target stay as they are (`actor_q` reports 0).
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

        // ---- 4. Critic step(s) ---------------------------------------------------------
        // Target actions μ'(h') for all B·M next histories in one pass, then the smoothing
        // noise, clamped to the bounds.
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
        let cr = &mut self.critic;
        let next_q = cr
            .target
            .forward(&compute, &sc.critic_input, b, &mut cr.work_target);
        sc.next_q.copy_from_slice(next_q);
        if let Some(t) = &mut self.twin {
            let next_q2 = t
                .target
                .forward(&compute, &sc.critic_input, b, &mut t.work_target);
            for (q, &q2) in sc.next_q.iter_mut().zip(next_q2) {
                *q = q.min(q2);
            }
        }
        // y = r + γ (1 − done) Q'(s', μ'(h')).
        for (i, y) in sc.targets.iter_mut().enumerate() {
            *y = batch.r[i] + c.gamma * (1.0 - batch.done[i]) * sc.next_q[i];
        }
        let mean_target = mean(&sc.targets);

        // L = 1/B Σ_b (Q(s_b, a_b) − y_b)², on the actions taken.
        join_rows(&mut sc.critic_input, &batch.s, &batch.a, s_dim, a_dim);
        let (critic_loss, mean_q) = regress(
            &compute,
            cr,
            &sc.critic_input,
            &sc.targets,
            &mut sc.d_q,
            c.tau,
            ["critic loss", "critic gradient"],
        )?;
        if let Some(t) = &mut self.twin {
            regress(
                &compute,
                t,
                &sc.critic_input,
                &sc.targets,
                &mut sc.d_q,
                c.tau,
                ["twin critic loss", "twin critic gradient"],
            )?;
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

        // ---- 5. Actor step -----------------------------------------------------------
        // ∇θ J ≈ 1/B Σ_b Σᵢ ∇aᵢ Q(s_b, a)|a=μ(h_b) ∇θ μ(hⁱ_b): every agent's action from its
        // own history, through the one shared actor.
        let actions = self.actor.forward(&compute, &batch.h, b * m, &mut sc.actor);
        join_rows(&mut sc.critic_input, &batch.s, actions, s_dim, a_dim);
        let actor_q = mean(
            cr.online
                .forward(&compute, &sc.critic_input, b, &mut cr.work),
        );
        // ∂J/∂a: seed 1/B per transition, keep only the action columns. The critic's
        // parameters get no gradient here.
        sc.d_q.fill(1.0 / b as f32);
        cr.online.backward(
            &compute,
            &mut cr.work,
            &sc.d_q,
            None,
            Some((&mut sc.d_actions, s_dim, a_dim)),
        );
        // Inverting gradients: ∇a ← ∇a · (high − a)/(high − low) where it raises a, else
        // ∇a · (a − low)/(high − low). [B][2M] is [B·M][2]: row b·M + i is agent i of
        // transition b, as in `actions`.
        invert_gradients(&mut sc.d_actions, actions, &c.bounds);
        // We ascend J, so the actor descends −J. Backprop over all B·M rows sums the agents'
        // contributions into the shared parameters (the Σᵢ), already averaged over B.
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
        // ---- 6. Soft update ----------------------------------------------------------
        // θ' ← τθ + (1 − τ)θ', fused into the optimiser pass (the critics' ran in theirs).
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

/// One critic's regression step on `input` (`[s | a]` rows) against the targets `y`: the loss
/// and its gradient, an Adam step, and the critic target's soft update `θ' ← τθ + (1 − τ)θ'`
/// fused into the same pass (the actor step reads only the online critic, so this equals
/// updating the target at the end). Returns the loss and `mean_b Q`; a non-finite loss or
/// gradient is refused under `stages` before anything moves.
fn regress(
    compute: &Compute,
    critic: &mut Critic,
    input: &[f32],
    y: &[f32],
    d_q: &mut [f32],
    tau: f32,
    stages: [&'static str; 2],
) -> Result<(f32, f32), UpdateError> {
    let b = y.len();
    let q = critic.online.forward(compute, input, b, &mut critic.work);
    let mean_q = mean(q);
    let loss = squared_error_grad(q, y, d_q);
    if !loss.is_finite() {
        return Err(UpdateError::NonFinite(stages[0]));
    }
    critic.online.backward(
        compute,
        &mut critic.work,
        d_q,
        Some(&mut critic.grads),
        None,
    );
    if !nn::all_finite(&critic.grads) {
        return Err(UpdateError::NonFinite(stages[1]));
    }
    critic.opt.step_and_track(
        critic.online.params_mut(),
        &critic.grads,
        critic.target.params_mut(),
        tau,
    );
    Ok((loss, mean_q))
}

/// TD3's target smoothing noise into `noise` (`[B·M][2]`): `clip(N(0, s), ±2s)` with
/// `s = sd · (high − low)` per action component.
fn draw_target_noise(noise: &mut [f32], sd: f32, bounds: &ActionBounds, rng: &mut impl RngCore) {
    for a in noise.chunks_exact_mut(ACTION_DIM) {
        for (j, v) in a.iter_mut().enumerate() {
            let s = sd * (bounds.high[j] - bounds.low[j]);
            *v = (s * normal_f32(rng)).clamp(-2.0 * s, 2.0 * s);
        }
    }
}

/// Writes `[state | joint action]` rows: `states` is `[B][S]`, `actions` `[B][A]`.
pub(super) fn join_rows(dst: &mut [f32], states: &[f32], actions: &[f32], s: usize, a: usize) {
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
