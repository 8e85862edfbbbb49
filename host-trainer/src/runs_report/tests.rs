//! Discovery and grouping on fake run folders, the ±2σ aggregation, the Markdown table, the
//! robustness conditions, bad input, and one end-to-end report on two tiny trained runs.

use super::discover::{aggregate, discover, group, mean_two_sigma, CurvePoint, GroupKey};
use super::markdown::table;
use super::robustness::conditions;
use super::{write_runs_report, RunsReportOptions};
use crate::train::config::{CriticInput, Observation, Preset, Task, TrainConfig};
use crate::train::metrics::{write_jsonl, EvalRecord, EvalSummary};
use crate::train::{train, TrainOptions};
use crate::BadInput;
use policy_format::ActorLayout;
use sim_harness::kilobot::{Boundary, KilobotConfig};
use std::path::Path;

fn record(episode: u64, headline: f64, wall_s: f64) -> EvalRecord {
    EvalRecord {
        episode,
        updates: episode * 10,
        transitions: episode * 100,
        wall_s,
        eval: EvalSummary {
            episodes: 3,
            mean_return: 10.0 * headline,
            std_return: 1.0,
            edges_per_step_at: None,
            mean_edges_last_100: Some(headline),
            localized_fraction_at: None,
            localized_fraction_at_end: None,
        },
        critic_loss: 0.1,
        mean_q: 1.0,
        noise: 0.1,
    }
}

fn fake_run(dir: &Path, cfg: &TrainConfig, records: &[EvalRecord]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("config.toml"), cfg.to_toml().unwrap()).unwrap();
    write_jsonl(&dir.join("metrics.jsonl"), records).unwrap();
}

fn cfg(task: Task, agents: usize, seed: u64) -> TrainConfig {
    TrainConfig {
        seed,
        critic_input: CriticInput::State,
        ..TrainConfig::preset(Preset::Firmware, task, agents)
    }
}

/// The name `train` gives `c`'s run folder, without the seed.
fn stem(c: &TrainConfig) -> String {
    let dir = c.default_run_dir();
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    name.strip_suffix(&format!("-seed{}", c.seed))
        .unwrap()
        .to_string()
}

