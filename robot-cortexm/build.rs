//! Build-time work for the Cortex-M0 robot:
//! - generates the built-in policy image on the host, deterministically, exactly as
//!   `robot-avr/build.rs` does (graph task, the paper's observation: 10 frames of 23 int8 =
//!   230 inputs, hidden `policy_format::FIRMWARE_ACTOR_HIDDEN` ELU, 2 linear outputs), so both
//!   robot targets carry the same image;
//! - puts `memory.x` where cortex-m-rt's `link.x` finds it;
//! - adds defmt's linker script with the `defmt` feature only.

use policy_format::quant::{dequantize_input, quantize, random_mlp, Calibration};
use policy_format::{ActionSpec, ObservationSpec, TaskKind};
use std::path::PathBuf;

/// Hidden layers of the default firmware-size actor.
const HIDDEN: [usize; 2] = policy_format::FIRMWARE_ACTOR_HIDDEN;
const SEED: u64 = 0x4B50_4F4C_0001;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=memory.x");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));

    std::fs::copy("memory.x", out.join("memory.x")).expect("memory.x next to Cargo.toml");
    println!("cargo:rustc-link-search={}", out.display());
    if std::env::var_os("CARGO_FEATURE_DEFMT").is_some() {
        println!("cargo:rustc-link-arg=-Tdefmt.x");
    }

    let task = TaskKind::Graph;
    let obs = ObservationSpec::paper(task);
    let action = ActionSpec::PAPER;
    let mlp = random_mlp(&obs, &HIDDEN, SEED);

    // Calibrate on frame-encoded inputs spread over the int8 range the robot produces.
    let mut state = SEED;
    let inputs: Vec<Vec<f32>> = (0..64)
        .map(|_| {
            let q: Vec<i8> = (0..obs.input_len())
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state % 128) as i8
                })
                .collect();
            dequantize_input(&obs, &action, &q)
        })
        .collect();
    let calibration = Calibration::record(&mlp, inputs.iter().map(|v| v.as_slice()));
    let image = quantize(&mlp, task, obs, action, &calibration).expect("quantizable");
    let bytes = image.to_bytes().expect("writable image");
    std::fs::write(out.join("default.kpol"), bytes).expect("OUT_DIR is writable");
}
