//! The run loop (schedule in the module documentation of [`super`]).

use super::checkpoint::{self, TrainState, BEST, CHECKPOINT};
use super::config::{one_line, CriticInput, TrainConfig};
use super::metrics::{self, EvalRecord, EvalSummary};
use super::plot;
use super::policy::{apply_mask, input_mask, zero_masked_columns, ActorPolicy};
use crate::ddpg::{ActionBounds, Batch, GuidedDdpg, ACTION_DIM};
use crate::replay::{Replay, ReplayShape};
use crate::BadInput;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use policy_format::quant::FloatMlp;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use sim_harness::paper::{run_episodes_spec, BatchEnv, WorldSpec};
use sim_harness::rng::{normal_f32, unit_f32};
use std::path::{Path, PathBuf};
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
    /// [`crate::eval_cmd::load_checkpoint_actor`]).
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

/// Salt of the replay-sampling generator's seed.
const SAMPLE_SALT: u64 = 0x5A3B_1E00_0000_0001;
/// Salt of the exploration generator's seed.
const NOISE_SALT: u64 = 0x401_5E00_0000_0002;

struct Run {
    cfg: TrainConfig,
    dir: PathBuf,
    /// The world the evaluations run in (`eval_agents` agents).
    eval_spec: WorldSpec,
    env: BatchEnv,
    learner: GuidedDdpg,
    snapshot: ActorPolicy,
    replay: Replay,
    state: TrainState,
    mask: Option<Vec<f32>>,
    /// Updates start once this many transitions have been collected.
    learn_after: u64,
    /// Episodes at the last checkpoint.
    saved_at: u64,
    bounds: ActionBounds,
    // Buffers.
    hist: Vec<f32>,
    states: Vec<f32>,
    frames: Vec<i8>,
    actions: Vec<f32>,
    scaled_rewards: Vec<f32>,
    batch: Batch,
    // Learner statistics since the last evaluation.
    loss_sum: f64,
    q_sum: f64,
    stat_n: u64,
}

