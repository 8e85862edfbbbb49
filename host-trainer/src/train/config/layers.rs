//! The config's layers: preset defaults, then a TOML file, then command-line values
//! ([`Overrides`]), and the resolved config's own file (`config.toml` in the run directory).

use super::one_line;
use super::schema::{CriticInput, Observation, Preset, Task, TrainConfig, TrainWorld};
use crate::BadInput;
use std::path::{Path, PathBuf};

impl TrainConfig {
    /// `preset` defaults overridden by the fields of a TOML document (any subset of the
    /// fields; unknown keys are an error). A `preset`, `task` or `agents` key in the document
    /// picks the defaults when the corresponding argument is `None`.
    pub fn from_toml_layers(
        toml_text: Option<&str>,
        preset: Option<Preset>,
        task: Option<Task>,
        agents: Option<usize>,
    ) -> anyhow::Result<Self> {
        let table: toml::Table = match toml_text {
            Some(text) => {
                toml::from_str(text).map_err(|e| BadInput(format!("config: {}", one_line(&e))))?
            }
            None => toml::Table::new(),
        };
        let pick =
            |key: &str| -> anyhow::Result<Option<toml::Value>> { Ok(table.get(key).cloned()) };
        let preset = match (preset, pick("preset")?) {
            (Some(p), _) => p,
            (None, Some(v)) => v
                .try_into()
                .map_err(|e| BadInput(format!("config: preset: {}", one_line(&e))))?,
            (None, None) => Preset::Firmware,
        };
        let task = match (task, pick("task")?) {
            (Some(t), _) => t,
            (None, Some(v)) => v
                .try_into()
                .map_err(|e| BadInput(format!("config: task: {}", one_line(&e))))?,
            (None, None) => Task::Graph,
        };
        let agents = match (agents, pick("agents")?) {
            (Some(a), _) => a,
            (None, Some(v)) => v
                .try_into()
                .map_err(|e| BadInput(format!("config: agents: {}", one_line(&e))))?,
            (None, None) => 4,
        };
        let base = Self::preset(preset, task, agents);
        let mut merged = toml::Table::try_from(&base)?;
        for (k, v) in table {
            merged.insert(k, v);
        }
        merged.insert("preset".into(), toml::Value::try_from(preset)?);
        merged.insert("task".into(), toml::Value::try_from(task)?);
        merged.insert("agents".into(), toml::Value::Integer(agents as i64));
        let config: TrainConfig = merged
            .try_into()
            .map_err(|e| BadInput(format!("config: {}", one_line(&e))))?;
        config.validate()?;
        Ok(config)
    }

    /// Reads a resolved config (a run directory's `config.toml`).
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
        let config: TrainConfig = toml::from_str(&text)
            .map_err(|e| BadInput(format!("{}: {}", path.display(), one_line(&e))))?;
        config.validate()?;
        Ok(config)
    }

    /// The config as TOML.
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string(self)?)
    }
}

/// The command line's layer, over the preset and the TOML file: every value a user may give
/// besides the file (`None`: not given).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Task (default graph).
    pub task: Option<Task>,
    /// Agents (default 4).
    pub agents: Option<usize>,
    /// Hyperparameter defaults (default firmware).
    pub preset: Option<Preset>,
    /// A TOML file overriding any field of the preset.
    pub config_file: Option<PathBuf>,
    /// Seed.
    pub seed: Option<u64>,
    /// Episodes.
    pub episodes: Option<usize>,
    /// Minutes of wall time.
    pub minutes: Option<f64>,
    /// The critic's input.
    pub critic_input: Option<CriticInput>,
    /// The actor's observation.
    pub observation: Option<Observation>,
    /// How the actor reads the history.
    pub actor_layout: Option<policy_format::ActorLayout>,
    /// The training world.
    pub world: Option<TrainWorld>,
    /// Start from this checkpoint's networks.
    pub init_from: Option<PathBuf>,
    /// With `init_from`: take only its actor.
    pub init_actor_only: bool,
    /// Evaluate on this many agents.
    pub eval_agents: Option<usize>,
    /// Episodes of the robot stage.
    pub robot_episodes: Option<usize>,
}

impl Overrides {
    /// The config these layers resolve to: the preset, the file's fields, then these values.
    pub fn resolve(&self) -> anyhow::Result<TrainConfig> {
        let text = match &self.config_file {
            Some(p) => Some(
                std::fs::read_to_string(p)
                    .map_err(|e| BadInput(format!("{}: {e}", p.display())))?,
            ),
            None => None,
        };
        let mut cfg =
            TrainConfig::from_toml_layers(text.as_deref(), self.preset, self.task, self.agents)?;
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        if let Some(c) = self.critic_input {
            cfg.critic_input = c;
        }
        if let Some(o) = self.observation {
            cfg.observation = o;
        }
        if let Some(l) = self.actor_layout {
            cfg.actor_layout = l;
        }
        if let Some(w) = self.world {
            cfg.world = w;
        }
        if let Some(p) = &self.init_from {
            cfg.init_from = Some(p.clone());
        }
        if self.init_actor_only {
            cfg.init_actor_only = true;
        }
        if let Some(n) = self.eval_agents {
            cfg.eval_agents = n;
        }
        self.lengthen(&mut cfg);
        cfg.validate()?;
        Ok(cfg)
    }

    /// Whether any value beyond the run's length (`episodes`, `minutes`, `robot_episodes`) is
    /// given: a resumed run keeps its config otherwise.
    pub fn changes_more_than_length(&self) -> bool {
        self.task.is_some()
            || self.agents.is_some()
            || self.preset.is_some()
            || self.config_file.is_some()
            || self.seed.is_some()
            || self.critic_input.is_some()
            || self.observation.is_some()
            || self.actor_layout.is_some()
            || self.world.is_some()
            || self.init_from.is_some()
            || self.init_actor_only
            || self.eval_agents.is_some()
    }

    /// Applies the length values to `cfg` (a finished paper-world run can get a robot stage,
    /// or a longer one, afterwards).
    pub fn lengthen(&self, cfg: &mut TrainConfig) {
        if let Some(e) = self.episodes {
            cfg.episodes = e;
        }
        if let Some(m) = self.minutes {
            cfg.minutes = m;
        }
        if let Some(n) = self.robot_episodes {
            cfg.robot_finetune_episodes = n;
        }
    }
}
