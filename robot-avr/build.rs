//! Generates the built-in policy images on the host, deterministically, so the firmware and
//! the bench always carry an image of the default firmware size (graph task, the paper's
//! observation: 10 frames of 23 int8 = 230 inputs, hidden `policy_format::FIRMWARE_ACTOR_HIDDEN` ELU, 2 linear outputs).

use policy_format::TaskKind;
use std::path::PathBuf;

/// Hidden layers of the default firmware-size actor.
const HIDDEN: [usize; 2] = policy_format::FIRMWARE_ACTOR_HIDDEN;
const SEED: u64 = 0x4B50_4F4C_0001;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let bytes = policy_format::quant::builtin_image(TaskKind::Graph, &HIDDEN, SEED)
        .expect("the built-in image is quantizable");
    std::fs::write(out.join("default.kpol"), bytes).expect("OUT_DIR is writable");
    let streaming = policy_format::quant::builtin_streaming_image(
        TaskKind::Graph,
        policy_format::FIRMWARE_STREAMING_CODE_WIDTH,
        &HIDDEN,
        SEED,
    )
    .expect("the built-in streaming image is quantizable");
    std::fs::write(out.join("streaming.kpol"), streaming).expect("OUT_DIR is writable");
}