#[test]
fn runs_are_found_recursively_and_grouped_by_their_config() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let g4 = cfg(Task::Graph, 4, 0);
    fake_run(
        &root.join("a/graph-4-firmware-seed0"),
        &g4,
        &[record(0, 1.0, 1.0), record(20, 3.0, 60.0)],
    );
    fake_run(
        &root.join("a/graph-4-firmware-seed1"),
        &cfg(Task::Graph, 4, 1),
        &[record(0, 2.0, 1.0)],
    );
    // Misleading name: the config says non-guided.
    let ng = TrainConfig {
        critic_input: CriticInput::Histories,
        ..g4.clone()
    };
    fake_run(
        &root.join("b/graph-4-nonguided-seed0-renamed"),
        &ng,
        &[record(0, 0.5, 2.0)],
    );
    let nc = TrainConfig {
        observation: Observation::NoCommunication,
        ..cfg(Task::Localization, 8, 1)
    };
    fake_run(
        &root.join("localization-8-firmware-nocomm-seed1"),
        &nc,
        &[record(0, 0.25, 9.0)],
    );
    // A copy of a run, a run without evaluations, and a folder that is not a run.
    fake_run(&root.join("z/copy"), &g4, &[record(0, 1.0, 1.0)]);
    let longer = [record(0, 0.5, 2.0), record(20, 0.7, 4.0)];
    fake_run(&root.join("y/longer-rerun"), &ng, &longer);
    fake_run(&root.join("c/empty"), &cfg(Task::Graph, 6, 0), &[]);
    std::fs::create_dir_all(root.join("d")).unwrap();
    std::fs::write(root.join("d/config.toml"), g4.to_toml().unwrap()).unwrap();
    // run.json (sweep) and checkpoint.json (train) beside two runs.
    std::fs::write(
        root.join("a/graph-4-firmware-seed0/run.json"),
        r#"{"machine": {"hostname": "box", "cpus": 16, "cpu_model": "EPYC"}, "wall_s": 123.5,
            "random_baseline": 0.25}"#,
    )
    .unwrap();
    std::fs::write(
        root.join("a/graph-4-firmware-seed1/checkpoint.json"),
        r#"{"random_baseline": 0.35, "evals": []}"#,
    )
    .unwrap();

    let mut notes = Vec::new();
    let runs = discover(root, &mut notes).unwrap();
    assert_eq!(runs.len(), 6, "{runs:?}");
    let groups = group(runs, &mut notes);
    assert_eq!(notes.len(), 3, "{notes:?}");
    assert!(notes
        .iter()
        .any(|n| n.starts_with(&root.join("b").display().to_string())));
    assert!(notes
        .iter()
        .any(|n| n.contains("empty") && n.contains("no evaluations")));
    assert!(notes
        .iter()
        .any(|n| n.contains("copy") && n.contains("same group and seed")));
    let names: Vec<String> = groups.iter().map(|g| g.name()).collect();
    assert_eq!(names, [stem(&g4), stem(&ng), stem(&nc)]);
    assert!(names[1].contains("nonguided") && names[2].contains("nocomm"));
    let g = &groups[0];
    assert_eq!(g.seeds(), [0, 1]);
    let (r0, r1) = (&g.runs[0], &g.runs[1]);
    assert_eq!((r0.wall_s, r1.wall_s), (123.5, 1.0));
    assert_eq!(
        r0.machine.as_deref(),
        Some("hostname: box, cpu_model: EPYC, cpus: 16")
    );
    assert_eq!(
        (r0.has_run_json, r1.has_run_json, r1.machine.clone()),
        (true, false, None)
    );
    assert_eq!(
        (r0.random_baseline, r1.random_baseline),
        (Some(0.25), Some(0.35))
    );
    assert!((g.random_baseline().unwrap() - 0.3).abs() < 1e-12);
    // Final evals 3.0 (seed 0) and 2.0 (seed 1): seed 0 is the best trial.
    assert_eq!(g.best_run().config.seed, 0);
    assert_eq!(g.final_headline(), (2.5, 1.0));
    assert!(groups[1].runs[0].dir.ends_with("y/longer-rerun"));
    assert_eq!(groups[2].key.observation, Observation::NoCommunication);
    assert_eq!(groups[2].runs[0].random_baseline, None);
}

#[test]
fn a_run_in_the_kilobot_model_is_its_own_experiment() {
    let tmp = tempfile::tempdir().unwrap();
    let paper = cfg(Task::Graph, 4, 0);
    let robot = TrainConfig {
        world: crate::train::config::TrainWorld::RobotModel,
        ..paper.clone()
    };
    fake_run(&tmp.path().join("p"), &paper, &[record(0, 1.0, 1.0)]);
    fake_run(&tmp.path().join("k"), &robot, &[record(0, 2.0, 1.0)]);
    let mut notes = Vec::new();
    let groups = group(discover(tmp.path(), &mut notes).unwrap(), &mut notes);
    assert!(notes.is_empty(), "{notes:?}");
    let names: Vec<String> = groups.iter().map(|g| g.name()).collect();
    assert_eq!(names, [stem(&paper), stem(&robot)]);
    assert!(names[1].ends_with("-robot-model"), "{names:?}");
    assert!(groups[0].key.is_guided_full() && !groups[1].key.is_guided_full());
}

