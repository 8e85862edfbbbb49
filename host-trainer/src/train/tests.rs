//! Tiny training runs: determinism, exact resume, divergence handling, replay/world agreement,
//! the baselines' configurations.

use super::checkpoint::{self, CHECKPOINT};
use super::config::{CriticInput, Observation, Task, TrainConfig};
use super::policy::input_mask;
use super::{train, TrainOptions};
use crate::ddpg::Batch;
use crate::replay::{Replay, ReplayShape};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use safetensors::SafeTensors;
use sim_harness::paper::{BatchEnv, WorldSpec};
use std::path::Path;

/// A run small enough for the test profile: 3 agents ([`TrainConfig::tiny`]).
fn tiny(task: Task) -> TrainConfig {
    TrainConfig::tiny(task, 3)
}

fn opts(cfg: &TrainConfig, dir: &Path, resume: bool) -> TrainOptions {
    TrainOptions {
        config: cfg.clone(),
        out: dir.to_path_buf(),
        resume,
        progress: false,
    }
}

/// Every tensor of a checkpoint, by name (metadata, which holds wall times, left out).
fn tensors(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let bytes = std::fs::read(dir.join(CHECKPOINT)).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let mut v: Vec<_> = st
        .tensors()
        .into_iter()
        .map(|(n, t)| (n, t.data().to_vec()))
        .collect();
    v.sort();
    v
}

fn state(dir: &Path) -> checkpoint::TrainState {
    checkpoint::read(&dir.join(CHECKPOINT)).unwrap().0
}

#[test]
fn the_same_seed_gives_the_same_run_on_one_thread_or_two() {
    let root = tempfile::tempdir().unwrap();
    let mut cfg = tiny(Task::Graph);
    let (a, b, c) = (
        root.path().join("a"),
        root.path().join("b"),
        root.path().join("c"),
    );
    train(&opts(&cfg, &a, false)).unwrap();
    train(&opts(&cfg, &b, false)).unwrap();
    cfg.threads = 1;
    train(&opts(&cfg, &c, false)).unwrap();
    let ta = tensors(&a);
    assert!(ta.iter().any(|(n, _)| n == "actor.0.weight"));
    assert_eq!(ta, tensors(&b));
    assert_eq!(ta, tensors(&c));
    let (sa, sb) = (state(&a), state(&b));
    assert!(sa.updates > 0, "the learner ran");
    assert_eq!((sa.updates, sa.transitions), (sb.updates, sb.transitions));
    let strip = |s: &checkpoint::TrainState| {
        s.evals
            .iter()
            .map(|r| (r.episode, r.updates, r.eval.clone(), r.critic_loss))
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&sa), strip(&sb));
    // Another seed gives another run.
    cfg.seed = 1;
    let d = root.path().join("d");
    train(&opts(&cfg, &d, false)).unwrap();
    assert_ne!(ta, tensors(&d));
}

/// `cfg` trained in one go into `root/whole`, and into `root/split` stopped at episode 4 (its
/// checkpoint; what a kill leaves), then resumed to the end.
fn whole_and_resumed(cfg: &TrainConfig, root: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let whole = root.join("whole");
    train(&opts(cfg, &whole, false)).unwrap();
    let split = root.join("split");
    let first = TrainConfig {
        episodes: 4,
        ..cfg.clone()
    };
    train(&opts(&first, &split, false)).unwrap();
    assert_eq!(state(&split).episodes, 4);
    assert!(split.join(checkpoint::REPLAY).exists());
    train(&opts(cfg, &split, true)).unwrap();
    assert_eq!(state(&split).episodes, cfg.episodes as u64);
    (whole, split)
}

