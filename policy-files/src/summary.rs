//! Validating and describing a policy image: what it observes and does, its layers, size,
//! cost and CRC, and whether it fits the Kilobot's policy region and the robot firmware's
//! buffers.

use policy_format::{
    Activation, Capacity, FormatError, PolicyView, TaskKind, CRC_LEN, KILOBOT_POLICY_ADDR,
    KILOBOT_POLICY_CAPACITY, MAX_LAYERS,
};
use serde::Serialize;

/// History bytes of the Kilobot firmware build (`robot-avr/src/lib.rs` `HISTORY_BYTES`:
/// η = 10 frames of up to 26 int8, so both tasks' default policies fit).
pub const KILOBOT_HISTORY_BYTES: usize = 260;
/// Widest layer the Kilobot firmware's activation buffers hold (`robot-avr` `WIDTH`: the
/// firmware preset's widest hidden layer, [`policy_format::FIRMWARE_ACTOR_HIDDEN`]).
pub const KILOBOT_WIDTH: usize = 32;
/// Neighbours the Kilobot firmware's table holds (`robot-avr` `NEIGHBOURS`). Not a property
/// of an image (a denser swarm only ages neighbours out sooner); reported for completeness.
pub const KILOBOT_NEIGHBOURS: usize = 8;
/// What the Kilobot firmware (`robot-avr`) was built to run, replicated here so the host does
/// not depend on the robot crate: an image the robot would refuse with a fault LED is flagged
/// by `inspect` and `export` instead. Keep in step with `robot-avr/src/lib.rs`.
pub const KILOBOT_CAPACITY: Capacity = Capacity {
    layers: MAX_LAYERS,
    input: KILOBOT_HISTORY_BYTES,
    width: KILOBOT_WIDTH,
    // The controller's longest frame: 3 task features, the histogram, 2 action features.
    frame: firmware::histogram::MAX_BINS + 5,
};

/// The observation, in people's units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObservationSummary {
    /// Histogram bins K.
    pub bins: u8,
    /// History length η (frames).
    pub history: u8,
    /// Task features per frame.
    pub task_features: u8,
    /// Action features per frame.
    pub action_features: u8,
    /// Elements per frame.
    pub frame_len: usize,
    /// Network inputs (η × frame).
    pub input_len: usize,
    /// Communication radius d, world units.
    pub comm_radius: f64,
    /// RBF width σ, world units.
    pub sigma: f64,
    /// The IR range d corresponds to, mm.
    pub comm_radius_mm: u16,
}

/// The action bounds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionSummary {
    /// `a_r ∈ [0, r_max]`, world units.
    pub r_max: f64,
    /// `a_φ ∈ [−φ_max, φ_max]`, radians.
    pub phi_max: f64,
}

/// One layer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LayerSummary {
    /// Inputs.
    pub inputs: u16,
    /// Outputs.
    pub outputs: u16,
    /// `elu` or `linear`.
    pub activation: &'static str,
    /// Input, accumulator and output zero points.
    pub zero_points: [i8; 3],
    /// Real input, accumulator and output step sizes (informational).
    pub scales: [f32; 3],
    /// Bytes in the blob.
    pub blob_bytes: usize,
}

/// RAM an image needs in the firmware, by part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RamNeed {
    /// History bytes: η × frame length (dense), or η × code width plus the newest frame
    /// (streaming).
    pub history: usize,
    /// Activation buffers: twice the widest layer.
    pub activations: usize,
    /// The sum.
    pub total: usize,
}

/// Where the image would sit on a Kilobot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionFit {
    /// Start address (hex).
    pub address: String,
    /// Bytes of the region.
    pub capacity: u32,
    /// Whether the image fits.
    pub fits: bool,
}

/// Whether the robot firmware's buffers hold the image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotFit {
    /// History bytes of the robot build.
    pub history_bytes: usize,
    /// Widest layer of the robot build.
    pub width: usize,
    /// Neighbour table entries of the robot build.
    pub neighbours: usize,
    /// Most layers.
    pub layers: usize,
    /// Whether the robot runs it.
    pub fits: bool,
    /// Why not, when it does not.
    pub refused: Option<String>,
}

