//! Regression tests of the shipped artifacts in `policies/` (produced by the commands in
//! `policies/README.md`): each image decodes and matches its manifest and float checkpoint,
//! the int8 path stays within 5 % of the float policy in the paper world and, as firmware in
//! the loop, in the Kilobot world (the float checkpoint in the int8 network's place on the same
//! episodes), and each policy keeps at least the level it was measured at when it was shipped
//! (fixed seeds; the floors are those measurements less a margin, so a retrained policy that
//! falls below what was shipped fails here).

use host_trainer::evaluate::{evaluate, EvalRequest};
use policy_format::{PolicyView, TaskKind};
use std::path::PathBuf;

fn shipped(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../policies")
        .join(name)
}

fn eval(
    checkpoint: Option<&str>,
    policy: Option<&str>,
    agents: usize,
    episodes: usize,
) -> host_trainer::train::metrics::EvalSummary {
    let args = EvalRequest {
        checkpoint: checkpoint.map(shipped),
        policy: policy.map(shipped),
        baseline: None,
        task: None,
        agents: Some(agents),
        episodes,
        seed: 11,
        world: Default::default(),
        robot_off: Vec::new(),
        float: false,
        observation: None,
        start_square: None,
        progress: false,
    };
    evaluate(&args).expect("evaluation").summary
}

/// The shipped float policy `stem` on `agents` agents (30 episodes, seed 11), after checking
/// that its int8 image's return is at least 95 % of it on the same episodes.
fn float_with_int8_within_5_percent(
    stem: &str,
    agents: usize,
) -> host_trainer::train::metrics::EvalSummary {
    float_with_int8_within_5_percent_over(stem, agents, 30)
}

/// [`float_with_int8_within_5_percent`] over `episodes` episodes of seed 11.
fn float_with_int8_within_5_percent_over(
    stem: &str,
    agents: usize,
    episodes: usize,
) -> host_trainer::train::metrics::EvalSummary {
    let float = eval(Some(&format!("{stem}.safetensors")), None, agents, episodes);
    let int8 = eval(None, Some(&format!("{stem}.kpol")), agents, episodes);
    assert!(
        int8.mean_return >= 0.95 * float.mean_return,
        "{stem}: int8 {} vs float {}",
        int8.mean_return,
        float.mean_return
    );
    float
}

/// Kilobot-world episodes the firmware-in-the-loop comparisons run (seed 11): at 100, the
/// paired int8 − float difference has a standard error of about 2.5 % of the return.
const KILOBOT_EPISODES: usize = 100;

/// The shipped image `stem` as firmware on every robot of the default Kilobot world, and the
/// same episodes with its float checkpoint in the int8 network's place (the rest of the
/// firmware unchanged), as `host-trainer firmware-vs-float` measures them; asserts the
/// firmware's return is at most 5 % below the float one (the gate users run) and at most 10 %
/// above it (further above would point to a mismatch between the two, not to luck).
fn kilobot_firmware_within_5_percent_of_float(
    stem: &str,
    agents: usize,
) -> host_trainer::export::outcome::KilobotFigures {
    use host_trainer::firmware_vs_float::{measure, FirmwareVsFloatRequest};
    let args = FirmwareVsFloatRequest {
        policy: shipped(&format!("{stem}.kpol")),
        checkpoint: Some(shipped(&format!("{stem}.safetensors"))),
        allow_foreign_checkpoint: false,
        agents: Some(agents),
        episodes: KILOBOT_EPISODES,
        seed: 11,
        max_loss: 5.0,
        progress: false,
    };
    let r = measure(&args).expect("runs");
    let ratio = r.firmware.mean_return / r.float.mean_return;
    assert!(
        (0.95..=1.10).contains(&ratio),
        "{stem} in the Kilobot world: firmware {} vs float {} ({:.1} %)",
        r.firmware.mean_return,
        r.float.mean_return,
        100.0 * ratio
    );
    assert_eq!(r.firmware.truncated_episodes, 0, "{stem}");
    r.firmware
}

