//! Built-in policy images for tests, demos and smoke runs: a seeded random network for a task,
//! quantized exactly as the trainer's exporter does (`policy_format::quant`).
//!
//! These are not trained policies; they exercise the firmware-in-the-loop path end to end.

use policy_format::quant::{dequantize_input, quantize, random_mlp, Calibration, FloatMlp};
use policy_format::{ActionSpec, FormatError, ObservationSpec, TaskKind};

/// Hidden sizes of the built-in image: the default robot actor.
pub const BUILTIN_HIDDEN: [usize; 2] = policy_format::FIRMWARE_ACTOR_HIDDEN;

/// Frame-encoded inputs a robot could plausibly see, for calibrating a random network.
fn calibration_inputs(obs: &ObservationSpec, seed: u64) -> Vec<Vec<f32>> {
    let mut state = seed ^ 0xD1B5_4A32_D192_ED03;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let action = ActionSpec::PAPER;
    (0..64)
        .map(|_| {
            let q: Vec<i8> = (0..obs.input_len())
                .map(|j| {
                    let within = j % obs.frame_len();
                    let r = next();
                    if within >= obs.action_offset() {
                        (r % 255) as i8
                    } else {
                        (r % 128) as i8
                    }
                })
                .collect();
            dequantize_input(obs, &action, &q)
        })
        .collect()
}

/// Quantizes `mlp` for the paper's observation of `task` and returns the image bytes.
pub fn image_from_mlp(mlp: &FloatMlp, task: TaskKind, seed: u64) -> Result<Vec<u8>, FormatError> {
    let obs = ObservationSpec::paper(task);
    let inputs = calibration_inputs(&obs, seed);
    let calibration = Calibration::record(mlp, inputs.iter().map(|v| v.as_slice()));
    quantize(mlp, task, obs, ActionSpec::PAPER, &calibration)?.to_bytes()
}

/// A seeded random policy image for `task` with `hidden` layer sizes (the paper's
/// observation: K = 21, η = 10, d = 4, 70 mm).
pub fn random_policy_image(
    task: TaskKind,
    hidden: &[usize],
    seed: u64,
) -> Result<Vec<u8>, FormatError> {
    let obs = ObservationSpec::paper(task);
    image_from_mlp(&random_mlp(&obs, hidden, seed), task, seed)
}