#[test]
fn resuming_at_a_checkpoint_ends_with_the_same_weights() {
    let root = tempfile::tempdir().unwrap();
    let cfg = tiny(Task::Graph);
    let (whole, split) = whole_and_resumed(&cfg, root.path());
    assert_eq!(tensors(&whole), tensors(&split));
    let (sw, ss) = (state(&whole), state(&split));
    assert_eq!(sw.noise_rng, ss.noise_rng);
    assert_eq!(sw.sample_rng, ss.sample_rng);
    assert_eq!(sw.updates, ss.updates);

    // A resume with another config is refused; a fresh run into a used directory too.
    let other = TrainConfig {
        batch: 4,
        ..cfg.clone()
    };
    let e = train(&opts(&other, &split, true)).unwrap_err();
    assert!(e.downcast_ref::<crate::BadInput>().is_some(), "{e}");
    let e = train(&opts(&cfg, &split, false)).unwrap_err();
    assert!(e.to_string().contains("--resume"), "{e}");
}

#[test]
fn resuming_without_a_saved_replay_refills_it() {
    let root = tempfile::tempdir().unwrap();
    let cfg = TrainConfig {
        checkpoint_replay: false,
        ..tiny(Task::Graph)
    };
    let dir = root.path().join("run");
    train(&opts(
        &TrainConfig {
            episodes: 4,
            ..cfg.clone()
        },
        &dir,
        false,
    ))
    .unwrap();
    assert!(!dir.join(checkpoint::REPLAY).exists());
    let before = state(&dir).updates;
    train(&opts(&cfg, &dir, true)).unwrap();
    let after = state(&dir);
    assert_eq!(after.episodes, 8);
    assert!(after.updates > before, "learning resumed after the refill");
    let lines = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    let episodes: Vec<u64> = lines
        .lines()
        .map(|l| {
            serde_json::from_str::<super::metrics::EvalRecord>(l)
                .unwrap()
                .episode
        })
        .collect();
    assert_eq!(episodes, [0, 2, 4, 6, 8]);
}

#[test]
fn a_non_finite_loss_stops_training_and_keeps_the_last_checkpoint() {
    let root = tempfile::tempdir().unwrap();
    let cfg = TrainConfig {
        // Squared errors of ~1e38 overflow f32: the first critic loss is infinite.
        reward_scale: 1e38,
        ..tiny(Task::Graph)
    };
    let dir = root.path().join("run");
    let e = train(&opts(&cfg, &dir, false)).unwrap_err().to_string();
    assert!(
        e.contains("non-finite") && e.contains("last good checkpoint"),
        "{e}"
    );
    assert!(!e.contains('\n'));
    // The checkpoint of episode 0 is intact and loadable.
    let (st, bytes) = checkpoint::read(&dir.join(CHECKPOINT)).unwrap();
    assert_eq!(st.episodes, 0);
    let (_, actor) =
        crate::train::checkpoint::load_checkpoint_actor(&dir.join(CHECKPOINT)).unwrap();
    assert!(actor.params().iter().all(|v| v.is_finite()));
    assert!(!bytes.is_empty());
}

#[test]
fn replayed_histories_are_the_worlds_histories() {
    let spec = WorldSpec {
        horizon: 15,
        ..WorldSpec::paper(policy_format::TaskKind::Localization, 3)
    };
    let mut env = BatchEnv::new(spec, 1, 9).unwrap();
    let shape = ReplayShape {
        envs: 1,
        agents: 3,
        state_dim: env.state_dim(),
        frame_len: env.frame_len(),
        history: spec.obs.history as usize,
    };
    let mut replay = Replay::new(shape, 100, env.feature_scales());
    let (f, h) = (env.frame_len(), env.input_len());
    let mut hists = Vec::new();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    for t in 0..=15u32 {
        let mut states = vec![0.0; env.state_dim()];
        env.write_states(&mut states);
        let mut hist = vec![0.0; 3 * h];
        env.write_histories_f32(&mut hist);
        hists.push(hist);
        let frames: Vec<i8> = (0..3)
            .flat_map(|i| env.newest_frame(0, i).to_vec())
            .collect();
        assert_eq!(frames.len(), 3 * f);
        // Distinct actions per step; the reward encodes t so samples can be located.
        let actions: Vec<f32> = (0..6)
            .map(|k| sim_harness::rng::unit_f32(&mut rng) * if k % 2 == 0 { 1.0 } else { 3.0 })
            .collect();
        if t < 15 {
            env.step(&actions);
        }
        replay.push(0, t, &states, &frames, &actions, &[t as f32]);
    }
    let mut sample = Batch::default();
    for _ in 0..40 {
        assert!(replay.sample(4, &mut rng, &mut sample));
        for b in 0..4 {
            let t = sample.r[b] as usize;
            assert!(t < 15);
            assert_eq!(
                &sample.h[b * 3 * h..(b + 1) * 3 * h],
                &hists[t][..],
                "h at t = {t}"
            );
            assert_eq!(&sample.h2[b * 3 * h..(b + 1) * 3 * h], &hists[t + 1][..]);
        }
    }
}