impl ImageSummary {
    /// Which robot builds run this image when it fits: the robot firmware reads both format
    /// versions; of the kilolib archives, `libkilopolicy.a` reads version 1 (dense) only and
    /// `libkilopolicy-streaming.a` both.
    pub fn robot_builds(&self) -> &'static str {
        match self.format_version {
            1 => "every robot build",
            _ => {
                "the robot firmware and libkilopolicy-streaming.a (libkilopolicy.a reads dense \
                 images only: fault 3, motors off)"
            }
        }
    }
}

/// Everything `inspect` says about a valid image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImageSummary {
    /// Format version.
    pub format_version: u16,
    /// `graph` or `localization`.
    pub task: &'static str,
    /// What the policy observes.
    pub observation: ObservationSummary,
    /// Its action bounds.
    pub action: ActionSummary,
    /// Layers, input first.
    pub layers: Vec<LayerSummary>,
    /// Image bytes.
    pub bytes: usize,
    /// How the actor reads the history: `dense` or `streaming` (a frame encoder shared over
    /// the history; format version 2).
    pub layout: &'static str,
    /// Multiply-accumulates of one control step (a streaming actor encodes only the newest
    /// frame).
    pub macs_per_step: usize,
    /// Multiply-accumulates of a forward pass over a whole history (the trainer's; equal to
    /// `macs_per_step` for a dense actor).
    pub macs_per_history: usize,
    /// RAM the image's network needs on a robot: the history ring (η frames, or η codes),
    /// (η codes and the newest frame) and the two activation buffers (twice the widest layer).
    pub ram_bytes: RamNeed,
    /// The stored CRC-32 (ISO-HDLC), hex.
    pub crc32: String,
    /// The Kilobot policy region.
    pub kilobot_region: RegionFit,
    /// The Kilobot firmware's buffers.
    pub robot_firmware: RobotFit,
}

/// Lower-case task name.
pub fn task_name(task: TaskKind) -> &'static str {
    match task {
        TaskKind::Graph => "graph",
        TaskKind::Localization => "localization",
    }
}

/// Whether every layer's scales are positive finite numbers. The robot never reads them, so
/// its check leaves them alone; every host figure derived from them would be NaN or infinite,
/// so [`summarize`] refuses an image where they are not.
pub fn scales_make_sense<S: policy_format::ImageStore>(view: &PolicyView<S>) -> bool {
    view.layers().all(|l| {
        view.scales(l.index).is_some_and(|s| {
            [s.in_scale, s.acc_scale, s.out_scale]
                .iter()
                .all(|v| v.is_finite() && *v > 0.0)
        })
    })
}

