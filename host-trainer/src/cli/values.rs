//! How the library's choices are spelled on the command line: each is parsed by the name its
//! config and JSON files use (kebab case), so a flag and a `config.toml` say the same thing.

use crate::evaluate::{Baseline, RobotEffect};
use crate::export::BiasCorrection;
use crate::train::config::{CriticInput, Observation, Preset, Task, TrainWorld};
use clap::builder::PossibleValue;
use clap::ValueEnum;

/// Implements [`ValueEnum`] for a library enum from `(variant, name, help)` rows.
macro_rules! value_enum {
    ($ty:ty { $($variant:ident => $name:literal $(alias $alias:literal)?: $help:literal,)+ }) => {
        impl ValueEnum for $ty {
            fn value_variants<'a>() -> &'a [Self] {
                &[$(<$ty>::$variant),+]
            }

            fn to_possible_value(&self) -> Option<PossibleValue> {
                Some(match self {
                    $(<$ty>::$variant => PossibleValue::new($name)
                        $(.alias($alias))?
                        .help($help),)+
                })
            }
        }
    };
}

value_enum!(Task {
    Graph => "graph": "Task 1: build a graph",
    Localization => "localization": "Task 2: localize a target",
});

value_enum!(Preset {
    Firmware => "firmware": "a robot-sized actor, settings that learn in minutes on two cores",
    Paper => "paper": "the paper's networks and hyperparameters",
});

value_enum!(CriticInput {
    State => "state": "the guided critic on the global state (poses)",
    StateAndDistances => "state-and-distances": "the guided critic on poses and pairwise distances",
    Histories => "histories": "the non-guided baseline on the agents' histories",
});

value_enum!(Observation {
    Full => "full": "task features, histogram, previous actions",
    NoCommunication => "no-communication": "the localization baseline: own features only",
});

value_enum!(TrainWorld {
    Paper => "paper": "point agents that turn in place and observe the present",
    RobotModel => "robot-model" alias "kilobot": "the paper world with the Kilobot's bodies, pivots, noise and lag",
});

value_enum!(Baseline {
    Random => "random": "uniformly random actions within the bounds",
    NoCommunication => "no-communication": "a localization run trained without communication",
});

value_enum!(RobotEffect {
    Bodies => "bodies": "bodies pass through each other",
    Pivot => "pivot": "turns in place",
    Spread => "spread": "every robot has the nominal speed and turn rate",
    MotionNoise => "motion-noise": "no per-step motion or heading noise",
    DistanceNoise => "distance-noise": "exact distances",
    Lag => "lag": "neighbours observed where they are now",
});

value_enum!(BiasCorrection {
    Search => "search": "each calibration corrected and plain; keep what validates best",
    On => "on": "always correct the biases (the images shipped before the search)",
    Off => "off": "plain quantization only",
});

#[cfg(test)]
mod tests {
    use super::*;

    fn names<T: ValueEnum + serde::Serialize>() -> Vec<(String, String)> {
        T::value_variants()
            .iter()
            .map(|v| {
                let flag = v
                    .to_possible_value()
                    .expect("visible")
                    .get_name()
                    .to_owned();
                let file = serde_json::to_value(v).expect("serializes");
                (flag, file.as_str().expect("a string").to_owned())
            })
            .collect()
    }

    #[test]
    fn flags_spell_every_choice_as_the_config_files_do() {
        for pairs in [
            names::<Task>(),
            names::<Preset>(),
            names::<CriticInput>(),
            names::<Observation>(),
            names::<TrainWorld>(),
            names::<Baseline>(),
        ] {
            for (flag, file) in pairs {
                assert_eq!(flag, file);
            }
        }
        let old = TrainWorld::from_str("kilobot", false).unwrap();
        assert_eq!(old, TrainWorld::RobotModel);
    }
}