#[test]
fn the_baselines_train_with_their_inputs() {
    let root = tempfile::tempdir().unwrap();
    // Non-guided: the critic reads the agents' histories.
    let cfg = TrainConfig {
        critic_input: CriticInput::Histories,
        episodes: 4,
        ..tiny(Task::Graph)
    };
    let dir = root.path().join("nonguided");
    train(&opts(&cfg, &dir, false)).unwrap();
    let tensors = tensors(&dir);
    let critic0 = tensors
        .iter()
        .find(|(n, _)| n == "critic.0.weight")
        .unwrap();
    let h = WorldSpec::paper(policy_format::TaskKind::Graph, 3).input_len();
    assert_eq!(critic0.1.len(), 4 * 16 * (3 * h + 3 * 2));

    // No communication: the actor never weighs anything but l and d_T.
    let cfg = TrainConfig {
        observation: Observation::NoCommunication,
        episodes: 4,
        ..tiny(Task::Localization)
    };
    let dir = root.path().join("nocomm");
    let out = train(&opts(&cfg, &dir, false)).unwrap();
    let mask = input_mask(&WorldSpec::paper(cfg.task.kind(), 3).obs, cfg.observation).unwrap();
    let first = &out.actor.layers[0];
    for row in first.weights.chunks_exact(first.inputs) {
        for (w, m) in row.iter().zip(&mask) {
            assert!(*m == 1.0 || *w == 0.0);
        }
        assert!(row.iter().zip(&mask).any(|(w, m)| *m == 1.0 && *w != 0.0));
    }
    assert!(out.last_eval.eval.localized_fraction_at_end.is_some());
}

#[test]
fn a_kill_between_the_replay_and_the_checkpoint_write_loses_nothing() {
    let root = tempfile::tempdir().unwrap();
    let cfg = tiny(Task::Graph);
    let whole = root.path().join("whole");
    train(&opts(&cfg, &whole, false)).unwrap();

    // Checkpoint at episode 4; then the next save got as far as its replay file (episode 6)
    // when the process died: the checkpoint still says 4.
    let split = root.path().join("split");
    let at = |n| TrainConfig {
        episodes: n,
        ..cfg.clone()
    };
    train(&opts(&at(4), &split, false)).unwrap();
    let ahead = root.path().join("ahead");
    train(&opts(&at(6), &ahead, false)).unwrap();
    std::fs::rename(
        split.join(checkpoint::REPLAY),
        split.join(checkpoint::REPLAY_PREVIOUS),
    )
    .unwrap();
    std::fs::copy(
        ahead.join(checkpoint::REPLAY),
        split.join(checkpoint::REPLAY),
    )
    .unwrap();
    assert_eq!(state(&split).episodes, 4);

    train(&opts(&cfg, &split, true)).unwrap();
    assert_eq!(
        tensors(&whole),
        tensors(&split),
        "the replay of episode 4 was not used"
    );
}

