//! The grid file and its expansion into an ordered list of runs ([`Plan`]).
//!
//! A grid file is TOML: the top level is the main grid, each `[[extra]]` table one more grid
//! that inherits every key it does not set from the top level (its `[train]` table is merged
//! key by key into the top level's).

use crate::train::config::one_line;
use crate::train::{CriticInput, Observation, Preset, Task, TrainConfig};
use crate::BadInput;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One grid as written in the file (every key optional; `extra` only at the top level).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Tasks (default `["graph"]`).
    pub tasks: Option<Vec<Task>>,
    /// Agent counts (default `[4]`).
    pub agents: Option<Vec<usize>>,
    /// Seeds `0..trials` (default 1 trial); exclusive with `seeds`.
    pub trials: Option<u64>,
    /// Explicit seeds; exclusive with `trials`.
    pub seeds: Option<Vec<u64>>,
    /// Presets (default `["firmware"]`).
    pub presets: Option<Vec<Preset>>,
    /// Values of `train --critic-input` (default: the preset's own critic input).
    pub critic_inputs: Option<Vec<CriticInput>>,
    /// Values of `train --observation` (default: the preset's, `full`).
    pub observations: Option<Vec<Observation>>,
    /// Episode budget of every run.
    pub episodes: Option<usize>,
    /// Wall-time budget of every run in minutes (0: none).
    pub minutes: Option<f64>,
    /// Export each run's best checkpoint as a policy image (default false).
    pub export: Option<bool>,
    /// Any [`TrainConfig`] field, as in `train --config` TOML.
    pub train: Option<toml::Table>,
    /// More grids, each inheriting the top level's keys.
    pub extra: Option<Vec<GridSpec>>,
}

/// Keys of a `[train]` table that are the grid's axes (or its top-level keys).
const AXES: [(&str, &str); 6] = [
    ("task", "tasks"),
    ("agents", "agents"),
    ("preset", "presets"),
    ("seed", "trials or seeds"),
    ("critic_input", "critic_inputs"),
    ("observation", "observations"),
];

/// One run of the sweep, fully resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// Position in the grid (what `--index` selects).
    pub index: usize,
    /// Folder name (`TrainConfig::default_run_dir`'s last component).
    pub name: String,
    /// The run directory: `<out>/<name>`.
    pub dir: PathBuf,
    /// The resolved config (with the grid's `threads`; the runner may lower it to 1).
    pub config: TrainConfig,
    /// Whether the grid sets `threads` itself (then the runner leaves it alone).
    pub threads_set: bool,
    /// Export the best checkpoint at the end.
    pub export: bool,
}

/// The expanded grid.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    /// The runs, in order.
    pub runs: Vec<PlannedRun>,
    /// What was left out and why (invalid combinations, duplicates).
    pub notes: Vec<String>,
}

fn bad(msg: String) -> anyhow::Error {
    BadInput(msg).into()
}

/// Reads and expands the grid file at `path` with runs under `out`.
pub fn load(path: &Path, out: &Path) -> anyhow::Result<Plan> {
    let text =
        std::fs::read_to_string(path).map_err(|e| bad(format!("{}: {e}", path.display())))?;
    expand(&text, out).map_err(|e| match e.downcast_ref::<BadInput>() {
        Some(b) => bad(format!("{}: {b}", path.display())),
        None => e,
    })
}

/// Parses and expands a grid document with runs under `out`.
pub fn expand(text: &str, out: &Path) -> anyhow::Result<Plan> {
    let spec: GridSpec = toml::from_str(text).map_err(|e| bad(one_line(&e)))?;
    let mut plan = Plan::default();
    let extras = spec.extra.clone().unwrap_or_default();
    let mut grids = vec![("the main grid".to_string(), spec.clone())];
    for (i, x) in extras.into_iter().enumerate() {
        if x.extra.is_some() {
            return Err(bad(format!("extra grid {}: [[extra]] cannot nest", i + 1)));
        }
        grids.push((format!("extra grid {}", i + 1), inherit(&spec, x)));
    }
    for (label, g) in &grids {
        expand_one(g, label, out, &mut plan).map_err(|e| match e.downcast_ref::<BadInput>() {
            Some(b) => bad(format!("{label}: {b}")),
            None => e,
        })?;
    }
    if plan.runs.is_empty() {
        return Err(bad("the grid has no runs".into()));
    }
    Ok(plan)
}

/// `x` with every unset key taken from `main`.
fn inherit(main: &GridSpec, x: GridSpec) -> GridSpec {
    let (trials, seeds) = if x.trials.is_some() || x.seeds.is_some() {
        (x.trials, x.seeds)
    } else {
        (main.trials, main.seeds.clone())
    };
    let mut train = main.train.clone().unwrap_or_default();
    for (k, v) in x.train.unwrap_or_default() {
        train.insert(k, v);
    }
    GridSpec {
        tasks: x.tasks.or_else(|| main.tasks.clone()),
        agents: x.agents.or_else(|| main.agents.clone()),
        trials,
        seeds,
        presets: x.presets.or_else(|| main.presets.clone()),
        critic_inputs: x.critic_inputs.or_else(|| main.critic_inputs.clone()),
        observations: x.observations.or_else(|| main.observations.clone()),
        episodes: x.episodes.or(main.episodes),
        minutes: x.minutes.or(main.minutes),
        export: x.export.or(main.export),
        train: Some(train),
        extra: None,
    }
}

