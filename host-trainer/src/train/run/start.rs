//! Starting a run: a fresh one (networks from the seed or `init_from`, an empty replay memory,
//! the random baseline) or a resumed one (everything from the checkpoint, after checking that
//! only the fields that may change on resume did).

use super::{Run, TrainOptions};
use crate::ddpg::{DdpgConfig, Exploration, GuidedDdpg, ACTION_DIM};
use crate::replay::{Replay, ReplayShape};
use crate::train::checkpoint::{self, TrainState, CHECKPOINT, CHECKPOINT_PREVIOUS};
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
    /// Nothing is written into the run directory until everything it starts from (the
    /// checkpoint and replay memory on resume, `init_from`) has loaded; `note` hears what a
    /// resume restores and from which file.
    pub(super) fn start(opts: &TrainOptions, note: &dyn Fn(&str)) -> anyhow::Result<Self> {
        let dir = opts.out.clone();
        let mut ckpt_path = dir.join(CHECKPOINT);
        let saved = if opts.resume {
            let (path, state, bytes) = resume_source(&dir, note)?;
            ckpt_path = path;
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
            refuse_foreign_folder(&dir)?;
            None
        };
        let cfg = opts.config.clone();

        let spec = cfg.world_spec(cfg.agents);
        let eval_spec = cfg.world_spec(cfg.evaluation_agents());
        let env = BatchEnv::new(spec, cfg.envs, cfg.seed)?;
        let (h_dim, f_len) = (env.input_len(), env.frame_len());
        let ddpg = DdpgConfig::from_train(&cfg, env.state_dim(), h_dim);
        let mut learner = GuidedDdpg::new(ddpg, cfg.seed);
        if let (None, Some(from)) = (&saved, &cfg.init_from) {
            let (start, bytes) = checkpoint::read(from)
                .map_err(|e| BadInput(format!("init_from: {}", one_line(&e))))?;
            let motors_added = cfg.critic_motors && !start.config.critic_motors;
            let (loaded, what) = if cfg.init_actor_only {
                (checkpoint::warm_start_actor(&bytes, &mut learner), "actor")
            } else if motors_added {
                // The motor multipliers are the state's last 3 values per agent.
                let count = 3 * cfg.agents;
                let at = env.state_dim() - count;
                let loaded = checkpoint::warm_start_widened(&bytes, &mut learner, at, count);
                (loaded, "networks")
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
                checkpoint::restore(&bytes, &state, &mut learner)
                    .map_err(|e| checkpoint::in_file(&ckpt_path, &e))?;
                note(&format!(
                    "resume: networks, optimisers and counters from {} (episode {}, {} updates)",
                    ckpt_path.display(),
                    state.episodes,
                    state.updates
                ));
                let fresh = |why: &str| {
                    format!(
                        "resume: {why}: the replay memory starts empty and is refilled by {} warm-up transitions",
                        cfg.warmup_transitions
                    )
                };
                let restored = if cfg.checkpoint_replay {
                    let r = checkpoint::load_replay(&dir, &mut replay, state.episodes);
                    for s in &r.skipped {
                        note(&format!("resume: replay file skipped: {s}"));
                    }
                    match &r.from {
                        Some(from) => note(&format!(
                            "resume: replay memory ({} transitions) from {}",
                            replay.len(),
                            from.display()
                        )),
                        None => note(&fresh("no replay file belongs to the checkpoint")),
                    }
                    r.from.is_some()
                } else {
                    note(&fresh(
                        "the run saves no replay memory (checkpoint_replay = false)",
                    ));
                    false
                };
                if !restored {
                    learn_after = state.transitions + cfg.warmup_transitions as u64;
                }
                state.config = cfg.clone();
                state.evals.retain(|r| r.episode <= state.episodes);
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
        // Everything has loaded: only now does the run directory change.
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        checkpoint::write_atomic(&dir.join("config.toml"), cfg.to_toml()?.as_bytes())?;
        if opts.resume {
            metrics::write_jsonl(&dir.join("metrics.jsonl"), &state.evals)?;
        }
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

/// Files a run folder holds before its first checkpoint: its config as `train` writes it, or
/// as `sweep` writes it before starting `train`.
const RUN_CONFIGS: [&str; 2] = ["config.toml", crate::sweep::record::SWEEP_CONFIG];

/// Refuses `--out` when it is a non-empty folder that holds no run of `train` (a folder of
/// other files, `/`): a new run would write its files over whatever is there.
fn refuse_foreign_folder(dir: &std::path::Path) -> anyhow::Result<()> {
    let mut entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) if dir.exists() && !dir.is_dir() => {
            let _ = e;
            return Err(BadInput(format!(
                "--out {}: exists and is not a folder",
                dir.display()
            ))
            .into());
        }
        Err(e) => return Err(BadInput(format!("--out {}: {e}", dir.display())).into()),
    };
    if entries.next().is_none() {
        return Ok(());
    }
    let is_run = RUN_CONFIGS.iter().any(|name| {
        std::fs::read_to_string(dir.join(name))
            .ok()
            .is_some_and(|text| toml::from_str::<TrainConfig>(&text).is_ok())
    });
    if is_run {
        return Ok(());
    }
    Err(BadInput(format!(
        "--out {}: the folder is not empty and holds no training run (no config.toml): give an empty or new folder",
        dir.display()
    ))
    .into())
}

/// The checkpoint a resume starts from: `checkpoint.safetensors`, else (missing or corrupt)
/// the generation before it, with a note saying why; an error listing both reasons when
/// neither loads.
fn resume_source(
    dir: &std::path::Path,
    note: &dyn Fn(&str),
) -> anyhow::Result<(std::path::PathBuf, TrainState, Vec<u8>)> {
    let mut skipped = Vec::new();
    for name in [CHECKPOINT, CHECKPOINT_PREVIOUS] {
        let path = dir.join(name);
        if !path.exists() {
            skipped.push(format!("{}: missing", path.display()));
            continue;
        }
        match checkpoint::read(&path) {
            Ok((state, bytes)) => {
                for s in &skipped {
                    note(&format!("resume: checkpoint skipped: {s}"));
                }
                return Ok((path, state, bytes));
            }
            Err(e) => skipped.push(one_line(&e)),
        }
    }
    Err(BadInput(format!(
        "{}: no checkpoint to resume from ({})",
        dir.display(),
        skipped.join("; ")
    ))
    .into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_an_empty_folder_or_a_run_folder_takes_a_new_run() {
        let root = tempfile::tempdir().unwrap();
        assert!(refuse_foreign_folder(&root.path().join("new")).is_ok());
        assert!(refuse_foreign_folder(root.path()).is_ok());
        std::fs::write(root.path().join("notes.txt"), "mine").unwrap();
        let e = refuse_foreign_folder(root.path()).unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
        assert!(e.to_string().contains("not empty"), "{e}");
        // A config that is not a run's does not make the folder one.
        std::fs::write(root.path().join("config.toml"), "title = 'x'").unwrap();
        assert!(refuse_foreign_folder(root.path()).is_err());
        let cfg = TrainConfig::tiny(crate::train::config::Task::Graph, 3);
        std::fs::write(root.path().join("config.toml"), cfg.to_toml().unwrap()).unwrap();
        assert!(refuse_foreign_folder(root.path()).is_ok());
        assert!(refuse_foreign_folder(std::path::Path::new("/")).is_err());
        let file = root.path().join("notes.txt");
        assert!(refuse_foreign_folder(&file).is_err());
    }
}
