//! Finding training runs under a folder and grouping them into experiments.
//!
//! A run folder is any folder holding both `config.toml` and `metrics.jsonl` (what `train`
//! writes). Its group is read from the config, never from the folder's name: (task, agents,
//! preset, critic input, observation); the trials of a group are its seeds. A `run.json`
//! beside the two files (written by `sweep`) supplies the machine, the wall time and the
//! random baseline; without it the wall time is the last evaluation's `wall_s` and the random
//! baseline comes from `checkpoint.json`.

use crate::train::checkpoint::{BEST, CHECKPOINT};
use crate::train::config::{CriticInput, Observation, Preset, Task, TrainConfig, TrainWorld};
use crate::train::metrics::EvalRecord;
use crate::BadInput;
use policy_format::ActorLayout;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One training run found on disk.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// The run folder.
    pub dir: PathBuf,
    /// Its resolved config.
    pub config: TrainConfig,
    /// Every evaluation, in file order.
    pub records: Vec<EvalRecord>,
    /// Wall-clock seconds of training.
    pub wall_s: f64,
    /// The machine that trained it (from `run.json`).
    pub machine: Option<String>,
    /// The random policy's headline figure on the run's evaluation episodes, when recorded.
    pub random_baseline: Option<f64>,
    /// Whether `run.json` was there.
    pub has_run_json: bool,
}

impl RunInfo {
    /// The last evaluation's headline figure.
    pub fn final_headline(&self) -> f64 {
        self.records.last().map_or(f64::NAN, |r| r.eval.headline())
    }

    /// The best evaluation's headline figure.
    pub fn best_headline(&self) -> f64 {
        self.records
            .iter()
            .map(|r| r.eval.headline())
            .fold(f64::NAN, f64::max)
    }

    /// Episodes trained (the last evaluation's).
    pub fn episodes(&self) -> u64 {
        self.records.last().map_or(0, |r| r.episode)
    }

    /// `best.safetensors`, or the last checkpoint when there is none.
    pub fn best_checkpoint(&self) -> PathBuf {
        let best = self.dir.join(BEST);
        if best.is_file() {
            best
        } else {
            self.dir.join(CHECKPOINT)
        }
    }
}

/// What makes runs trials of the same experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct GroupKey {
    /// Task.
    pub task: Task,
    /// Agents trained with.
    pub agents: usize,
    /// Preset.
    pub preset: Preset,
    /// Guided (state), guided with distances, or non-guided (histories).
    pub critic_input: CriticInput,
    /// Full or no-communication observations.
    pub observation: Observation,
    /// The training world (a run in the robot model is another experiment, and its
    /// evaluations are in that world).
    pub world: TrainWorld,
    /// Started from another run's actor (`init_actor_only`: a curriculum over swarm sizes).
    pub curriculum: bool,
    /// Agents the evaluations ran on (the training swarm unless `eval_agents` was set), so
    /// the curve and the final and best figures are on this many agents.
    pub eval_agents: usize,
    /// How the actor reads the history, and the streaming encoder's code width (0 for the
    /// dense actor, whose runs share a group whatever their unused width).
    pub actor_layout: ActorLayout,
    pub actor_code_width: usize,
}

impl GroupKey {
    /// The key of a run's config.
    pub fn of(c: &TrainConfig) -> Self {
        GroupKey {
            task: c.task,
            agents: c.agents,
            preset: c.preset,
            critic_input: c.critic_input,
            observation: c.observation,
            world: c.world,
            curriculum: c.init_actor_only,
            eval_agents: c.evaluation_agents(),
            actor_layout: c.actor_layout,
            actor_code_width: match c.actor_layout {
                ActorLayout::Dense => 0,
                ActorLayout::Streaming => c.actor_code_width,
            },
        }
    }

    /// The run folder name `train` picks for this experiment, without `-seed<N>`
    /// ([`TrainConfig::default_run_dir`], so the two conventions cannot drift apart).
    pub fn name(&self) -> String {
        let c = TrainConfig {
            critic_input: self.critic_input,
            observation: self.observation,
            world: self.world,
            init_actor_only: self.curriculum,
            eval_agents: self.eval_agents,
            seed: 0,
            actor_layout: self.actor_layout,
            actor_code_width: self.actor_code_width,
            ..TrainConfig::preset(self.preset, self.task, self.agents)
        };
        let dir = c.default_run_dir();
        let name = dir
            .file_name()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        match name.strip_suffix("-seed0") {
            Some(stem) => stem.to_string(),
            None => name,
        }
    }

    /// The paper's method: a guided critic (on the state, with or without distances) and
    /// full observations.
    pub fn is_guided_full(&self) -> bool {
        self.critic_input != CriticInput::Histories
            && self.observation == Observation::Full
            && self.world == TrainWorld::Paper
    }