/// Streaming actors of each code width are experiments of their own beside the dense actor,
/// whose unused code width does not split its trials.
#[test]
fn a_streaming_actor_is_its_own_experiment_per_code_width() {
    let tmp = tempfile::tempdir().unwrap();
    let dense = cfg(Task::Graph, 4, 0);
    let dense_other_width = TrainConfig {
        actor_code_width: 5,
        seed: 1,
        ..dense.clone()
    };
    let streaming = |w: usize| TrainConfig {
        actor_layout: ActorLayout::Streaming,
        actor_code_width: w,
        ..dense.clone()
    };
    fake_run(&tmp.path().join("d0"), &dense, &[record(0, 1.0, 1.0)]);
    fake_run(
        &tmp.path().join("d1"),
        &dense_other_width,
        &[record(0, 1.0, 1.0)],
    );
    fake_run(
        &tmp.path().join("s7"),
        &streaming(7),
        &[record(0, 2.0, 1.0)],
    );
    fake_run(
        &tmp.path().join("s8"),
        &streaming(8),
        &[record(0, 3.0, 1.0)],
    );
    let mut notes = Vec::new();
    let groups = group(discover(tmp.path(), &mut notes).unwrap(), &mut notes);
    assert!(notes.is_empty(), "{notes:?}");
    let names: Vec<String> = groups.iter().map(|g| g.name()).collect();
    assert_eq!(
        names,
        [stem(&dense), stem(&streaming(7)), stem(&streaming(8))]
    );
    // The firmware preset's own actor (dense) gets no suffix; the others do.
    assert!(names[0].ends_with("-firmware-poses"), "{names:?}");
    assert!(names[1].ends_with("-streaming7"), "{names:?}");
    assert!(names[2].ends_with("-streaming8"), "{names:?}");
    assert_eq!(groups[0].runs.len(), 2);
}

/// A curriculum run (another run's actor, `init_actor_only`) and a run evaluated on another
/// swarm size are experiments of their own, named as `train` names their folders, and stay off
/// the per-agent learning-curve charts, whose figures are on the training swarm from scratch.
#[test]
fn curriculum_and_transfer_runs_are_their_own_experiments() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = cfg(Task::Graph, 6, 0);
    let eval8 = TrainConfig {
        eval_agents: 8,
        ..plain.clone()
    };
    let curriculum = TrainConfig {
        init_from: Some("policies/graph-3.safetensors".into()),
        init_actor_only: true,
        ..eval8.clone()
    };
    for (dir, c) in [("p", &plain), ("e", &eval8), ("c", &curriculum)] {
        fake_run(&tmp.path().join(dir), c, &[record(0, 1.0, 1.0)]);
    }
    let mut notes = Vec::new();
    let groups = group(discover(tmp.path(), &mut notes).unwrap(), &mut notes);
    assert!(notes.is_empty(), "{notes:?}");
    let names: Vec<String> = groups.iter().map(|g| g.name()).collect();
    assert_eq!(names, [stem(&plain), stem(&eval8), stem(&curriculum)]);
    assert!(names[1].ends_with("-eval8") && names[2].ends_with("-curriculum-eval8"));
    let plain_runs: Vec<bool> = groups.iter().map(|g| g.key.is_plain()).collect();
    assert_eq!(plain_runs, [true, false, false]);
    assert_eq!(groups[2].key.eval_agents, 8);
    // Evaluating on the training swarm, said explicitly, is the plain experiment.
    let explicit = TrainConfig {
        eval_agents: 6,
        ..plain.clone()
    };
    assert_eq!(GroupKey::of(&explicit), GroupKey::of(&plain));
}

