//! The run loop (schedule in the module documentation of [`super`]): batch-episodes of
//! lockstep environment steps, the learner's updates beside each step, evaluations and
//! checkpoints between batch-episodes. The algorithm itself is [`crate::ddpg`]'s.

mod evaluation;
mod start;

use super::checkpoint::{self, TrainState, BEST, CHECKPOINT};
use super::config::TrainConfig;
use super::metrics::EvalRecord;
use super::policy::ActorPolicy;
use crate::ddpg::{Exploration, GuidedDdpg};
use crate::replay::Replay;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use policy_format::quant::FloatMlp;
use sim_harness::paper::{BatchEnv, WorldSpec};
use std::path::PathBuf;
use std::time::Instant;

/// How to run [`train`].
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The resolved config (on resume: the saved one, with `episodes`/`minutes` possibly
    /// changed).
    pub config: TrainConfig,
    /// The run directory.
    pub out: PathBuf,
    /// Continue from `out`'s checkpoint.
    pub resume: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// `episodes` reached.
    Episodes,
    /// `minutes` of wall time used.
    WallClock,
}

/// What a finished run produced (for chaining export and firmware-in-the-loop steps).
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The run directory.
    pub run_dir: PathBuf,
    /// The final checkpoint.
    pub checkpoint: PathBuf,
    /// The trained actor as the exporter's float reference network.
    pub actor: FloatMlp,
    /// The checkpoint of the best evaluation (`best.safetensors`; load its actor with
    /// [`crate::train::checkpoint::load_checkpoint_actor`]).
    pub best_checkpoint: PathBuf,
    /// That evaluation.
    pub best_eval: EvalRecord,
    /// The last evaluation.
    pub last_eval: EvalRecord,
    /// The random policy's headline figure on the evaluation episodes.
    pub random_baseline: f64,
    /// Why it stopped.
    pub stopped: StopReason,
}

struct Run {
    cfg: TrainConfig,
    dir: PathBuf,
    /// The world the evaluations run in (`eval_agents` agents).
    eval_spec: WorldSpec,
    env: BatchEnv,
    learner: GuidedDdpg,
    /// The actor the rollout acts with: the learner's, copied after every step.
    snapshot: ActorPolicy,
    exploration: Exploration,
    replay: Replay,
    state: TrainState,
    mask: Option<Vec<f32>>,
    /// Updates start once this many transitions have been collected.
    learn_after: u64,
    /// Episodes at the last checkpoint.
    saved_at: u64,
    // Buffers.
    hist: Vec<f32>,
    states: Vec<f32>,
    frames: Vec<i8>,
    actions: Vec<f32>,
    scaled_rewards: Vec<f32>,
    // Learner statistics since the last evaluation.
    loss_sum: f64,
    q_sum: f64,
    stat_n: u64,
}

/// Trains (or resumes) the run described by `opts`.
pub fn train(opts: &TrainOptions) -> anyhow::Result<TrainOutcome> {
    train_with_notes(opts, &|_| {})
}

