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
pub use schema::{BestBy, CriticInput, Observation, Preset, Task, TrainConfig, TrainWorld};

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
    fn best_by_defaults_to_the_headline_and_stays_out_of_old_configs() {
        let c = TrainConfig::preset(Preset::Firmware, Task::Localization, 8);
        assert_eq!(c.best_by, BestBy::Headline);
        assert!(!c.to_toml().unwrap().contains("best_by"));
        let r = TrainConfig::from_toml_layers(Some("best_by = \"return\"\n"), None, None, None)
            .unwrap();
        assert_eq!(r.best_by, BestBy::Return);
        assert!(r.to_toml().unwrap().contains("best_by = \"return\""));
        let e = TrainConfig::from_toml_layers(Some("best_by = \"edges\"\n"), None, None, None)
            .unwrap_err();
        assert!(format!("{e:#}").contains("best_by"), "{e:#}");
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

    /// The tiny config (replay_capacity 200, envs 2, batch 8) with the fields of `lines`.
    fn tiny_with(lines: &str) -> String {
        let mut table = toml::Table::try_from(TrainConfig::tiny(Task::Graph, 3)).unwrap();
        let over: toml::Table = toml::from_str(lines).unwrap();
        table.extend(over);
        toml::to_string(&table).unwrap()
    }

    /// Every field with a range: a value just outside it is refused with the field, the value
    /// and the range in one line; the edge inside it is taken.
    #[test]
    fn every_field_outside_its_range_is_refused_with_field_value_and_range() {
        let refused = [
            ("gamma = 1.5", "gamma", "[0, 1)"),
            ("gamma = 1.0", "gamma", "[0, 1)"),
            ("gamma = -0.1", "gamma", "[0, 1)"),
            ("gamma = nan", "gamma", "[0, 1)"),
            ("lr_actor = -0.001", "lr_actor", "(0, 1]"),
            ("lr_actor = 0.0", "lr_actor", "(0, 1]"),
            ("lr_critic = inf", "lr_critic", "(0, 1]"),
            ("tau = 0.0", "tau", "(0, 1]"),
            ("tau = 2.0", "tau", "(0, 1]"),
            ("noise_std = -0.1", "noise_std", ">= 0"),
            ("noise_std_final = -1.0", "noise_std_final", ">= 0"),
            ("target_noise = -0.2", "target_noise", ">= 0"),
            ("reward_scale = 0.0", "reward_scale", "other than 0"),
            ("reward_scale = inf", "reward_scale", "other than 0"),
            ("batch = 100000", "batch", "65536"),
            ("batch = 300", "batch", "replay_capacity = 200"),
            ("replay_capacity = 3", "replay_capacity", "2 × envs = 4"),
            (
                "replay_capacity = 10\nbatch = 32",
                "batch",
                "replay_capacity = 10",
            ),
            ("replay_capacity = 100000000", "replay_capacity", "5000000"),
            ("updates_per_step = 0", "updates_per_step", "1..="),
            ("horizon = 1", "horizon", "2..="),
            ("horizon = 0", "horizon", "2..="),
            ("episodes = 0", "episodes (--episodes)", "at least 1"),
            ("agents = 0", "agents (--agents)", "1..=128"),
            ("agents = 100000", "agents (--agents)", "1..=128"),
            (
                "eval_agents = 2000",
                "eval_agents (--eval-agents)",
                "1..=128",
            ),
            ("actor_hidden = [100000]", "actor_hidden", "1..=4096"),
            ("critic_hidden = [64, 0]", "critic_hidden", "1..=4096"),
            (
                "actor_hidden = [8, 8, 8, 8, 8, 8, 8, 8, 8]",
                "actor_hidden",
                "8 layers",
            ),
            ("envs = 0", "envs", "1..="),
            ("envs = 5000", "envs", "1..=1024"),
            ("eval_every = 0", "eval_every", "at least 1"),
            ("checkpoint_every = 0", "checkpoint_every", "at least 1"),
            ("eval_episodes = 0", "eval_episodes", "1..="),
            ("actor_every = 0", "actor_every", "at least 1"),
            ("threads = 3", "threads", "1..=2"),
            ("minutes = -1.0", "minutes (--minutes)", ">= 0"),
        ];
        for (line, field, range) in refused {
            let e = TrainConfig::from_toml_layers(Some(&tiny_with(line)), None, None, None)
                .unwrap_err();
            assert!(e.downcast_ref::<BadInput>().is_some(), "{line}: {e}");
            let msg = e.to_string();
            assert!(
                msg.starts_with(&format!("config: {field} = ")),
                "{line}: {msg}"
            );
            assert!(msg.contains(range), "{line}: {msg}");
            assert!(!msg.contains('\n'), "{msg}");
        }
        let taken = [
            "gamma = 0.0",
            "gamma = 0.999",
            "tau = 1.0",
            "lr_actor = 1.0",
            "noise_std = 0.0",
            "reward_scale = -2.0",
            "batch = 200",
            "horizon = 2",
            "agents = 128",
            "actor_hidden = [4096]",
            "actor_hidden = []",
        ];
        for line in taken {
            TrainConfig::from_toml_layers(Some(&tiny_with(line)), None, None, None)
                .unwrap_or_else(|e| panic!("{line}: {e}"));
        }
    }

    /// `--actor-layout` picks the actor over the preset's; the run folder names a layout other
    /// than the preset's own.
    #[test]
    fn the_actor_layout_flag_overrides_the_preset() {
        let dense = Overrides::default().resolve().unwrap();
        assert_eq!(dense.actor_layout, policy_format::ActorLayout::Dense);
        assert!(dense.default_run_dir().ends_with("graph-4-firmware-seed0"));
        let streaming = Overrides {
            actor_layout: Some(policy_format::ActorLayout::Streaming),
            ..Overrides::default()
        };
        assert!(streaming.changes_more_than_length());
        let cfg = streaming.resolve().unwrap();
        assert_eq!(cfg.actor_layout, policy_format::ActorLayout::Streaming);
        assert_eq!(
            cfg.actor_code_width,
            policy_format::FIRMWARE_STREAMING_CODE_WIDTH
        );
        assert!(cfg
            .default_run_dir()
            .ends_with("graph-4-firmware-streaming7-seed0"));
        let paper = Overrides {
            preset: Some(Preset::Paper),
            actor_layout: Some(policy_format::ActorLayout::Dense),
            ..Overrides::default()
        };
        assert!(paper
            .resolve()
            .unwrap()
            .default_run_dir()
            .ends_with("graph-4-paper-seed0"));
    }

    /// The flags are held to the same ranges as the file's fields, after the file.
    #[test]
    fn flags_are_held_to_the_fields_ranges() {
        for (o, needle) in [
            (
                Overrides {
                    episodes: Some(0),
                    ..Overrides::default()
                },
                "episodes (--episodes) = 0",
            ),
            (
                Overrides {
                    agents: Some(100_000),
                    ..Overrides::default()
                },
                "agents (--agents) = 100000",
            ),
            (
                Overrides {
                    eval_agents: Some(2000),
                    ..Overrides::default()
                },
                "eval_agents (--eval-agents) = 2000",
            ),
            (
                Overrides {
                    minutes: Some(f64::NAN),
                    ..Overrides::default()
                },
                "minutes (--minutes) = NaN",
            ),
        ] {
            let e = o.resolve().unwrap_err();
            assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
            assert!(e.to_string().contains(needle), "{e}");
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

    #[test]
    fn critic_motors_widens_the_critic_state_and_stays_out_of_old_configs() {
        use sim_harness::paper::CriticState;
        let plain = TrainConfig::preset(Preset::Firmware, Task::Graph, 4);
        assert!(!plain.to_toml().unwrap().contains("critic_motors"));
        let motors = TrainConfig {
            critic_motors: true,
            ..plain.clone()
        };
        motors.validate().unwrap();
        let (a, b) = (plain.world_spec(4), motors.world_spec(4));
        assert_eq!(b.critic_state, CriticState::PosesDistancesAndMotors);
        assert_eq!(b.state_dim(), a.state_dim() + 3 * 4);
        let poses = TrainConfig {
            critic_input: CriticInput::State,
            ..motors
        };
        let e = poses.validate().unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
        assert!(
            e.to_string().contains("critic_motors needs critic_input"),
            "{e}"
        );
    }
}