fn manifest(name: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(shipped(name)).expect("manifest");
    serde_json::from_str(&text).expect("manifest is JSON")
}

/// Every shipped image decodes, and its manifest describes exactly these bytes.
#[test]
fn shipped_images_decode_and_match_their_manifests() {
    for stem in [
        "graph-3",
        "graph-4",
        "graph-6",
        "graph-6-robot",
        "graph-4-robot",
        "localization",
        "localization-nocomm",
        "localization-robot",
    ] {
        let bytes = std::fs::read(shipped(&format!("{stem}.kpol"))).expect("image");
        let view = PolicyView::parse(bytes.as_slice()).expect("valid image");
        let m = manifest(&format!("{stem}.manifest.json"));
        let text = m.to_string();
        assert!(
            text.contains(&bytes.len().to_string()),
            "{stem}: size not in the manifest"
        );
        let want = if stem.starts_with("localization") {
            TaskKind::Localization
        } else {
            TaskKind::Graph
        };
        assert_eq!(view.meta().task, want, "{stem}");
        assert!(
            shipped(&format!("{stem}.safetensors")).exists(),
            "{stem}: float checkpoint"
        );
    }
}

#[test]
fn graph_6_int8_stays_within_5_percent_of_float_and_keeps_its_level() {
    let float = float_with_int8_within_5_percent("graph-6", 6);
    // Measured when shipped: 11.57 edges per step over the last 100 steps (float, 30
    // episodes).
    let edges = float.mean_edges_last_100.unwrap();
    assert!(edges >= 10.0, "graph-6 on 6 agents: {edges} edges");
    // On 8 agents, measured 16.73 at t = 150 and 19.33 at t = 350 (500 episodes of seed 5:
    // 16.39 and 20.46). The paper shows about 20 at t = 350; at t = 150 this policy is
    // still gathering (results/FINDINGS.md, "The curriculum").
    let eight = eval(Some("graph-6.safetensors"), None, 8, 30);
    let at = eight.edges_per_step_at.unwrap();
    assert!(
        at["150"] >= 14.5 && at["350"] >= 17.0,
        "graph-6 on 8 agents: {at:?}"
    );
}

/// The graph-6 image as firmware on every robot of the default Kilobot world (IR loss,
/// distance and motor noise, bodies, walls) stays within 5 % of its float checkpoint run in
/// the int8 network's place on the same episodes, and keeps its level. Against the float
/// policy's paper-world return it reaches about 33 %, and the float policy itself about the
/// same in the Kilobot world, so that gap is the policy's sim-to-real gap, not the
/// firmware's (results/FINDINGS.md, "Firmware against float").
#[test]
fn graph_6_firmware_in_the_kilobot_world_stays_within_5_percent_of_float() {
    let report = kilobot_firmware_within_5_percent_of_float("graph-6", 6);
    // Measured on the Kilobot's legs: firmware 637.0, float 621.1 (102.6 %); a random image
    // scores about 0. (On the lateral legs it was trained beside: 1453.3.)
    assert!(report.mean_return >= 500.0, "return {}", report.mean_return);
}

/// graph-6-robot (a blend of the default run's robot-stage choice and its fine-tune over the
/// mix of worlds and legs, exported for 6 robots): as firmware on 6 robots it scores three
/// times the paper-world graph-6, at least its float paper-world return, and stays within 5 %
/// of its float checkpoint in the same Kilobot world.
#[test]
fn graph_6_robot_firmware_beats_graph_6_in_the_kilobot_world() {
    // 100 episodes: on 30 the 6-robot returns spread so far that int8 reads 90.6 % of float
    // (100: 98.7 %; the export's 500 of seed 0: 102.4 %).
    let float = float_with_int8_within_5_percent_over("graph-6-robot", 6, 100);
    let report = kilobot_firmware_within_5_percent_of_float("graph-6-robot", 6);
    // Measured when shipped: float paper world 1980.5 (100 episodes, seed 11); Kilobot world
    // firmware 2159.5, where graph-6 scores 637.0 on the same episodes and the graph-6-robot
    // it replaced, trained on the lateral legs, 1014.0.
    assert!(
        report.mean_return >= 1900.0 && report.mean_return >= float.mean_return,
        "Kilobot world {} vs float paper world {}",
        report.mean_return,
        float.mean_return
    );
}