fn axis<T: Clone>(v: &Option<Vec<T>>, default: T, key: &str) -> anyhow::Result<Vec<T>> {
    Ok(optional_axis(v, key)?
        .into_iter()
        .map(|x| x.unwrap_or(default.clone()))
        .collect())
}

/// The axis' values, or one `None` (the preset's own value) when the grid does not set it.
fn optional_axis<T: Clone>(v: &Option<Vec<T>>, key: &str) -> anyhow::Result<Vec<Option<T>>> {
    match v {
        Some(v) if v.is_empty() => Err(bad(format!("{key} is empty"))),
        Some(v) => Ok(v.iter().cloned().map(Some).collect()),
        None => Ok(vec![None]),
    }
}

fn kebab<T: serde::Serialize>(v: T) -> String {
    toml::Value::try_from(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

fn expand_one(g: &GridSpec, label: &str, out: &Path, plan: &mut Plan) -> anyhow::Result<()> {
    let tasks = axis(&g.tasks, Task::Graph, "tasks")?;
    let agents = axis(&g.agents, 4, "agents")?;
    let presets = axis(&g.presets, Preset::Firmware, "presets")?;
    let critics = optional_axis(&g.critic_inputs, "critic_inputs")?;
    let observations = optional_axis(&g.observations, "observations")?;
    let seeds: Vec<u64> = match (g.trials, &g.seeds) {
        (Some(_), Some(_)) => return Err(bad("give trials or seeds, not both".into())),
        (Some(0), None) => return Err(bad("trials must be at least 1".into())),
        (Some(n), None) => (0..n).collect(),
        (None, Some(s)) if s.is_empty() => return Err(bad("seeds is empty".into())),
        (None, Some(s)) => s.clone(),
        (None, None) => vec![0],
    };
    let mut base = g.train.clone().unwrap_or_default();
    for (key, instead) in AXES {
        if base.contains_key(key) {
            return Err(bad(format!(
                "[train] {key}: set it with the grid's {instead}"
            )));
        }
    }
    for (key, given) in [
        ("episodes", g.episodes.is_some()),
        ("minutes", g.minutes.is_some()),
    ] {
        if given && base.contains_key(key) {
            return Err(bad(format!(
                "{key} is given both at the top level and in [train]"
            )));
        }
    }
    if let Some(e) = g.episodes {
        base.insert("episodes".into(), toml::Value::Integer(e as i64));
    }
    if let Some(m) = g.minutes {
        base.insert("minutes".into(), toml::Value::Float(m));
    }
    let threads_set = base.contains_key("threads");
    for &task in &tasks {
        for &preset in &presets {
            for &critic in &critics {
                for &obs in &observations {
                    if obs == Some(Observation::NoCommunication) && task != Task::Localization {
                        plan.notes.push(format!(
                            "{label}: skipped {} × observation {} (only the localization task has it)",
                            task.name(),
                            kebab(Observation::NoCommunication)
                        ));
                        continue;
                    }
                    for &m in &agents {
                        for &seed in &seeds {
                            let mut t = base.clone();
                            t.insert("seed".into(), toml::Value::Integer(seed as i64));
                            if let Some(c) = critic {
                                t.insert("critic_input".into(), toml::Value::String(kebab(c)));
                            }
                            if let Some(o) = obs {
                                t.insert("observation".into(), toml::Value::String(kebab(o)));
                            }
                            let text = toml::to_string(&t)?;
                            let config = TrainConfig::from_toml_layers(
                                Some(&text),
                                Some(preset),
                                Some(task),
                                Some(m),
                            )
                            .map_err(|e| {
                                bad(format!("{} {m} agents seed {seed}: {e:#}", task.name()))
                            })?;
                            push(plan, config, out, threads_set, g.export.unwrap_or(false))?;
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

fn push(
    plan: &mut Plan,
    config: TrainConfig,
    out: &Path,
    threads_set: bool,
    export: bool,
) -> anyhow::Result<()> {
    let name = config
        .default_run_dir()
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if let Some(prev) = plan.runs.iter().find(|r| r.name == name) {
        if prev.config != config || prev.export != export {
            return Err(bad(format!(
                "{name} appears twice with different settings (folders must be unique)"
            )));
        }
        plan.notes.push(format!(
            "{name} appears twice: kept once, at index {}",
            prev.index
        ));
        return Ok(());
    }
    plan.runs.push(PlannedRun {
        index: plan.runs.len(),
        dir: out.join(&name),
        name,
        config,
        threads_set,
        export,
    });
    Ok(())
}
