//! Starting a run: a fresh one (networks from the seed or `init_from`, an empty replay memory,
//! the random baseline) or a resumed one (everything from the checkpoint, after checking that
//! only the fields that may change on resume did).

use super::{Run, TrainOptions};
use crate::ddpg::{DdpgConfig, Exploration, GuidedDdpg, ACTION_DIM};
use crate::replay::{Replay, ReplayShape};
use crate::train::checkpoint::{self, TrainState, CHECKPOINT};
use crate::train::config::{one_line, TrainConfig};
use crate::train::metrics::{self, EvalSummary};
use crate::train::policy::{input_mask, ActorPolicy};
use crate::BadInput;
use anyhow::Context;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use sim_harness::paper::{BatchEnv, WorldSpec};

/// Salt of the replay-sampling generator's seed.
const SAMPLE_SALT: u64 = 0x5A3B_1E00_0000_0001;
/// Salt of the exploration generator's seed.
const NOISE_SALT: u64 = 0x401_5E00_0000_0002;

impl Run {
    /// The run of `opts`, fresh or resumed.
    pub(super) fn start(opts: &TrainOptions) -> anyhow::Result<Self> {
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
        let ddpg = DdpgConfig::from_train(&cfg, env.state_dim(), h_dim);
        let mut learner = GuidedDdpg::new(ddpg, cfg.seed);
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
            learner.mask_histories(mask.clone());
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
            exploration: Exploration::from_train(&cfg),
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
}

/// The uniformly random policy's headline figure on the run's evaluation episodes.
fn random_baseline(cfg: &TrainConfig, spec: WorldSpec) -> anyhow::Result<f64> {
    let report = crate::evaluate::random_report(spec, cfg.eval_episodes, cfg.eval_seed)?;
    Ok(EvalSummary::from_report(cfg.task, &report).headline())
}