#[test]
fn a_run_keeps_its_best_candidates_and_the_selection_picks_the_best_robot() {
    use crate::export::select::{best_trial, select_for_robot};
    let dir = tempfile::tempdir().unwrap();
    let cfg = TrainConfig {
        robot_selection_candidates: 2,
        ..tiny(Task::Graph)
    };
    train(&opts(&cfg, dir.path(), false)).unwrap();
    let evals = state(dir.path()).evals;
    assert!(evals.len() > 2, "{} evaluations", evals.len());
    let kept = checkpoint::candidates(dir.path()).unwrap();
    assert_eq!(kept.len(), 2);
    let headline = |episode: u64| {
        evals
            .iter()
            .find(|r| r.episode == episode)
            .map(|r| r.eval.headline())
            .unwrap()
    };
    let worst_kept = kept
        .iter()
        .map(|(e, _)| headline(*e))
        .fold(f64::INFINITY, f64::min);
    for r in evals
        .iter()
        .filter(|r| kept.iter().all(|(e, _)| *e != r.episode))
    {
        assert!(
            r.eval.headline() <= worst_kept,
            "episode {} dropped",
            r.episode
        );
    }
    for (episode, path) in &kept {
        let saved = checkpoint::read(path).unwrap().0;
        assert_eq!(saved.evals.last().map(|r| r.episode), Some(*episode));
    }

    let selection = select_for_robot(&kept, cfg.seed, (2, 2), None, false)
        .unwrap()
        .unwrap();
    assert_eq!(selection.trials.len(), 2);
    assert!(selection
        .trials
        .iter()
        .all(|t| t.kilobot_return.is_finite()));
    assert_eq!(Some(selection.chosen), best_trial(&selection.trials));
    assert_eq!(
        select_for_robot(&kept, cfg.seed, (2, 2), None, false).unwrap(),
        Some(selection),
        "the selection is deterministic"
    );
    assert_eq!(
        select_for_robot(&[], cfg.seed, (2, 2), None, false).unwrap(),
        None
    );
}

#[test]
fn the_best_trial_is_the_highest_return_and_the_first_of_equals() {
    use crate::export::select::{best_trial, CandidateTrial};
    let trial = |episode, kilobot_return| CandidateTrial {
        episode,
        checkpoint: Default::default(),
        run_eval: 0.0,
        kilobot_return,
        box_return: None,
        refused: false,
    };
    assert_eq!(best_trial(&[]), None);
    let trials = [
        trial(20, 5.0),
        trial(40, 7.0),
        trial(60, 7.0),
        trial(80, 1.0),
    ];
    assert_eq!(best_trial(&trials), Some(1));
}

#[test]
fn a_run_resumes_after_its_folder_and_starting_point_moved_and_with_a_robot_stage_added() {
    let root = tempfile::tempdir().unwrap();
    let (source, stage, moved) = (
        root.path().join("source"),
        root.path().join("stage"),
        root.path().join("moved"),
    );
    train(&opts(&tiny(Task::Graph), &source, false)).unwrap();
    let mut cfg = TrainConfig {
        init_from: Some(source.join(checkpoint::BEST)),
        ..tiny(Task::Graph)
    };
    let total = cfg.episodes;
    cfg.episodes = total / 2;
    train(&opts(&cfg, &stage, false)).unwrap();
    std::fs::rename(&stage, &moved).unwrap();
    // As `train --resume` rebuilds the stage's config from the moved run's own folder.
    cfg.init_from = Some(moved.join("elsewhere").join(checkpoint::BEST));
    cfg.episodes = total;
    // `train --resume --robot-episodes N` adds a robot stage after the run.
    cfg.robot_finetune_episodes = 7;
    let outcome = train(&opts(&cfg, &moved, true)).unwrap();
    assert_eq!(outcome.last_eval.episode, total as u64);
    // Anything else that differs is still refused.
    cfg.seed += 1;
    let err = train(&opts(&cfg, &moved, true)).unwrap_err();
    assert!(err.to_string().contains("config differs"), "{err}");
}