/// The default `train`'s paper-world policy (its paper stage's `best.safetensors`, before the
/// robot stage): the default run's quality goal, at least 4.0 edges per step over the
/// last 100 steps on 4 agents (random: about 0.35, at most 6).
#[test]
fn graph_4_paper_stage_meets_the_trainer_goal_of_4_edges() {
    let float = float_with_int8_within_5_percent("graph-4", 4);
    // Measured when shipped: 5.24 (30 episodes, seed 11; 4.93 on 500 episodes).
    let edges = float.mean_edges_last_100.unwrap();
    assert!(edges >= 4.0, "graph-4 on 4 agents: {edges} edges");
}

#[test]
fn graph_4_firmware_in_the_kilobot_world_stays_within_5_percent_of_float() {
    let report = kilobot_firmware_within_5_percent_of_float("graph-4", 4);
    // Measured on the Kilobot's legs: firmware 1094.1, float 1041.0 (100 episodes, seed 11:
    // 105.1 %), about half the paper-world return (on the lateral legs: 620.0, 30 %), which is
    // why `train` ships the robot stage's policy instead.
    assert!(report.mean_return >= 900.0, "return {}", report.mean_return);
}

/// The default run's robot-stage choice blended with its fine-tune in the robot model over a
/// mix of worlds and legs: as firmware in the default Kilobot world it scores at least its
/// float paper-world return's 95 % (the goal every export checks) and twice the image it
/// replaced, which was trained on the lateral legs only.
#[test]
fn graph_4_robot_firmware_keeps_its_paper_world_return_in_the_kilobot_world() {
    let float = float_with_int8_within_5_percent("graph-4-robot", 4);
    let report = kilobot_firmware_within_5_percent_of_float("graph-4-robot", 4);
    // Measured when shipped: float 981.7 (30 episodes, seed 11); in the Kilobot world
    // firmware 1144.8 (100 episodes, seed 11): 117 % of the paper-world float; the export's
    // 100 Kilobot episodes gave 124.7 % of its 500 paper-world episodes. The image it
    // replaced scored 565.6 here.
    assert!(
        report.mean_return >= 0.95 * float.mean_return && report.mean_return >= 1000.0,
        "Kilobot world {} vs float paper world {}",
        report.mean_return,
        float.mean_return
    );
}

#[test]
fn graph_3_int8_stays_within_5_percent_of_float_and_keeps_its_level() {
    let float = float_with_int8_within_5_percent("graph-3", 3);
    // Measured when shipped: 3.0 of the 3 possible edges (float, 30 episodes).
    let edges = float.mean_edges_last_100.unwrap();
    assert!(edges >= 2.7, "graph-3 on 3 agents: {edges} edges");
    // On 8 agents at t = 150: measured 11.0 (the paper reports about 6 for its 3-agent policy).
    let eight = eval(Some("graph-3.safetensors"), None, 8, 30);
    let at = eight.edges_per_step_at.unwrap();
    assert!(at["150"] >= 9.0, "graph-3 on 8 agents: {at:?}");
}

#[test]
fn graph_3_firmware_in_the_kilobot_world_stays_within_5_percent_of_float() {
    let report = kilobot_firmware_within_5_percent_of_float("graph-3", 3);
    // Measured when shipped: firmware 402.2, float 417.6 (100 episodes, seed 11: 96.3 %).
    assert!(report.mean_return >= 320.0, "return {}", report.mean_return);
}

#[test]
fn localization_int8_stays_within_5_percent_of_float_and_keeps_its_level() {
    let float = float_with_int8_within_5_percent("localization", 8);
    // Measured when shipped: 99.2 % localized at the end (float), 97.5 % (int8).
    let end = float.localized_fraction_at_end.unwrap();
    assert!(end >= 0.9, "localization: {end} localized at the end");
}