#[test]
fn curves_are_mean_and_two_sigma_over_the_trials_at_each_episode() {
    let a = vec![(0, 1.0), (20, 3.0)];
    let b = vec![(0, 3.0), (20, 5.0), (40, 7.0)];
    let c = aggregate(&[a, b]);
    let p = |episode, mean, two_sigma, trials| CurvePoint {
        episode,
        mean,
        two_sigma,
        trials,
    };
    assert_eq!(
        c,
        [p(0, 2.0, 2.0, 2), p(20, 4.0, 2.0, 2), p(40, 7.0, 0.0, 1)]
    );
    let (m, s) = mean_two_sigma(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
    assert_eq!((m, s), (5.0, 4.0));
    assert!(mean_two_sigma(&[]).0.is_nan());
}

#[test]
fn localization_is_cross_evaluated_on_the_papers_swarm_sizes_too() {
    use super::cross::cross_sizes;
    assert_eq!(
        cross_sizes(Task::Localization, &[8, 2, 4, 8]),
        vec![2, 3, 4, 5, 8, 16]
    );
    assert_eq!(cross_sizes(Task::Graph, &[6, 2, 4, 6]), vec![2, 4, 6]);
}

#[test]
fn markdown_tables_escape_pipes_and_pad_short_rows() {
    let t = table(
        &["a", "b"],
        &[vec!["1".into(), "x|y".into()], vec!["2".into()]],
    );
    assert_eq!(t, "| a | b |\n|---|---|\n| 1 | x\\|y |\n| 2 |  |\n");
}

#[test]
fn each_robustness_condition_changes_one_factor() {
    let base = KilobotConfig::default();
    let c = conditions(base);
    let levels: Vec<String> = c
        .iter()
        .map(|c| format!("{}: {}", c.factor, c.level))
        .collect();
    assert_eq!(c.len(), 10, "{levels:?}");
    assert_eq!(c[0].config, base);
    let losses: Vec<f64> = c
        .iter()
        .filter(|c| c.factor == "IR loss")
        .map(|c| c.config.channel.loss_probability)
        .collect();
    assert_eq!(losses, [0.0, 0.10, 0.25, 0.50]);
    let sigmas: Vec<f64> = c
        .iter()
        .filter(|c| c.factor == "distance noise")
        .map(|c| c.config.channel.distance.sigma_mm)
        .collect();
    assert_eq!(sigmas, [0.0, 5.0, 10.0]);
    for x in &c[1..] {
        let changed = [
            x.config.channel != base.channel,
            x.config.motors != base.motors,
            x.config.arena != base.arena,
        ];
        assert_eq!(changed.iter().filter(|&&b| b).count(), 1, "{}", x.level);
        assert_eq!(x.config.collision, base.collision);
        assert_eq!(x.config.episode_steps, base.episode_steps);
    }
    let torus = c.iter().find(|c| c.factor == "arena").unwrap();
    assert_eq!(torus.config.arena.boundary, Boundary::Torus);
    let high = c.iter().find(|c| c.factor == "motor noise").unwrap();
    assert_eq!(
        high.config.motors.speed_noise,
        2.0 * base.motors.speed_noise
    );
}

fn options(runs: &Path, out: &Path) -> RunsReportOptions {
    RunsReportOptions {
        runs: runs.to_path_buf(),
        out: out.to_path_buf(),
        cross_episodes: 2,
        robustness_episodes: 1,
        policies: None,
        seed: 3,
        progress: false,
        off_world: true,
    }
}

#[test]
fn no_runs_or_an_unreadable_folder_is_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for runs in [tmp.path().join("missing"), tmp.path().to_path_buf()] {
        let e = write_runs_report(&options(&runs, &out)).unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
        assert!(!e.to_string().contains('\n'), "{e}");
    }
    let bad = tmp.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("config.toml"), "agents = \"four\"").unwrap();
    std::fs::write(bad.join("metrics.jsonl"), "").unwrap();
    let e = write_runs_report(&options(tmp.path(), &out)).unwrap_err();
    assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
}

