//! A training run's configuration: the schema with every hyperparameter documented
//! ([`schema`]), the preset values ([`presets`]), TOML and command-line layering ([`layers`]),
//! validation ([`validate`]), what the config implies for the world ([`world`]), the robot
//! stage's distribution of worlds ([`mix`]) and the default run folder ([`run_dir`]). The resolved config is saved as `config.toml` in the run directory.

pub mod layers;
pub mod mix;
pub mod presets;
pub mod run_dir;
pub mod schema;
pub mod validate;
pub mod world;

pub use layers::Overrides;
pub use presets::{ACTOR_OUTPUT_INIT, CRITIC_OUTPUT_INIT, ROBOT_STAGE_CANDIDATES};
pub use schema::{CriticInput, Observation, Preset, Task, TrainConfig, TrainWorld};

/// An error message on one line.
pub fn one_line(e: &dyn std::fmt::Display) -> String {
    e.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BadInput;

    #[test]
    fn presets_round_trip_through_toml() {
        for preset in [Preset::Firmware, Preset::Paper] {
            let c = TrainConfig::preset(preset, Task::Localization, 16);
            let back: TrainConfig = toml::from_str(&c.to_toml().unwrap()).unwrap();
            assert_eq!(back, c);
        }
        let fw = TrainConfig::preset(Preset::Firmware, Task::Graph, 4);
        assert_eq!(
            fw.actor_hidden,
            policy_format::FIRMWARE_ACTOR_HIDDEN.to_vec()
        );
        let paper = TrainConfig::preset(Preset::Paper, Task::Graph, 4);
        assert_eq!(paper.actor_hidden, [1024, 512, 256, 128]);
        assert_eq!(paper.critic_hidden, [512, 256, 128]);
        assert_eq!((paper.batch, paper.lr_actor, paper.tau), (32, 1e-4, 1e-4));
        assert_eq!(paper.replay_capacity, 500_000);
    }

    #[test]
    fn a_file_overrides_fields_and_flags_pick_the_preset() {
        let text = "preset = \"paper\"\nbatch = 7\nagents = 6\n";
        let c = TrainConfig::from_toml_layers(Some(text), None, None, None).unwrap();
        assert_eq!(
            (c.preset, c.batch, c.agents, c.tau),
            (Preset::Paper, 7, 6, 1e-4)
        );
        let c = TrainConfig::from_toml_layers(Some(text), Some(Preset::Firmware), None, Some(3))
            .unwrap();
        assert_eq!((c.preset, c.batch, c.agents), (Preset::Firmware, 7, 3));
    }

    #[test]
    fn bad_files_are_input_errors() {
        for text in ["batch = \"x\"", "no_such_field = 1", "[[", "agents = 0"] {
            let e = TrainConfig::from_toml_layers(Some(text), None, None, None).unwrap_err();
            assert!(e.downcast_ref::<BadInput>().is_some(), "{text}: {e}");
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }

    #[test]
    fn configs_that_say_world_kilobot_load_as_the_robot_model() {
        let old = TrainConfig::preset(Preset::Firmware, Task::Graph, 4)
            .to_toml()
            .unwrap()
            .replace("world = \"paper\"", "world = \"kilobot\"");
        assert!(old.contains("world = \"kilobot\""), "{old}");
        let cfg: TrainConfig = toml::from_str(&old).unwrap();
        assert_eq!(cfg.world, TrainWorld::RobotModel);
        let written = cfg.to_toml().unwrap();
        assert!(written.contains("world = \"robot-model\""), "{written}");
        assert!(cfg
            .default_run_dir()
            .ends_with("graph-4-firmware-robot-model-seed0"));
    }
}