#[test]
fn localization_firmware_in_the_kilobot_world_stays_within_5_percent_of_float() {
    let report = kilobot_firmware_within_5_percent_of_float("localization", 8);
    // Measured when shipped: firmware 1830.7, float 1854.7 (100 episodes, seed 11: 98.7 %).
    let end = report.localized_fraction_at_end.unwrap();
    assert!(end >= 0.45, "{end} localized at the end");
}

/// `localization` blended with its fine-tune over the mix of worlds and legs: int8 within 5 % of float
/// in the paper world, and as firmware within 5 % of its float checkpoint in the Kilobot
/// world; its level in both.
#[test]
fn localization_robot_int8_and_firmware_stay_within_5_percent_of_float() {
    let float = float_with_int8_within_5_percent("localization-robot", 8);
    // Measured when shipped: 89.6 % localized at the end (float), return 2692.7.
    let end = float.localized_fraction_at_end.unwrap();
    assert!(
        end >= 0.88,
        "localization-robot: {end} localized at the end"
    );
    let report = kilobot_firmware_within_5_percent_of_float("localization-robot", 8);
    // Measured when shipped: firmware 1874.6, float 1869.3 (100 episodes, seed 11: 100.3 %),
    // 68.8 % localized at the end.
    let end = report.localized_fraction_at_end.unwrap();
    assert!(end >= 0.6, "{end} localized at the end");
}

/// The no-communication baseline: a checkpoint trained with only each frame's `l` and `d_T`,
/// whose first layer holds zeros for every other input, so its image ignores what the
/// firmware's frames carry beyond them; int8 within 5 % of float, and its level.
#[test]
fn localization_nocomm_is_a_baseline_that_hears_nothing() {
    use host_trainer::train::config::Observation;
    let (cfg, actor) = host_trainer::train::checkpoint::load_checkpoint_actor(&shipped(
        "localization-nocomm.safetensors",
    ))
    .expect("checkpoint");
    assert_eq!(cfg.observation, Observation::NoCommunication);
    let obs = policy_format::ObservationSpec::paper(TaskKind::Localization);
    let first = &actor.layers()[0];
    let heard: usize = actor
        .weights(0)
        .chunks_exact(first.inputs)
        .map(|row| {
            row.iter()
                .enumerate()
                .filter(|&(j, &w)| j % obs.frame_len() >= 2 && w != 0.0)
                .count()
        })
        .sum();
    assert_eq!(heard, 0, "weights on inputs the baseline must not hear");
    let float = float_with_int8_within_5_percent("localization-nocomm", 8);
    // Measured when shipped: return 2,767.0 and 96.7 % localized at the end (float, 30
    // episodes, seed 11); int8 2,763.3.
    let end = float.localized_fraction_at_end.unwrap();
    assert!(
        end >= 0.9,
        "localization-nocomm: {end} localized at the end"
    );
}

/// `policies/localization` leans on what its neighbours tell it: run without it (each frame's
/// `l` and `d_T` only, `eval --observation no-communication`) it loses about half its return,
/// while `localization-nocomm`, trained without, does as well as it with everything.
#[test]
fn localization_without_its_neighbours_loses_half_its_return() {
    let run = |stem: &str, observation| {
        let args = EvalRequest {
            checkpoint: Some(shipped(&format!("{stem}.safetensors"))),
            policy: None,
            baseline: None,
            task: None,
            agents: Some(8),
            episodes: 30,
            seed: 11,
            world: Default::default(),
            robot_off: Vec::new(),
            float: false,
            observation,
            start_square: None,
            progress: false,
        };
        evaluate(&args).expect("evaluation").summary.mean_return
    };
    use host_trainer::train::config::Observation;
    let full = run("localization", None);
    let deaf = run("localization", Some(Observation::NoCommunication));
    let baseline = run("localization-nocomm", None);
    // Measured when shipped: 3,021.0 with its neighbours, 1,719.2 without (56.9 %); the
    // baseline 2,767.0.
    assert!(deaf < 0.75 * full, "without neighbours {deaf}, with {full}");
    assert!(
        baseline > 0.85 * full,
        "baseline {baseline}, localization {full}"
    );
}