/// [`train`], telling `note` what a resume restores and from which file (one line each).
pub fn train_with_notes(opts: &TrainOptions, note: &dyn Fn(&str)) -> anyhow::Result<TrainOutcome> {
    let mut run = Run::start(opts, note)?;
    let bar = if opts.progress {
        ProgressBar::new(run.cfg.episodes as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("train {bar:30} {pos}/{len} ep [{elapsed_precise}] {msg}")
            .context("progress template")?,
    );
    bar.set_position(run.state.episodes);
    let session = Instant::now();
    let wall_before = run.state.wall_s;
    let wall = |s: &Instant| wall_before + s.elapsed().as_secs_f64();
    if run.state.evals.is_empty() {
        run.evaluate(wall(&session))?;
        run.save()?;
    }
    let stopped = loop {
        if run.state.episodes >= run.cfg.episodes as u64 {
            break StopReason::Episodes;
        }
        if run.cfg.minutes > 0.0 && wall(&session) >= run.cfg.minutes * 60.0 {
            break StopReason::WallClock;
        }
        let before = run.state.episodes;
        let updates_before = run.learner.updates();
        let t0 = Instant::now();
        run.batch_episode(&bar)?;
        let ups = (run.learner.updates() - updates_before) as f64 / t0.elapsed().as_secs_f64();
        bar.set_position(run.state.episodes);
        let every = run.cfg.eval_every as u64;
        if run.state.episodes / every > before / every {
            run.evaluate(wall(&session))?;
            let ck = run.cfg.checkpoint_every as u64;
            if run.state.episodes / ck > run.saved_at / ck {
                run.save()?;
            }
        }
        let last = run
            .state
            .evals
            .last()
            .map(|r| r.eval.headline())
            .unwrap_or(0.0);
        bar.set_message(format!("{ups:.0} upd/s | last eval {last:.3}"));
    };
    if run.state.evals.last().map(|r| r.episode) != Some(run.state.episodes) {
        run.evaluate(wall(&session))?;
    }
    run.state.wall_s = wall(&session);
    run.save()?;
    bar.finish_and_clear();
    Ok(TrainOutcome {
        checkpoint: run.dir.join(CHECKPOINT),
        best_checkpoint: run.dir.join(BEST),
        best_eval: run.best().cloned().expect("evaluated at least once"),
        actor: run.learner.actor_float_mlp(),
        last_eval: run
            .state
            .evals
            .last()
            .cloned()
            .expect("evaluated at least once"),
        random_baseline: run.state.random_baseline,
        run_dir: run.dir,
        stopped,
    })
}

impl Run {
    fn save(&mut self) -> anyhow::Result<()> {
        self.saved_at = self.state.episodes;
        let (a, c) = self.learner.optimisers();
        self.state.adam_steps = [a.steps(), c.steps()];
        self.state.updates = self.learner.updates();
        let replay = self.cfg.checkpoint_replay.then_some(&self.replay);
        checkpoint::save(&self.dir, &self.learner, &self.state, replay)
    }

    fn batch_episode(&mut self, bar: &ProgressBar) -> anyhow::Result<()> {
        let be = self.state.batch_episodes;
        let e = self.cfg.envs as u64;
        self.env.reseed(self.cfg.seed, be * e);
        for t in 0..self.cfg.horizon {
            self.step(be as u32, t as u32)?;
            if t % 100 == 99 {
                bar.tick();
            }
        }
        // The final state: a slot with no action of its own.
        self.observe();
        self.actions.fill(0.0);
        self.scaled_rewards.fill(0.0);
        self.replay.push(
            be as u32,
            self.cfg.horizon as u32,
            &self.states,
            &self.frames,
            &self.actions,
            &self.scaled_rewards,
        );
        self.state.batch_episodes += 1;
        self.state.episodes += e;
        Ok(())
    }

    /// Global states and newest frames of the current step into the buffers.
    fn observe(&mut self) {
        self.env.write_states(&mut self.states);
        let f = self.env.frame_len();
        let m = self.cfg.agents;
        for env in 0..self.cfg.envs {
            for agent in 0..m {
                let at = (env * m + agent) * f;
                self.frames[at..at + f].copy_from_slice(self.env.newest_frame(env, agent));
            }
        }
    }

    /// One lockstep step: the rollout acts and steps the worlds while the learner runs this
    /// step's updates on the replay memory as it stood before the step (on a second thread
    /// with `threads = 2`; the two sides share nothing, so the results are the same).
    fn step(&mut self, be: u32, t: u32) -> anyhow::Result<()> {
        self.observe();
        let learn =
            self.state.transitions >= self.learn_after && self.replay.len() >= self.cfg.batch;
        let updates = if learn { self.cfg.updates_per_step } else { 0 };
        let Run {
            env,
            learner,
            snapshot,
            exploration,
            replay,
            state,
            hist,
            actions,
            ..
        } = self;
        let (transitions, episodes) = (state.transitions, state.episodes);
        let TrainState {
            noise_rng,
            sample_rng,
            ..
        } = state;
        let mut rollout = move || {
            exploration.act(transitions, episodes, noise_rng, actions, |out| {
                env.write_histories_f32(hist);
                let rows = env.rows();
                out.copy_from_slice(snapshot.raw(hist, rows));
            });
            env.step(actions);
        };
        let mut learn_job = move || {
            learner
                .learn(replay, sample_rng, updates)
                .map_err(|e| anyhow::anyhow!("{e} at update {}", learner.updates() + 1))
        };
        let result = if self.cfg.threads >= 2 && updates > 0 {
            std::thread::scope(|s| {
                let handle = s.spawn(learn_job);
                rollout();
                handle.join().expect("learner thread panicked")
            })
        } else {
            let r = learn_job();
            rollout();
            r
        };
        let sums = result.map_err(|e| self.diverged(e))?;
        self.loss_sum += sums.critic_loss;
        self.q_sum += sums.mean_q;
        self.stat_n += updates as u64;
        for (s, &r) in self.scaled_rewards.iter_mut().zip(self.env.rewards()) {
            *s = r * self.cfg.reward_scale;
        }
        self.replay.push(
            be,
            t,
            &self.states,
            &self.frames,
            &self.actions,
            &self.scaled_rewards,
        );
        self.state.transitions += self.cfg.envs as u64;
        self.snapshot.load_params(self.learner.actor());
        Ok(())
    }

    fn diverged(&self, e: anyhow::Error) -> anyhow::Error {
        let last = self.saved_at;
        let path = self.dir.join(CHECKPOINT);
        // Named as good only when it loads as one (finite weights, a config that trains).
        match checkpoint::load_checkpoint_actor(&path) {
            Ok(_) => anyhow::anyhow!(
                "training stopped: {e} (episode {}); nothing was saved after it, the last good checkpoint is {} (episode {last})",
                self.state.episodes,
                path.display()
            ),
            Err(bad) => anyhow::anyhow!(
                "training stopped: {e} (episode {}); the last checkpoint is no good either: {bad}",
                self.state.episodes
            ),
        }
    }
}
