//! Where a run goes by default: a folder name that tells the runs of a sweep apart.

use super::schema::{CriticInput, Observation, Preset, TrainConfig, TrainWorld};
use policy_format::ActorLayout;

impl TrainConfig {
    /// The default run directory name: `runs/<task>-<agents>-<preset>[-<variant>]-seed<seed>`
    /// (variants: the critic, `-nocomm`, `-robot-model`, `-curriculum` for an `init_actor_only` run,
    /// `-eval<N>` for evaluations on N agents, and for an actor other than the preset's own:
    /// `-dense`, or `-streaming<W>` for the streaming actor with code width W).
    pub fn default_run_dir(&self) -> std::path::PathBuf {
        let mut name = format!(
            "{}-{}-{}",
            self.task.name(),
            self.agents,
            match self.preset {
                Preset::Firmware => "firmware",
                Preset::Paper => "paper",
            }
        );
        // The preset's own critic gets no suffix.
        match (self.critic_input, self.preset) {
            (CriticInput::Histories, _) => name.push_str("-nonguided"),
            (CriticInput::StateAndDistances, Preset::Paper) => name.push_str("-distances"),
            (CriticInput::State, Preset::Firmware) => name.push_str("-poses"),
            _ => {}
        }
        if self.observation == Observation::NoCommunication {
            name.push_str("-nocomm");
        }
        if self.world == TrainWorld::RobotModel {
            name.push_str("-robot-model");
        }
        if self.init_actor_only {
            name.push_str("-curriculum");
        }
        // The preset's own layout gets no suffix (the firmware preset's: streaming, its
        // default code width; the paper's: dense).
        let preset_layout = TrainConfig::preset(self.preset, self.task, self.agents);
        match self.actor_layout {
            ActorLayout::Dense if preset_layout.actor_layout != ActorLayout::Dense => {
                name.push_str("-dense")
            }
            ActorLayout::Streaming
                if preset_layout.actor_layout != ActorLayout::Streaming
                    || self.actor_code_width != preset_layout.actor_code_width =>
            {
                name.push_str(&format!("-streaming{}", self.actor_code_width))
            }
            _ => {}
        }
        if self.evaluation_agents() != self.agents {
            name.push_str(&format!("-eval{}", self.evaluation_agents()));
        }
        std::path::Path::new("runs").join(format!("{name}-seed{}", self.seed))
    }
}
