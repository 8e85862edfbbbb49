//! Cross-crate integration tests (in `tests/tests/`) and the fixtures they share.
//!
//! This crate owns the checks that span crates: that committed golden images still decode
//! (format stability), that the host and robot code paths agree, and end-to-end round trips.
//! It must not hold product code.

use policy_format::quant::{dequantize_input, quantize, random_mlp, Calibration};
use policy_format::{ActionSpec, ObservationSpec, PolicyImage, TaskKind};

/// Folder of committed fixtures (golden images).
pub fn fixtures_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("golden")
}

/// The deterministic image the golden file `golden/graph-v1.kpol` was made from: the paper's
/// graph observation, hidden [8, 4], seed 2026.
pub fn golden_graph_image() -> PolicyImage {
    let task = TaskKind::Graph;
    let obs = ObservationSpec::paper(task);
    let mlp = random_mlp(&obs, &[8, 4], 2026);
    let frames: Vec<Vec<f32>> = (0..8)
        .map(|k| {
            let q: Vec<i8> = (0..obs.input_len())
                .map(|j| ((j * 7 + k * 13) % 128) as i8)
                .collect();
            dequantize_input(&obs, &ActionSpec::PAPER, &q)
        })
        .collect();
    let calib = Calibration::record(&mlp, frames.iter().map(|v| v.as_slice()));
    quantize(&mlp, task, obs, ActionSpec::PAPER, &calib).expect("golden image quantizes")
}