/// `eval_agents` moves the evaluations to another swarm size and nothing else: the trained
/// networks are the same, and the last evaluation is the final actor's figure on that many
/// agents over the run's evaluation episodes.
#[test]
fn eval_agents_evaluates_on_another_swarm_size() {
    use super::metrics::EvalSummary;
    use super::policy::ActorPolicy;
    let root = tempfile::tempdir().unwrap();
    let cfg = tiny(Task::Graph);
    let mut on5 = cfg.clone();
    on5.eval_agents = 5;
    assert_eq!((cfg.evaluation_agents(), on5.evaluation_agents()), (3, 5));
    let (a, b) = (root.path().join("a"), root.path().join("b"));
    train(&opts(&cfg, &a, false)).unwrap();
    train(&opts(&on5, &b, false)).unwrap();
    assert_eq!(tensors(&a), tensors(&b));
    let (sa, sb) = (state(&a), state(&b));
    assert_eq!(sb.evals.last().unwrap().episode, cfg.episodes as u64);
    let (_, actor) = crate::train::checkpoint::load_checkpoint_actor(&b.join(CHECKPOINT)).unwrap();
    let on = |agents: usize| {
        let spec = cfg.world_spec(agents);
        let mut policy = ActorPolicy::new(actor.clone(), input_mask(&spec.obs, cfg.observation));
        let report = sim_harness::paper::run_episodes_spec(
            spec,
            cfg.eval_episodes,
            cfg.eval_seed,
            &mut |x, rows, out| policy.act(x, rows, out),
        )
        .unwrap();
        EvalSummary::from_report(cfg.task, &report)
    };
    assert_eq!(on(5), sb.evals.last().unwrap().eval);
    assert_eq!(on(3), sa.evals.last().unwrap().eval);
    assert_ne!(on(5), on(3));
}

/// With twin critics the checkpoint holds the second critic, its target and its Adam state,
/// so a resumed run still ends bit for bit where an unbroken one does.
#[test]
fn twin_critics_resume_exactly() {
    let root = tempfile::tempdir().unwrap();
    let cfg = TrainConfig {
        twin_critics: true,
        ..tiny(Task::Graph)
    };
    let (whole, split) = whole_and_resumed(&cfg, root.path());
    let t = tensors(&whole);
    for name in [
        "critic2.0.weight",
        "critic2_target.0.weight",
        "adam.critic2.m",
    ] {
        assert!(t.iter().any(|(n, _)| n == name), "{name}");
    }
    assert_eq!(t, tensors(&split));
    // It is another learner than the single-critic run's.
    let single = root.path().join("single");
    train(&opts(&tiny(Task::Graph), &single, false)).unwrap();
    let actor = |t: &[(String, Vec<u8>)]| t.iter().find(|(n, _)| n == "actor.0.weight").cloned();
    assert_ne!(actor(&t), actor(&tensors(&single)));
}

/// `init_actor_only` starts a run on another swarm size from a checkpoint's actor: the
/// critic's input grows with M and is built fresh, the actor's does not. With the critic
/// warm-up longer than the run the actor never steps, so it ends as the checkpoint's.
#[test]
fn init_actor_only_starts_another_swarm_size_from_a_checkpoint_actor() {
    let root = tempfile::tempdir().unwrap();
    let (source, grown) = (root.path().join("on3"), root.path().join("on5"));
    train(&opts(&tiny(Task::Graph), &source, false)).unwrap();
    let best = source.join(checkpoint::BEST);
    let all = TrainConfig {
        init_from: Some(best.clone()),
        critic_warmup_updates: 1_000_000,
        ..TrainConfig::tiny(Task::Graph, 5)
    };
    let err = train(&opts(&all, &root.path().join("refused"), false)).unwrap_err();
    assert!(err.to_string().contains("shapes"), "{err}");
    let actor_only = TrainConfig {
        init_actor_only: true,
        ..all
    };
    train(&opts(&actor_only, &grown, false)).unwrap();
    let actor = |bytes: &[u8]| {
        let st = SafeTensors::deserialize(bytes).unwrap();
        let mut v: Vec<_> = st
            .tensors()
            .into_iter()
            .filter(|(n, _)| n.starts_with("actor."))
            .map(|(n, t)| (n, t.data().to_vec()))
            .collect();
        v.sort();
        v
    };
    let from = actor(&std::fs::read(&best).unwrap());
    assert_eq!(from.len(), 4, "two layers of the tiny actor");
    assert_eq!(actor(&std::fs::read(grown.join(CHECKPOINT)).unwrap()), from);
    // Asking for the actor of no checkpoint is refused up front.
    let alone = TrainConfig {
        init_actor_only: true,
        ..TrainConfig::tiny(Task::Graph, 5)
    };
    let err = alone.validate().unwrap_err();
    assert!(
        err.to_string().contains("init_actor_only needs init_from"),
        "{err}"
    );
}
