//! Saving a checkpoint all or nothing, and refusing checkpoints no run could have written.

use super::*;
use crate::train::config::Task;
use crate::train::{train, TrainOptions};

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    v
}

/// A tiny graph run of 3 agents trained into `root/run`: its config and folder.
fn tiny_run(root: &Path) -> (TrainConfig, PathBuf) {
    let dir = root.join("run");
    let cfg = TrainConfig::tiny(Task::Graph, 3);
    train(&TrainOptions {
        config: cfg.clone(),
        out: dir.clone(),
        resume: false,
        progress: false,
    })
    .unwrap();
    (cfg, dir)
}

/// A save that fails on one of its files (here `checkpoint.json` is a folder; on a full disk
/// the write fails the same way) changes none of the run's files and leaves no temporary;
/// the error names the file.
#[test]
fn a_failed_save_leaves_the_last_checkpoint_as_it_was_and_no_temporaries() {
    let root = tempfile::tempdir().unwrap();
    let (cfg, dir) = tiny_run(root.path());
    let (mut state, bytes) = read(&dir.join(CHECKPOINT)).unwrap();
    let spec = cfg.world_spec(cfg.agents);
    let ddpg = crate::ddpg::DdpgConfig::from_train(&cfg, spec.state_dim(), spec.input_len());
    let mut learner = GuidedDdpg::new(ddpg, cfg.seed);
    restore(&bytes, &state, &mut learner).unwrap();
    let env = sim_harness::paper::BatchEnv::new(spec, cfg.envs, cfg.seed).unwrap();
    let replay_shape = crate::replay::ReplayShape {
        envs: cfg.envs,
        agents: cfg.agents,
        state_dim: env.state_dim(),
        frame_len: env.frame_len(),
        history: spec.obs.history as usize,
    };
    let replay = Replay::new(replay_shape, cfg.replay_capacity, env.feature_scales());

    std::fs::remove_file(dir.join("checkpoint.json")).unwrap();
    std::fs::create_dir(dir.join("checkpoint.json")).unwrap();
    let before = files(&dir);
    state.episodes += 2;
    let e = save(&dir, &learner, &state, Some(&replay)).unwrap_err();
    assert!(e.to_string().contains("checkpoint.json"), "{e}");
    assert!(
        before == files(&dir),
        "a failed save changed the run's files"
    );
    let names: Vec<String> = before.iter().map(|f| f.0.clone()).collect();
    assert!(!names.iter().any(|n| n.contains("tmp")), "{names:?}");

    // The folder out of the way, the same save goes through and keeps a generation.
    std::fs::remove_dir(dir.join("checkpoint.json")).unwrap();
    save(&dir, &learner, &state, Some(&replay)).unwrap();
    assert_eq!(
        read(&dir.join(CHECKPOINT)).unwrap().0.episodes,
        state.episodes
    );
    assert_eq!(
        read(&dir.join(CHECKPOINT_PREVIOUS)).unwrap().0.episodes,
        state.episodes - 2
    );
    let names: Vec<String> = files(&dir).into_iter().map(|f| f.0).collect();
    assert!(!names.iter().any(|n| n.contains("tmp")), "{names:?}");
}

/// Every checkpoint shipped in `policies/` still loads under the ranges and the finiteness
/// check (they are what `eval`, `export` and `firmware-vs-float` are pointed at).
#[test]
fn the_shipped_checkpoints_pass_every_check_at_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|x| x == "safetensors") {
            load_checkpoint_state_actor(&path).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 6, "{n} checkpoints");
}

/// Metadata that parses but could not come from a run is refused by [`parse_state`], naming
/// the file and the field; bytes that are not a checkpoint are refused without a panic.
#[test]
fn parse_state_refuses_metadata_no_run_could_write() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/graph-4.safetensors");
    let bytes = std::fs::read(&path).unwrap();
    let state = parse_state(&bytes, &path).unwrap();
    let with = |edit: &dyn Fn(&mut TrainState)| {
        let mut s = state.clone();
        edit(&mut s);
        let meta = HashMap::from([(META_KEY.to_string(), serde_json::to_string(&s).unwrap())]);
        let empty: Vec<(String, TensorView<'_>)> = Vec::new();
        safetensors::tensor::serialize(empty, Some(meta)).unwrap()
    };
    for (edit, needle) in [
        (
            &(|s: &mut TrainState| s.config.agents = 0) as &dyn Fn(&mut TrainState),
            "agents (--agents) = 0",
        ),
        (&|s: &mut TrainState| s.config.gamma = 1.5, "gamma = 1.5"),
        (
            &|s: &mut TrainState| s.config.actor_hidden = vec![100_000],
            "actor_hidden",
        ),
        (&|s: &mut TrainState| s.format = "other".into(), "format"),
    ] {
        let e = parse_state(&with(edit), Path::new("x.safetensors")).unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
        let text = e.to_string();
        assert!(
            text.starts_with("x.safetensors: ") && text.contains(needle),
            "{text}"
        );
    }
    for junk in [&b""[..], b"abc", &[0xff; 16], &bytes[..100]] {
        assert!(parse_state(junk, Path::new("j")).is_err());
    }
}

/// A `critic_motors` run from a checkpoint without: the critics' first layers gain zero
/// weights on the motor inputs and keep every other weight, so they compute what the
/// checkpoint's did.
#[test]
fn a_widened_warm_start_adds_zero_weights_for_the_motor_inputs() {
    let root = tempfile::tempdir().unwrap();
    let (cfg, dir) = tiny_run(root.path());
    let (state, bytes) = read(&dir.join(CHECKPOINT)).unwrap();
    let learner = |cfg: &TrainConfig| {
        let spec = cfg.world_spec(cfg.agents);
        let ddpg = crate::ddpg::DdpgConfig::from_train(cfg, spec.state_dim(), spec.input_len());
        (GuidedDdpg::new(ddpg, cfg.seed), spec.state_dim())
    };
    let (mut plain, s_plain) = learner(&cfg);
    restore(&bytes, &state, &mut plain).unwrap();
    let motors_cfg = TrainConfig {
        critic_motors: true,
        ..cfg.clone()
    };
    let (mut motors, s_motors) = learner(&motors_cfg);
    let count = 3 * cfg.agents;
    assert_eq!(s_motors, s_plain + count);
    // Without widening the shapes do not match.
    assert!(warm_start(&bytes, &mut motors).is_err());
    warm_start_widened(&bytes, &mut motors, s_plain, count).unwrap();
    for (a, b) in [
        (plain.critic(), motors.critic()),
        (plain.critic_target(), motors.critic_target()),
    ] {
        let (n_in, n_wide) = (a.layers()[0].inputs, b.layers()[0].inputs);
        assert_eq!(n_wide, n_in + count);
        for (row_a, row_b) in a.weights(0).chunks(n_in).zip(b.weights(0).chunks(n_wide)) {
            assert_eq!(&row_b[..s_plain], &row_a[..s_plain]);
            assert!(row_b[s_plain..s_plain + count].iter().all(|w| *w == 0.0));
            assert_eq!(&row_b[s_plain + count..], &row_a[s_plain..]);
        }
        for l in 1..a.layers().len() {
            assert_eq!(a.weights(l), b.weights(l));
        }
    }
    assert_eq!(plain.actor().weights(0), motors.actor().weights(0));
}
