//! Generates the built-in policy images on the host, deterministically, so the firmware and
//! the bench always carry an image of the default firmware size (graph task, the paper's
//! observation: 10 frames of 23 int8 = 230 inputs, hidden `policy_format::FIRMWARE_ACTOR_HIDDEN` ELU, 2 linear outputs).

use policy_format::quant::{dequantize_input, quantize, random_mlp, Calibration};
use policy_format::{ActionSpec, ObservationSpec, TaskKind};
use std::path::PathBuf;

/// Hidden layers of the default firmware-size actor.
const HIDDEN: [usize; 2] = policy_format::FIRMWARE_ACTOR_HIDDEN;
const SEED: u64 = 0x4B50_4F4C_0001;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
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