/// Validates `bytes` and describes them.
pub fn summarize(bytes: &[u8]) -> Result<ImageSummary, FormatError> {
    let view = PolicyView::parse(bytes)?;
    if !scales_make_sense(&view) {
        return Err(FormatError::MalformedMeta);
    }
    let meta = view.meta();
    let obs = meta.obs;
    let layers = view
        .layers()
        .map(|l| {
            let s = view.scales(l.index);
            LayerSummary {
                inputs: l.desc.inputs,
                outputs: l.desc.outputs,
                activation: match l.desc.activation {
                    Activation::Elu => "elu",
                    Activation::Linear => "linear",
                },
                zero_points: [l.desc.in_zp, l.desc.acc_zp, l.desc.out_zp],
                scales: s.map_or([0.0; 3], |s| [s.in_scale, s.acc_scale, s.out_scale]),
                blob_bytes: l.desc.blob_len(),
            }
        })
        .collect();
    let n = bytes.len();
    let crc = u32::from_le_bytes(bytes[n - CRC_LEN..].try_into().expect("4 bytes"));
    let refused = view.check_capacity(&KILOBOT_CAPACITY).err();
    let widest = meta
        .layers
        .iter()
        .map(|l| l.outputs as usize)
        .max()
        .unwrap_or(0);
    let ram = RamNeed {
        history: meta.history_bytes(),
        activations: 2 * widest,
        total: meta.history_bytes() + 2 * widest,
    };
    Ok(ImageSummary {
        format_version: u16::from_le_bytes([bytes[4], bytes[5]]),
        task: task_name(meta.task),
        observation: ObservationSummary {
            bins: obs.bins,
            history: obs.history,
            task_features: obs.task_features,
            action_features: obs.action_features,
            frame_len: obs.frame_len(),
            input_len: obs.input_len(),
            comm_radius: obs.comm_radius_q8 as f64 / 256.0,
            sigma: obs.sigma_q8 as f64 / 256.0,
            comm_radius_mm: obs.comm_radius_mm,
        },
        action: ActionSummary {
            r_max: meta.action.r_max() as f64,
            phi_max: meta.action.phi_max() as f64,
        },
        layers,
        bytes: n,
        layout: meta.layout.name(),
        macs_per_step: view.macs(),
        macs_per_history: meta.macs_per_history(),
        ram_bytes: ram,
        crc32: format!("{crc:#010x}"),
        kilobot_region: RegionFit {
            address: format!("{KILOBOT_POLICY_ADDR:#06x}"),
            capacity: KILOBOT_POLICY_CAPACITY,
            fits: n <= KILOBOT_POLICY_CAPACITY as usize,
        },
        robot_firmware: RobotFit {
            history_bytes: KILOBOT_HISTORY_BYTES,
            width: KILOBOT_WIDTH,
            neighbours: KILOBOT_NEIGHBOURS,
            layers: KILOBOT_CAPACITY.layers,
            fits: refused.is_none(),
            refused: refused.map(|e| e.to_string()),
        },
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_image_whose_layer_scale_is_not_a_positive_number_is_refused() {
        use policy_format::{crc32_of_store, quant::builtin_image, TaskKind, CRC_LEN};
        let good = builtin_image(TaskKind::Graph, &[32, 16], 3).unwrap();
        assert!(super::summarize(&good).is_ok());
        let view = policy_format::PolicyView::parse(&good[..]).unwrap();
        let in_scale = view.scales(0).unwrap().in_scale.to_le_bytes();
        let at = good.windows(4).position(|w| w == in_scale).unwrap();
        for bad in [f32::NAN, f32::INFINITY, 0.0, -1.0] {
            let mut image = good.clone();
            image[at..at + 4].copy_from_slice(&bad.to_le_bytes());
            let body = image.len() - CRC_LEN;
            let crc = crc32_of_store(&image.as_slice(), 0, body).to_le_bytes();
            image[body..].copy_from_slice(&crc);
            // The robot's check passes it (it never reads scales); the host refuses it.
            assert!(policy_format::PolicyView::parse(&image[..]).is_ok());
            assert_eq!(
                super::summarize(&image).unwrap_err(),
                policy_format::FormatError::MalformedMeta,
                "{bad}"
            );
        }
    }

    use super::*;
    use policy_format::quant::{builtin_image, builtin_streaming_image};

    /// The summary tells the two layouts apart: a step's MACs, the history pass's, the RAM.
    #[test]
    fn summaries_give_each_layouts_cost() {
        let hidden = policy_format::FIRMWARE_ACTOR_HIDDEN;
        let dense = summarize(&builtin_image(TaskKind::Graph, &hidden, 1).unwrap()).unwrap();
        assert_eq!((dense.layout, dense.format_version), ("dense", 1));
        assert_eq!((dense.macs_per_step, dense.macs_per_history), (7904, 7904));
        assert_eq!(
            (dense.ram_bytes.history, dense.ram_bytes.activations),
            (230, 64)
        );
        let image = builtin_streaming_image(TaskKind::Graph, 8, &hidden, 1).unwrap();
        let streaming = summarize(&image).unwrap();
        assert_eq!(
            (streaming.layout, streaming.format_version),
            ("streaming", 2)
        );
        assert_eq!(streaming.macs_per_step, 23 * 8 + 80 * 32 + 32 * 16 + 16 * 2);
        assert_eq!(
            streaming.macs_per_history,
            230 * 8 + 80 * 32 + 32 * 16 + 16 * 2
        );
        // 10 codes of 8 and the newest frame of 23.
        assert_eq!(streaming.ram_bytes.history, 103);
        assert_eq!(streaming.ram_bytes.total, 103 + 64);
        assert_eq!(streaming.bytes, 4681);
        assert!(streaming.robot_firmware.fits);
        assert!(streaming
            .robot_builds()
            .contains("libkilopolicy-streaming.a"));
        assert_eq!(dense.robot_builds(), "every robot build");
        let header = crate::header::c_header(&image, &streaming);
        assert!(header.contains("Streaming actor"), "{header}");
        let dense_header = crate::header::c_header(&image, &dense);
        assert!(!dense_header.contains("Streaming"));
    }
}