    /// Trained from scratch and evaluated on its own swarm: the runs a learning-curve chart
    /// per agent count compares.
    pub fn is_plain(&self) -> bool {
        !self.curriculum && self.eval_agents == self.agents
    }

    /// Ordering: task, preset, variant, agents, actor layout.
    pub fn sort_key(&self) -> (u8, u8, u8, u8, u8, bool, usize, usize, u8, usize) {
        (
            self.task as u8,
            self.preset as u8,
            self.world as u8,
            self.observation as u8,
            self.critic_input as u8,
            self.curriculum,
            self.eval_agents,
            self.agents,
            self.actor_layout as u8,
            self.actor_code_width,
        )
    }
}

/// The trials of one experiment, sorted by seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// What the trials share.
    pub key: GroupKey,
    /// One run per seed.
    pub runs: Vec<RunInfo>,
}

impl Group {
    /// [`GroupKey::name`].
    pub fn name(&self) -> String {
        self.key.name()
    }

    /// The trials' seeds.
    pub fn seeds(&self) -> Vec<u64> {
        self.runs.iter().map(|r| r.config.seed).collect()
    }

    /// The headline figure against episodes, mean ± 2σ over trials.
    pub fn curve(&self) -> Vec<CurvePoint> {
        let trials: Vec<Vec<(u64, f64)>> = self
            .runs
            .iter()
            .map(|r| {
                r.records
                    .iter()
                    .map(|e| (e.episode, e.eval.headline()))
                    .collect()
            })
            .collect();
        aggregate(&trials)
    }

    /// The final evaluations' headline figures, mean and 2σ over trials.
    pub fn final_headline(&self) -> (f64, f64) {
        let v: Vec<f64> = self.runs.iter().map(RunInfo::final_headline).collect();
        mean_two_sigma(&v)
    }

    /// The trial whose final evaluation is best (its `best.safetensors` is the group's policy).
    pub fn best_run(&self) -> &RunInfo {
        self.runs
            .iter()
            .max_by(|a, b| a.final_headline().total_cmp(&b.final_headline()))
            .expect("a group has at least one run")
    }

    /// Mean of the recorded random baselines (`None` when no trial recorded one).
    pub fn random_baseline(&self) -> Option<f64> {
        let v: Vec<f64> = self.runs.iter().filter_map(|r| r.random_baseline).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// One point of an aggregated learning curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Episodes trained.
    pub episode: u64,
    /// Mean over the trials evaluated at this episode.
    pub mean: f64,
    /// Twice their standard deviation (population, over trials; 0 for one trial).
    pub two_sigma: f64,
    /// Trials evaluated at this episode.
    pub trials: usize,
}

/// Mean and twice the population standard deviation of `v` (NaN mean for none).
pub fn mean_two_sigma(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, 0.0);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    (mean, 2.0 * var.sqrt())
}

/// Mean ± 2σ over trials at every episode any trial was evaluated at (trials of one config
/// evaluate at the same episodes; a trial stopped early by its wall-clock limit simply drops
/// out of the later points).
pub fn aggregate(trials: &[Vec<(u64, f64)>]) -> Vec<CurvePoint> {
    let mut episodes: Vec<u64> = trials.iter().flatten().map(|&(e, _)| e).collect();
    episodes.sort_unstable();
    episodes.dedup();
    episodes
        .into_iter()
        .map(|episode| {
            let v: Vec<f64> = trials
                .iter()
                .filter_map(|t| t.iter().find(|&&(e, _)| e == episode).map(|&(_, y)| y))
                .collect();
            let (mean, two_sigma) = mean_two_sigma(&v);
            CurvePoint {
                episode,
                mean,
                two_sigma,
                trials: v.len(),
            }
        })
        .collect()
}

fn bad(path: &Path, what: impl std::fmt::Display) -> anyhow::Error {
    BadInput(format!("{}: {what}", path.display())).into()
}

/// Every run folder under `root` (recursively, `root` included; symbolic links are not
/// followed into), sorted by path. Folders without evaluations yet are skipped with a note in
/// `notes`. An unreadable folder or a malformed run is a [`BadInput`].
pub fn discover(root: &Path, notes: &mut Vec<String>) -> anyhow::Result<Vec<RunInfo>> {
    let meta = std::fs::metadata(root).map_err(|e| bad(root, e))?;
    if !meta.is_dir() {
        return Err(bad(root, "not a folder"));
    }
    let mut runs = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("config.toml").is_file() && dir.join("metrics.jsonl").is_file() {
            match read_run(&dir)? {
                Some(run) => runs.push(run),
                None => notes.push(format!("{}: no evaluations yet, skipped", dir.display())),
            }
            continue;
        }
        let entries = std::fs::read_dir(&dir).map_err(|e| bad(&dir, e))?;
        for entry in entries {
            let entry = entry.map_err(|e| bad(&dir, e))?;
            let ty = entry.file_type().map_err(|e| bad(&entry.path(), e))?;
            if ty.is_dir() {
                stack.push(entry.path());
            }
        }
    }
    runs.sort_by(|a, b| a.dir.cmp(&b.dir));
    Ok(runs)
}

