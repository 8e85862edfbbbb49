//! Grid expansion: order, skipped combinations, inheritance of `[[extra]]` grids, overrides,
//! errors, and the shipped grid files.

use super::grid::*;
use crate::train::{CriticInput, Observation, Preset, Task, TrainConfig};
use crate::BadInput;
use std::path::Path;

/// (task, agents, seed, critic input, observation) of every run, in order.
fn axes(plan: &Plan) -> Vec<(Task, usize, u64, CriticInput, Observation)> {
    plan.runs
        .iter()
        .map(|r| {
            let c = &r.config;
            (c.task, c.agents, c.seed, c.critic_input, c.observation)
        })
        .collect()
}

#[test]
fn expansion_order_skips_and_overrides() {
    let text = r#"
        tasks = ["graph", "localization"]
        agents = [3, 2]
        trials = 2
        critic_inputs = ["state"]
        observations = ["full", "no-communication"]
        episodes = 40
        [train]
        horizon = 12
        actor_hidden = [8]
        [[extra]]
        tasks = ["graph"]
        agents = [4]
        seeds = [7]
        critic_inputs = ["histories"]
        export = true
        [extra.train]
        horizon = 5
    "#;
    let plan = expand(text, Path::new("o")).unwrap();
    use CriticInput::{Histories, State};
    use Observation::{Full, NoCommunication as NoComm};
    use Task::{Graph, Localization as Loc};
    let expected = vec![
        (Graph, 3, 0, State, Full),
        (Graph, 3, 1, State, Full),
        (Graph, 2, 0, State, Full),
        (Graph, 2, 1, State, Full),
        (Loc, 3, 0, State, Full),
        (Loc, 3, 1, State, Full),
        (Loc, 2, 0, State, Full),
        (Loc, 2, 1, State, Full),
        (Loc, 3, 0, State, NoComm),
        (Loc, 3, 1, State, NoComm),
        (Loc, 2, 0, State, NoComm),
        (Loc, 2, 1, State, NoComm),
        (Graph, 4, 7, Histories, Full),
    ];
    assert_eq!(axes(&plan), expected);
    // The extra grid inherits both observations: its graph × no-communication is left out too.
    assert_eq!(plan.notes.len(), 2, "{:?}", plan.notes);
    assert!(
        plan.notes[0].starts_with("the main grid: skipped graph × observation no-communication")
    );
    assert!(plan.notes[1].starts_with("extra grid 1: skipped graph"));
    for (i, r) in plan.runs.iter().enumerate() {
        assert_eq!(r.index, i);
        let name = r.config.default_run_dir();
        assert_eq!(
            Some(r.name.as_str()),
            name.file_name().and_then(|n| n.to_str())
        );
        assert_eq!(r.dir, Path::new("o").join(&r.name));
        assert_eq!(r.config.episodes, 40);
        assert_eq!(r.config.actor_hidden, [8]);
        assert_eq!(r.config.preset, Preset::Firmware);
        assert!(!r.threads_set);
    }
    let last = plan.runs.last().unwrap();
    assert_eq!((last.config.horizon, last.export), (5, true));
    assert!(last.name.contains("nonguided") && last.name.ends_with("-seed7"));
    assert!(plan.runs[8].name.contains("-nocomm"));
    assert_eq!(plan.runs[0].config.horizon, 12);
    assert!(!plan.runs[0].export);
    // Untouched fields keep the preset's values.
    let fw = TrainConfig::preset(Preset::Firmware, Task::Graph, 3);
    assert_eq!(plan.runs[0].config.batch, fw.batch);
    assert_eq!(plan.runs[0].config.minutes, fw.minutes);
}

