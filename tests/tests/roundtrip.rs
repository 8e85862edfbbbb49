//! The user's whole loop on a tiny policy: train a few episodes → export (calibrate, quantize,
//! write the files) → inspect → run the image as firmware in the Kilobot world, and check that
//! every robot's every action is, bit for bit, what the host's int8 path computes from the
//! history that robot's controller actually fed its network.

use firmware::inference::{forward, ActionQ, Scratch};
use host_trainer::export::inspect::inspect_file;
use host_trainer::export::{export, ExportOptions};
use host_trainer::train::checkpoint::load_checkpoint_actor;
use host_trainer::train::{train, Task, TrainConfig, TrainOptions};
use policy_format::{PolicyView, TaskKind};
use sim_harness::kilobot::{evaluate_observed, EpisodeObserver, KilobotConfig, World};

/// A run small enough for the test profile: 3 agents, T = 12, tiny networks, learning rates
/// high enough that eight episodes move the actor's actions away from zero.
fn tiny() -> TrainConfig {
    TrainConfig {
        lr_actor: 1e-2,
        lr_critic: 1e-2,
        updates_per_step: 4,
        eval_every: 4,
        eval_episodes: 2,
        ..TrainConfig::tiny(Task::Graph, 3)
    }
}

/// After every tick, each robot that ran a control step in it: the host recomputes the action
/// from that robot's history with its own view of the image and a scratch of another width.
struct Recompute<'a> {
    host: PolicyView<&'a [u8]>,
    scratch: Scratch<16>,
    seen: Vec<u32>,
    input: Vec<i8>,
    checked: usize,
    nonzero_inputs: usize,
    actions: Vec<ActionQ>,
    mismatches: Vec<String>,
}

impl EpisodeObserver for Recompute<'_> {
    fn start(&mut self, _episode: usize, _seed: u64, world: &mut World) {
        self.seen = vec![0; world.robots().len()];
    }

    fn tick(&mut self, world: &mut World) {
        for (i, robot) in world.robots().iter().enumerate() {
            let c = &robot.firmware.controller;
            if c.control_steps() == self.seen[i] {
                continue;
            }
            self.seen[i] = c.control_steps();
            let history = c.history().expect("the robot runs the image");
            self.input.resize(history.len(), 0);
            history.copy_to(&mut self.input);
            let host = forward(&self.host, (&self.input, &[]), &mut self.scratch);
            if host != c.action() {
                self.mismatches.push(format!(
                    "robot {i} step {}: firmware {:?}, host {host:?}",
                    c.control_steps(),
                    c.action()
                ));
            }
            self.checked += 1;
            self.nonzero_inputs += self.input.iter().filter(|&&q| q != 0).count();
            self.actions.push(host);
        }
    }
}

#[test]
fn train_export_inspect_and_the_firmware_acts_as_the_host_int8_path() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let cfg = tiny();
    let outcome = train(&TrainOptions {
        config: cfg.clone(),
        out: run.clone(),
        resume: false,
        progress: false,
    })
    .unwrap();
    assert_eq!(outcome.last_eval.episode, 8);

    // Export with small counts. The final checkpoint, not `best.safetensors`: a run this short
    // scores no edges at any evaluation, so its best is the untrained start (actions ≈ 0).
    let (cfg, actor) = load_checkpoint_actor(&outcome.checkpoint).unwrap();
    let opts = ExportOptions {
        hex: true,
        c_header: true,
        calibration_episodes: 2,
        calibration_search: Vec::new(),
        eval_episodes: 2,
        kilobot_episodes: 1,
        source: Some(outcome.checkpoint.clone()),
        ..ExportOptions::new(run.join("policy.kpol"))
    };
    let report = export(&actor, &cfg, &opts).unwrap();
    assert_eq!(report.figures.calibration_histories, 2 * 12 * 3);
    for file in [
        "policy.kpol",
        "policy.hex",
        "policy.h",
        "policy.manifest.json",
    ] {
        assert!(run.join(file).exists(), "{file}");
    }

    // Inspect what was written, as a `.kpol` and from the HEX.
    let summary = inspect_file(&run.join("policy.kpol")).unwrap();
    assert_eq!(summary, report.image);
    assert_eq!(summary, inspect_file(&run.join("policy.hex")).unwrap());
    assert_eq!(summary.task, "graph");
    assert!(summary.robot_firmware.fits && summary.kilobot_region.fits);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policy.manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["image"]["crc32"], summary.crc32);

    // Firmware in the loop: a small box so the robots hear each other.
    let bytes = std::fs::read(run.join("policy.kpol")).unwrap();
    let mut config = KilobotConfig::default();
    config.arena.side_mm = Some(120.0);
    config.episode_steps = 40;
    let mut observer = Recompute {
        host: PolicyView::parse(bytes.as_slice()).unwrap(),
        scratch: Scratch::new(),
        seen: Vec::new(),
        input: Vec::new(),
        checked: 0,
        nonzero_inputs: 0,
        actions: Vec::new(),
        mismatches: Vec::new(),
    };
    let (summary, episodes) =
        evaluate_observed(&bytes, &config, TaskKind::Graph, (4, 2, 11), &mut observer).unwrap();
    assert_eq!(summary.episodes, 2);
    assert!(episodes.iter().all(|e| !e.truncated));
    assert!(
        observer.mismatches.is_empty(),
        "{} of {} control steps differ:\n{}",
        observer.mismatches.len(),
        observer.checked,
        observer.mismatches.join("\n")
    );
    // Every robot's every step was checked (4 robots × 40 steps × 2 episodes, at least), on
    // histories holding real observations.
    assert!(observer.checked >= 4 * 40 * 2, "{}", observer.checked);
    assert!(observer.nonzero_inputs > 0);
    // ... and on policies whose actions vary, so a wrong layer would show.
    let mut distinct: Vec<(i8, i8)> = observer.actions.iter().map(|a| (a.r, a.phi)).collect();
    distinct.sort();
    distinct.dedup();
    assert!(distinct.len() >= 3, "actions {distinct:?}");
}