/// Trains (or resumes) the run described by `opts`.
pub fn train(opts: &TrainOptions) -> anyhow::Result<TrainOutcome> {
    let mut run = Run::start(opts)?;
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
    fn start(opts: &TrainOptions) -> anyhow::Result<Self> {
        let dir = opts.out.clone();
        let ckpt_path = dir.join(CHECKPOINT);
        let saved = if opts.resume {
            let (state, bytes) = checkpoint::read(&ckpt_path)?;
            let (mut a, mut b) = (state.config.clone(), opts.config.clone());
            (a.episodes, a.minutes, b.episodes, b.minutes) = (0, 0.0, 0, 0.0);
            // Where the starting weights came from no longer matters once there is a
            // checkpoint (and a moved run folder moves its robot stage's `init_from`).
            (a.init_from, b.init_from) = (None, None);
            // The robot stage runs after this run, in its own folder.
            (a.robot_finetune_episodes, b.robot_finetune_episodes) = (0, 0);
            if a != b {
                return Err(BadInput(format!(
                    "{}: the config differs from the checkpoint's (only episodes, minutes, init_from and robot_finetune_episodes may change on resume)",
                    dir.display()
                ))
                .into());
            }
            Some((state, bytes))
        } else {
            if ckpt_path.exists() {
                return Err(BadInput(format!(
                    "{} already holds a run: pass --resume to continue it or choose another --out",
                    dir.display()
                ))
                .into());
            }
            None
        };
        let cfg = opts.config.clone();
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        checkpoint::write_atomic(&dir.join("config.toml"), cfg.to_toml()?.as_bytes())?;

        let spec = cfg.world_spec(cfg.agents);
        let eval_spec = cfg.world_spec(cfg.evaluation_agents());
        let env = BatchEnv::new(spec, cfg.envs, cfg.seed)?;
        let (h_dim, f_len) = (env.input_len(), env.frame_len());
        let ddpg = cfg.ddpg(env.state_dim(), h_dim);
        let mut learner = GuidedDdpg::new(ddpg.clone(), cfg.seed);
        if let (None, Some(from)) = (&saved, &cfg.init_from) {
            let (_, bytes) = checkpoint::read(from)?;
            let (loaded, what) = if cfg.init_actor_only {
                (checkpoint::warm_start_actor(&bytes, &mut learner), "actor")
            } else {
                (checkpoint::warm_start(&bytes, &mut learner), "networks")
            };
            loaded.map_err(|e| {
                BadInput(format!(
                    "init_from {}: {} (its {what} must have this run's shapes)",
                    from.display(),
                    one_line(&e)
                ))
            })?;
        }
        let mask = input_mask(&spec.obs, cfg.observation);
        if let Some(mask) = &mask {
            let parts = learner.parts_mut();
            zero_masked_columns(parts.actor, mask);
            zero_masked_columns(parts.actor_target, mask);
        }
        let shape = ReplayShape {
            envs: cfg.envs,
            agents: cfg.agents,
            state_dim: env.state_dim(),
            frame_len: f_len,
            history: spec.obs.history as usize,
        };
        let mut replay = Replay::new(shape, cfg.replay_capacity, env.feature_scales());
        let mut learn_after = cfg.warmup_transitions as u64;
        let state = match saved {
            Some((mut state, bytes)) => {
                checkpoint::restore(&bytes, &state, &mut learner)?;
                if !checkpoint::load_replay(&dir, &mut replay, state.episodes)? {
                    learn_after = state.transitions + cfg.warmup_transitions as u64;
                }
                state.config = cfg.clone();
                state.evals.retain(|r| r.episode <= state.episodes);
                metrics::write_jsonl(&dir.join("metrics.jsonl"), &state.evals)?;
                state
            }
            None => TrainState {
                format: checkpoint::FORMAT.into(),
                config: cfg.clone(),
                episodes: 0,
                batch_episodes: 0,
                transitions: 0,
                updates: 0,
                adam_steps: [0, 0],
                wall_s: 0.0,
                noise_rng: Xoshiro256PlusPlus::seed_from_u64(cfg.seed ^ NOISE_SALT),
                sample_rng: Xoshiro256PlusPlus::seed_from_u64(cfg.seed ^ SAMPLE_SALT),
                evals: Vec::new(),
                random_baseline: random_baseline(&cfg, eval_spec)?,
            },
        };
        let rows = env.rows();
        let snapshot = ActorPolicy::new(learner.actor().clone(), mask.clone());
        Ok(Run {
            saved_at: state.episodes,
            hist: vec![0.0; rows * h_dim],
            states: vec![0.0; cfg.envs * env.state_dim()],
            frames: vec![0; rows * f_len],
            actions: vec![0.0; rows * ACTION_DIM],
            scaled_rewards: vec![0.0; cfg.envs],
            batch: Batch::zeros(&ddpg),
            bounds: ddpg.bounds,
            cfg,
            dir,
            eval_spec,
            env,
            learner,
            snapshot,
            replay,
            state,
            mask,
            learn_after,
            loss_sum: 0.0,
            q_sum: 0.0,
            stat_n: 0,
        })
    }

    fn save(&mut self) -> anyhow::Result<()> {
        self.saved_at = self.state.episodes;
        let (a, c) = self.learner.optimisers();
        self.state.adam_steps = [a.steps(), c.steps()];
        self.state.updates = self.learner.updates();
        let replay = self.cfg.checkpoint_replay.then_some(&self.replay);
        checkpoint::save(&self.dir, &self.learner, &self.state, replay)
    }

    /// The evaluation with the best headline figure (the first of equals).
    fn best(&self) -> Option<&EvalRecord> {
        self.state
            .evals
            .iter()
            .fold(None, |best: Option<&EvalRecord>, r| match best {
                Some(b) if b.eval.headline() >= r.eval.headline() => Some(b),
                _ => Some(r),
            })
    }

    /// Writes the learner as it stands (with its counters) to `path`.
    fn write_snapshot(&mut self, path: &Path) -> anyhow::Result<()> {
        let (a, c) = self.learner.optimisers();
        self.state.adam_steps = [a.steps(), c.steps()];
        self.state.updates = self.learner.updates();
        checkpoint::write_checkpoint(path, &self.learner, &self.state)
    }

    /// Saves this evaluation's checkpoint into `candidates/` if it ranks among the
    /// `robot_selection_candidates` best, and deletes those that no longer do (or that belong
    /// to evaluations lost to a kill).
    fn keep_candidates(&mut self) -> anyhow::Result<()> {
        let dir = self.dir.join(checkpoint::CANDIDATES);
        let keep = top_evaluations(&self.state.evals, self.cfg.robot_selection_candidates);
        if keep.contains(&self.state.episodes) {
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            self.write_snapshot(&dir.join(checkpoint::candidate_file(self.state.episodes)))?;
        }
        for (episode, path) in checkpoint::candidates(&self.dir)? {
            if !keep.contains(&episode) {
                std::fs::remove_file(&path)
                    .with_context(|| format!("removing {}", path.display()))?;
            }
        }
        Ok(())
    }

    fn evaluate(&mut self, wall_s: f64) -> anyhow::Result<()> {
        let eval = evaluate(
            &self.cfg,
            self.eval_spec,
            self.learner.actor().clone(),
            &self.mask,
        )?;
        let n = self.stat_n.max(1) as f64;
        self.state.wall_s = wall_s;
        self.state.evals.push(EvalRecord {
            episode: self.state.episodes,
            updates: self.learner.updates(),
            transitions: self.state.transitions,
            wall_s,
            eval,
            critic_loss: self.loss_sum / n,
            mean_q: self.q_sum / n,
            noise: self.cfg.noise_at(self.state.episodes) as f64,
        });
        (self.loss_sum, self.q_sum, self.stat_n) = (0.0, 0.0, 0);
        if self.best().map(|b| b.episode) == Some(self.state.episodes) {
            self.write_snapshot(&self.dir.join(BEST))?;
        }
        if self.cfg.robot_selection_candidates > 0 {
            self.keep_candidates()?;
        }
        metrics::write_jsonl(&self.dir.join("metrics.jsonl"), &self.state.evals)?;
        let evaluated_on = match self.cfg.evaluation_agents() {
            a if a == self.cfg.agents => String::new(),
            a => format!(" (evaluated on {a})"),
        };
        let title = format!(
            "{} task, {} agents{evaluated_on}, {:?} preset, seed {}",
            self.cfg.task.name(),
            self.cfg.agents,
            self.cfg.preset,
            self.cfg.seed
        );
        plot::learning_curve(
            &self.dir.join("learning_curve.png"),
            self.cfg.task,
            &title,
            &self.state.evals,
            self.state.random_baseline,
        )
    }

    fn batch_episode(&mut self, bar: &ProgressBar) -> anyhow::Result<()> {
        let be = self.state.batch_episodes;
        let e = self.cfg.envs as u64;
        self.env.reseed(self.cfg.seed, be * e);
        let noise = self.cfg.noise_at(self.state.episodes);
        for t in 0..self.cfg.horizon {
            self.step(be as u32, t as u32, noise)?;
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

    fn step(&mut self, be: u32, t: u32, noise: f32) -> anyhow::Result<()> {
        self.observe();
        let random = self.state.transitions < self.cfg.warmup_transitions as u64;
        let learn =
            self.state.transitions >= self.learn_after && self.replay.len() >= self.cfg.batch;
        let Run {
            cfg,
            env,
            learner,
            snapshot,
            replay,
            state,
            mask,
            hist,
            actions,
            batch,
            bounds,
            ..
        } = self;
        let TrainState {
            noise_rng,
            sample_rng,
            ..
        } = state;
        let rows = env.rows();
        let bounds = *bounds;
        let mut rollout = move || {
            if random {
                for a in actions.chunks_exact_mut(ACTION_DIM) {
                    for (j, v) in a.iter_mut().enumerate() {
                        *v = bounds.low[j] + unit_f32(noise_rng) * (bounds.high[j] - bounds.low[j]);
                    }
                }
            } else {
                env.write_histories_f32(hist);
                actions.copy_from_slice(snapshot.raw(hist, rows));
                for a in actions.chunks_exact_mut(ACTION_DIM) {
                    for (j, v) in a.iter_mut().enumerate() {
                        *v += noise * (bounds.high[j] - bounds.low[j]) * normal_f32(noise_rng);
                    }
                    bounds.clamp(a);
                }
            }
            env.step(actions);
        };
        let updates = if learn { cfg.updates_per_step } else { 0 };
        let critic_histories = cfg.critic_input == CriticInput::Histories;
        let (batch_size, mask) = (cfg.batch, mask.as_deref());
        let critic_warmup = cfg.critic_warmup_updates as u64;
        let (actor_every, target_noise) = (cfg.actor_every.max(1) as u64, cfg.target_noise);
        let mut learn_job = move || -> anyhow::Result<(f64, f64)> {
            let (mut loss, mut q) = (0.0, 0.0);
            for _ in 0..updates {
                replay.sample(batch_size, sample_rng, batch);
                prepare_batch(batch, mask, critic_histories);
                if target_noise > 0.0 {
                    draw_target_noise(batch, target_noise, &bounds, sample_rng);
                }
                let n = learner.updates();
                let stats = if n < critic_warmup || n % actor_every != 0 {
                    learner.update_critic(batch)
                } else {
                    learner.update(batch)
                }
                .map_err(|e| anyhow::anyhow!("{e} at update {}", learner.updates() + 1))?;
                loss += stats.critic_loss as f64;
                q += stats.mean_q as f64;
            }
            Ok((loss, q))
        };
        let result = if cfg.threads >= 2 && updates > 0 {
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
        let (loss, q) = result.map_err(|e| self.diverged(e))?;
        self.loss_sum += loss;
        self.q_sum += q;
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
        anyhow::anyhow!(
            "training stopped: {e} (episode {}); nothing was saved after it, the last good checkpoint is {} (episode {last})",
            self.state.episodes,
            self.dir.join(CHECKPOINT).display()
        )
    }
}

/// TD3's target smoothing noise: `clip(N(0, sd·range), ±2·sd·range)` per target action.
fn draw_target_noise(
    batch: &mut Batch,
    sd: f32,
    bounds: &ActionBounds,
    rng: &mut Xoshiro256PlusPlus,
) {
    for a in batch.target_noise.chunks_exact_mut(ACTION_DIM) {
        for (j, v) in a.iter_mut().enumerate() {
            let s = sd * (bounds.high[j] - bounds.low[j]);
            *v = (s * normal_f32(rng)).clamp(-2.0 * s, 2.0 * s);
        }
    }
}

/// Adapts a freshly sampled batch to the run: masks the histories for the no-communication
/// baseline and, for the non-guided critic, replaces the states by the concatenated histories.
fn prepare_batch(batch: &mut Batch, mask: Option<&[f32]>, histories: bool) {
    if let Some(mask) = mask {
        apply_mask(&mut batch.h, mask);
        apply_mask(&mut batch.h2, mask);
    }
    if histories {
        batch.s.clone_from(&batch.h);
        batch.s2.clone_from(&batch.h2);
    }
}

/// Noise-free evaluation of `actor` on the run's evaluation episodes.
fn evaluate(
    cfg: &TrainConfig,
    spec: WorldSpec,
    actor: crate::nn::Mlp,
    mask: &Option<Vec<f32>>,
) -> anyhow::Result<EvalSummary> {
    let mut policy = ActorPolicy::new(actor, mask.clone());
    let report = run_episodes_spec(
        spec,
        cfg.eval_episodes,
        cfg.eval_seed,
        &mut |x, rows, out| policy.act(x, rows, out),
    )?;
    Ok(EvalSummary::from_report(cfg.task, &report))
}

/// The uniformly random policy's headline figure on the run's evaluation episodes.
fn random_baseline(cfg: &TrainConfig, spec: WorldSpec) -> anyhow::Result<f64> {
    let report = super::super::evaluate::random_report(spec, cfg.eval_episodes, cfg.eval_seed)?;
    Ok(EvalSummary::from_report(cfg.task, &report).headline())
}

/// The episodes of the `k` best evaluations by headline figure (the earlier of equals first).
pub fn top_evaluations(evals: &[EvalRecord], k: usize) -> Vec<u64> {
    let mut ranked: Vec<&EvalRecord> = evals.iter().collect();
    ranked.sort_by(|a, b| {
        b.eval
            .headline()
            .total_cmp(&a.eval.headline())
            .then(a.episode.cmp(&b.episode))
    });
    ranked.iter().take(k).map(|r| r.episode).collect()
}