#[test]
fn unset_axes_keep_the_presets_values_and_duplicates_are_kept_once() {
    let text = "agents = [2]\npresets = [\"paper\", \"firmware\"]\n[[extra]]\nagents = [2, 5]\n";
    let plan = expand(text, Path::new("o")).unwrap();
    let got: Vec<_> = plan
        .runs
        .iter()
        .map(|r| (r.config.preset, r.config.agents))
        .collect();
    use Preset::{Firmware, Paper};
    assert_eq!(got, [(Paper, 2), (Firmware, 2), (Paper, 5), (Firmware, 5)]);
    assert_eq!(plan.notes.len(), 2, "{:?}", plan.notes);
    assert!(plan.notes.iter().all(|n| n.contains("appears twice")));
    for r in &plan.runs {
        let preset = TrainConfig::preset(r.config.preset, Task::Graph, r.config.agents);
        assert_eq!(r.config, preset, "{}", r.name);
    }
    let plan = expand("[train]\nthreads = 2\nminutes = 1.5\n", Path::new("o")).unwrap();
    assert_eq!(axes(&plan).len(), 1);
    assert!(plan.runs[0].threads_set);
    assert_eq!(plan.runs[0].config.minutes, 1.5);
}

#[test]
fn bad_grids_are_input_errors_on_one_line() {
    for (text, needle) in [
        ("agent = [2]", "unknown field"),
        ("tasks = [\"flocking\"]", "flocking"),
        ("critic_inputs = [\"camera\"]", "camera"),
        ("trials = 2\nseeds = [1]", "not both"),
        ("trials = 0", "at least 1"),
        ("agents = []", "agents is empty"),
        ("agents = [0]", "agents (--agents) = 0: must be in 1..=128"),
        ("[train]\nseed = 3", "trials or seeds"),
        ("[train]\nno_such = 3", "no_such"),
        ("episodes = 3\n[train]\nepisodes = 4", "both"),
        (
            "tasks = [\"graph\"]\nobservations = [\"no-communication\"]",
            "no runs",
        ),
        ("[[extra]]\n[[extra.extra]]", "cannot nest"),
        ("tasks = [", "TOML"),
    ] {
        let e = expand(text, Path::new("o")).unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{text}: {e}");
        let msg = format!("{e:#}");
        assert!(!msg.contains('\n'), "{msg}");
        assert!(msg.contains(needle), "{text}: {msg}");
    }
}

#[test]
fn the_shipped_grids_expand() {
    let paper = expand(include_str!("../../../sweeps/paper.toml"), Path::new("o")).unwrap();
    assert_eq!(paper.runs.len(), 2 * 7 * 4 + 4 + 4);
    assert!(paper
        .runs
        .iter()
        .all(|r| r.export && r.config.episodes == 3000));
    let nonguided = paper
        .runs
        .iter()
        .filter(|r| r.config.critic_input == CriticInput::Histories)
        .map(|r| (r.config.task, r.config.agents));
    assert!(nonguided.eq([(Task::Graph, 4); 4]));
    let nocomm = paper
        .runs
        .iter()
        .filter(|r| r.config.observation == Observation::NoCommunication)
        .map(|r| (r.config.task, r.config.agents));
    assert!(nocomm.eq([(Task::Localization, 1); 4]));
    // The claims grid: 2 trials of the critics on graph-4 per preset, and one matched
    // localization pair on 16 agents picked by return.
    let claims = expand(include_str!("../../../sweeps/claims.toml"), Path::new("o")).unwrap();
    assert_eq!(claims.runs.len(), 10);
    let paper: Vec<_> = claims
        .runs
        .iter()
        .filter(|r| r.config.preset == Preset::Paper)
        .map(|r| (r.config.critic_input, r.config.seed, r.config.episodes))
        .collect();
    assert_eq!(
        paper,
        [
            (CriticInput::State, 0, 1600),
            (CriticInput::State, 1, 1600),
            (CriticInput::Histories, 0, 1600),
            (CriticInput::Histories, 1, 1600)
        ]
    );
    assert!(
        claims
            .runs
            .iter()
            .filter(|r| r.config.task == Task::Localization)
            .all(|r| r.config.agents == 16
                && r.config.best_by == crate::train::config::BestBy::Return)
    );
    assert!(claims
        .runs
        .iter()
        .all(|r| r.config.minutes == 0.0 && r.config.robot_finetune_episodes == 0));
    let quick = expand(include_str!("../../../sweeps/quick.toml"), Path::new("o")).unwrap();
    assert!(quick.runs.len() >= 4);
    assert!(quick
        .runs
        .iter()
        .all(|r| r.config.episodes <= 16 && !r.export));
}
