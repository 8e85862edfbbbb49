//! Any text as a `train --config` file, through the same layering and validation as the
//! command (`TrainConfig::from_toml_layers`): never panics, every refusal is bad input
//! (exit 2), and an accepted config writes to TOML (its `config.toml`) that resolves to the
//! same config.
#![no_main]

use host_trainer::train::TrainConfig;
use host_trainer::BadInput;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match TrainConfig::from_toml_layers(Some(text), None, None, None) {
        Ok(config) => {
            let written = config.to_toml().expect("an accepted config writes");
            let again = TrainConfig::from_toml_layers(Some(&written), None, None, None)
                .expect("a written config.toml resolves");
            // As text: a config may hold floats that do not compare equal to themselves.
            assert_eq!(again.to_toml().unwrap(), written);
        }
        Err(e) => assert!(
            e.downcast_ref::<BadInput>().is_some(),
            "not bad input: {e:#}"
        ),
    }
});