/// Reads one run folder (`None` when it has no evaluations yet).
pub fn read_run(dir: &Path) -> anyhow::Result<Option<RunInfo>> {
    let config = TrainConfig::load(&dir.join("config.toml"))?;
    let metrics = dir.join("metrics.jsonl");
    let text = std::fs::read_to_string(&metrics).map_err(|e| bad(&metrics, e))?;
    let mut records = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: EvalRecord = serde_json::from_str(line)
            .map_err(|e| bad(&metrics, format!("line {}: {e}", i + 1)))?;
        records.push(r);
    }
    if records.is_empty() {
        return Ok(None);
    }
    let run_json = read_json(&dir.join("run.json"))?;
    let checkpoint_json = read_json(&dir.join("checkpoint.json")).unwrap_or(None);
    let number = |v: &Option<serde_json::Value>, key: &str| {
        v.as_ref()
            .and_then(|v| v.get(key))
            .and_then(serde_json::Value::as_f64)
    };
    let wall_s =
        number(&run_json, "wall_s").unwrap_or_else(|| records.last().map_or(0.0, |r| r.wall_s));
    let random_baseline = number(&run_json, "random_baseline")
        .or_else(|| number(&checkpoint_json, "random_baseline"));
    let machine = run_json
        .as_ref()
        .and_then(|v| v.get("machine"))
        .map(describe_machine);
    Ok(Some(RunInfo {
        dir: dir.to_path_buf(),
        config,
        records,
        wall_s,
        machine,
        random_baseline,
        has_run_json: run_json.is_some(),
    }))
}

fn read_json(path: &Path) -> anyhow::Result<Option<serde_json::Value>> {
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| bad(path, e))
}

/// A one-line description of `run.json`'s `machine` (an object of facts, or a string).
pub fn describe_machine(v: &serde_json::Value) -> String {
    const PREFERRED: [&str; 10] = [
        "hostname",
        "host",
        "cpu_model",
        "cpu",
        "model",
        "cpus",
        "cores",
        "threads",
        "memory_gib",
        "os",
    ];
    let scalar = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => Some(s.clone()),
        serde_json::Value::Number(n) => Some(n.to_string()),
        serde_json::Value::Bool(b) => Some(b.to_string()),
        _ => None,
    };
    match v {
        serde_json::Value::Object(m) => {
            let picked: Vec<String> = PREFERRED
                .iter()
                .filter_map(|k| m.get(*k).and_then(scalar).map(|s| format!("{k}: {s}")))
                .collect();
            let parts = if picked.is_empty() {
                m.iter()
                    .filter_map(|(k, v)| scalar(v).map(|s| format!("{k}: {s}")))
                    .take(6)
                    .collect()
            } else {
                picked
            };
            parts.join(", ")
        }
        other => scalar(other).unwrap_or_else(|| other.to_string()),
    }
}

/// Groups `runs` by [`GroupKey`], each group's trials sorted by seed. Of two runs with the
/// same group and seed (a copy, or a rerun) the one that trained fewer episodes is dropped,
/// with a note.
pub fn group(runs: Vec<RunInfo>, notes: &mut Vec<String>) -> Vec<Group> {
    let mut groups: Vec<Group> = Vec::new();
    for run in runs {
        let key = GroupKey::of(&run.config);
        let Some(g) = groups.iter_mut().find(|g| g.key == key) else {
            groups.push(Group {
                key,
                runs: vec![run],
            });
            continue;
        };
        let Some(twin) = g.runs.iter_mut().find(|r| r.config.seed == run.config.seed) else {
            g.runs.push(run);
            continue;
        };
        // Keep the one that trained longer (the first found on a tie).
        let (kept, dropped) = if run.episodes() > twin.episodes() {
            let old = std::mem::replace(twin, run);
            (twin.dir.clone(), old.dir)
        } else {
            (twin.dir.clone(), run.dir)
        };
        notes.push(format!(
            "{}: same group and seed as {} (which trained longer or was found first), skipped",
            dropped.display(),
            kept.display()
        ));
    }
    for g in &mut groups {
        g.runs.sort_by_key(|r| r.config.seed);
    }
    groups.sort_by_key(|g| g.key.sort_key());
    groups
}