/// CRC-32 (IEEE), for checking PNG chunks.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Checks the signature, that IHDR comes first with a non-empty size, every chunk's CRC, at
/// least one IDAT and IEND last; returns the size.
fn check_png(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let (mut at, mut kinds, mut size) = (8, Vec::new(), (0, 0));
    while at < b.len() {
        let len = u32::from_be_bytes(b[at..at + 4].try_into().unwrap()) as usize;
        let body = &b[at + 4..at + 8 + len];
        let crc = u32::from_be_bytes(b[at + 8 + len..at + 12 + len].try_into().unwrap());
        assert_eq!(crc32(body), crc, "{}: chunk CRC", path.display());
        let kind = String::from_utf8_lossy(&body[..4]).into_owned();
        if kind == "IHDR" {
            let w = u32::from_be_bytes(body[4..8].try_into().unwrap());
            let h = u32::from_be_bytes(body[8..12].try_into().unwrap());
            size = (w, h);
        }
        kinds.push(kind);
        at += 12 + len;
    }
    assert_eq!(kinds.first().map(String::as_str), Some("IHDR"));
    assert_eq!(kinds.last().map(String::as_str), Some("IEND"));
    assert!(kinds.iter().any(|k| k == "IDAT"));
    assert!(size.0 >= 200 && size.1 >= 100, "{size:?}");
    size
}

#[test]
fn a_report_on_two_tiny_runs_writes_every_figure_it_references() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    let mut names = Vec::new();
    for agents in [2, 3] {
        let config = TrainConfig {
            episodes: 4,
            noise_decay_episodes: 4,
            checkpoint_replay: false,
            threads: 1,
            ..TrainConfig::tiny(Task::Graph, agents)
        };
        let out = runs.join(format!("graph-{agents}-firmware-seed0"));
        names.push(stem(&config));
        train(&TrainOptions {
            config,
            out,
            resume: false,
            progress: false,
        })
        .unwrap();
    }
    let out = tmp.path().join("report");
    let empty = tmp.path().join("no-policies");
    std::fs::create_dir_all(&empty).unwrap();
    let opts = RunsReportOptions {
        policies: Some(empty),
        ..options(&runs, &out)
    };
    let s = write_runs_report(&opts).unwrap();
    let md = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    for name in &names {
        assert!(md.contains(name), "{name} missing from\n{md}");
        assert!(out.join("policies").join(format!("{name}.kpol")).is_file());
    }
    let pngs: Vec<&str> = md
        .split("](")
        .skip(1)
        .filter_map(|rest| rest.split(')').next())
        .filter(|f| f.ends_with(".png"))
        .collect();
    for kind in [
        "learning-curves-graph-firmware-",
        "cross-eval-graph.png",
        "progression-8-agents.png",
    ] {
        assert!(
            pngs.iter().any(|f| f.starts_with(kind)),
            "{kind} not referenced: {pngs:?}"
        );
    }
    for f in &pngs {
        check_png(&out.join(f));
    }
    assert_eq!(pngs.len(), s.figures.len());
    // Two policies + random on 2 and 3 agents; the 3-agent policy's progression on 8 agents.
    assert_eq!(s.cross.len(), 1);
    assert_eq!(
        (s.cross[0].rows.len(), s.cross[0].sizes.clone()),
        (3, vec![2, 3])
    );
    assert_eq!(s.progressions.len(), 1);
    assert_eq!(s.progressions[0].mean_edges.len(), 13);
    assert_eq!(s.robustness.len(), 2);
    assert!(s
        .robustness
        .iter()
        .all(|r| r.rows.len() == 10 && r.float_paper.is_some()));
    // Each condition also ran the float checkpoint in the firmware's place.
    assert!(s
        .robustness
        .iter()
        .flat_map(|r| &r.rows)
        .all(|row| row.float_return.is_some_and(|(m, _)| m.is_finite())));
    assert!(md.contains("Robustness") && md.contains("Wall-clock"));
    assert!(md.contains("int8 of float here"), "{md}");
    assert!(s.notes.iter().any(|n| n.contains("no *.kpol images")));
    // Reproducible from the seed: the same evaluations again.
    let again = write_runs_report(&RunsReportOptions {
        out: tmp.path().join("again"),
        robustness_episodes: 0,
        ..opts
    })
    .unwrap();
    assert_eq!(again.cross, s.cross);
    assert_eq!(again.progressions, s.progressions);
    assert!(serde_json::to_string(&s).unwrap().contains("\"cross\""));
}
