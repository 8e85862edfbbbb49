//! Build-time work for the Cortex-M0 robot:
//! - generates the built-in policy image on the host, deterministically, with
//!   `policy_format::quant::builtin_image`, as `robot-avr/build.rs` does (graph task, the paper's observation: 10 frames of 23 int8 =
//!   230 inputs, hidden `policy_format::FIRMWARE_ACTOR_HIDDEN` ELU, 2 linear outputs), so both
//!   robot targets carry the same image;
//! - puts `memory.x` where cortex-m-rt's `link.x` finds it;
//! - adds defmt's linker script with the `defmt` feature only.

use policy_format::TaskKind;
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

    let bytes = policy_format::quant::builtin_image(TaskKind::Graph, &HIDDEN, SEED)
        .expect("the built-in image is quantizable");
    std::fs::write(out.join("default.kpol"), bytes).expect("OUT_DIR is writable");
}
