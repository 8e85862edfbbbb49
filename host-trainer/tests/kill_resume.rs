//! `train --resume` after a `kill -9`: the killed run's checkpoint is intact (it is written
//! atomically), the resumed run continues from it, and it ends with exactly the weights of a
//! run that was never interrupted (nothing lost but the episodes after the checkpoint, which
//! are redone identically).

use safetensors::SafeTensors;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_host-trainer");

/// A run small enough for the test profile that checkpoints every 2 episodes.
const CONFIG: &str = r#"
minutes = 0.0
envs = 2
horizon = 12
actor_hidden = [8]
critic_hidden = [16]
batch = 8
replay_capacity = 200
warmup_transitions = 20
noise_decay_episodes = 6
updates_per_step = 2
eval_every = 2
checkpoint_every = 2
eval_episodes = 2
threads = 1
robot_finetune_episodes = 0
"#;

fn train(dir: &Path, config: &Path, episodes: u64, resume: bool) -> Command {
    let mut cmd = Command::new(BIN);
    cmd.args(["train", "--no-export", "--json", "--out"])
        .arg(dir)
        .args(["--episodes", &episodes.to_string()]);
    if resume {
        // The run's own config.toml applies; only the episode budget may change.
        cmd.arg("--resume");
    } else {
        cmd.args(["--agents", "3", "--seed", "4", "--config"])
            .arg(config);
    }
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    cmd
}

/// Episodes recorded in the run's checkpoint, if it has one that parses.
fn checkpointed_episodes(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("checkpoint.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("episodes")?.as_u64()
}

fn tensors(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let bytes = std::fs::read(dir.join("checkpoint.safetensors")).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let mut v: Vec<_> = st
        .tensors()
        .into_iter()
        .map(|(n, t)| (n, t.data().to_vec()))
        .collect();
    v.sort();
    v
}

#[test]
fn resume_after_kill_9_ends_where_an_uninterrupted_run_ends() {
    let root = tempfile::tempdir().unwrap();
    let config = root.path().join("tiny.toml");
    std::fs::write(&config, CONFIG).unwrap();

    // A run that would go on for a long time, killed with SIGKILL once it has checkpointed
    // past its start.
    let killed = root.path().join("killed");
    let mut child = train(&killed, &config, 1_000_000, false).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    while checkpointed_episodes(&killed).unwrap_or(0) < 4 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        assert!(
            Instant::now() < deadline,
            "no checkpoint past episode 4 in 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix: no destructor, no flush, no signal handler
    child.wait().unwrap();
    let at_kill = checkpointed_episodes(&killed).expect("the checkpoint survives the kill");
    let target = at_kill + 4;

    let status = train(&killed, &config, target, true).status().unwrap();
    assert!(status.success(), "resume failed: {status}");
    assert_eq!(
        checkpointed_episodes(&killed),
        Some(target),
        "killed at {at_kill}"
    );

    let whole = root.path().join("whole");
    let status = train(&whole, &config, target, false).status().unwrap();
    assert!(status.success());
    assert_eq!(
        tensors(&killed),
        tensors(&whole),
        "the resumed run's weights differ from the uninterrupted run's"
    );
    let metrics = std::fs::read_to_string(killed.join("metrics.jsonl")).unwrap();
    let episodes: Vec<u64> = metrics
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["episode"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert!(
        episodes.windows(2).all(|w| w[0] < w[1]),
        "evaluations repeated or out of order after the resume: {episodes:?}"
    );
    assert_eq!(episodes.last(), Some(&target));
}
