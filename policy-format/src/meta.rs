//! The metadata of an image: what the policy observes, how its actions are bounded, and the
//! shape and quantization of every layer. Small enough to decode into RAM on the robot.
//!
//! # The frame (the network's input, one per history slot)
//! Every frame element is an int8 with a fixed meaning, so the robot never needs floats:
//! `[task features..., histogram (K bins)..., a_r, a_phi]`, where
//! - histogram bins are Q7: `127` is a bin holding all the mass (1.0);
//! - localization task features are `l` (0 or 127), `d_T` (distance to the target in world
//!   units times `127 / comm_radius`, or `-round(127 / comm_radius)` for "not in range", which
//!   decodes to -1.0 as in the paper), `b` (0 or 127);
//! - `a_r` is `127 * a_r / r_max` (0..=127) and `a_phi` is `127 * a_phi / phi_max` (-127..=127).
//!
//! [`ObservationSpec::feature_scale`] gives the real value of one step of each element; the
//! trainer feeds the network exactly `q * scale`, so the robot's integers are what it learned on.

use serde::{Deserialize, Serialize};

/// Most layers an image may have.
pub const MAX_LAYERS: usize = 6;
/// Most bytes the postcard-encoded [`ImageMeta`] may take (it is decoded through a stack
/// buffer; the largest possible encoding, six layers with 3-byte varints, is 81 bytes).
pub const MAX_META_LEN: usize = 96;
/// Bytes of one layer's [`LayerScales`] (three f32, which postcard writes as fixed 4 bytes).
pub const SCALES_LEN: usize = 12;

/// Which of the paper's tasks the policy was trained for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TaskKind {
    /// Task 1: build a graph (keep neighbours at 1.5..3 units).
    Graph,
    /// Task 2: localize a target.
    Localization,
}

impl TaskKind {
    /// Task features at the start of each frame (`[l, d_T, b]` for localization).
    pub const fn task_features(self) -> u8 {
        match self {
            TaskKind::Graph => 0,
            TaskKind::Localization => 3,
        }
    }
}

/// What the policy observes and how the robot builds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObservationSpec {
    /// Histogram bins K (the paper: 21).
    pub bins: u8,
    /// History length η in frames (the paper: 10).
    pub history: u8,
    /// Task features at the start of each frame (0 for graph, 3 for localization).
    pub task_features: u8,
    /// Action features at the end of each frame (always 2: a_r, a_phi).
    pub action_features: u8,
    /// Communication radius d in world units, Q8.8 (the paper: 4.0 = 1024).
    pub comm_radius_q8: u16,
    /// RBF width σ in world units, Q8.8 (the paper: 0.25 = 64).
    pub sigma_q8: u16,
    /// The physical IR range that `comm_radius_q8` corresponds to, in mm (default 70).
    pub comm_radius_mm: u16,
}

impl ObservationSpec {
    /// The paper's observation for a task: K = 21, η = 10, d = 4, σ = 0.25, 70 mm IR range.
    pub const fn paper(task: TaskKind) -> Self {
        ObservationSpec {
            bins: 21,
            history: 10,
            task_features: task.task_features(),
            action_features: 2,
            comm_radius_q8: 4 * 256,
            sigma_q8: 64,
            comm_radius_mm: 70,
        }
    }

    /// Elements per frame.
    pub const fn frame_len(&self) -> usize {
        self.task_features as usize + self.bins as usize + self.action_features as usize
    }

    /// Elements of the network input (η frames).
    pub const fn input_len(&self) -> usize {
        self.frame_len() * self.history as usize
    }

    /// Index of the first histogram bin within a frame.
    pub const fn histogram_offset(&self) -> usize {
        self.task_features as usize
    }

    /// Index of `a_r` within a frame (`a_phi` follows).
    pub const fn action_offset(&self) -> usize {
        self.task_features as usize + self.bins as usize
    }

    /// The int8 that encodes "target not in range" (-1.0 world units).
    pub const fn target_absent_q(&self) -> i8 {
        // -round(127 / d) with d = comm_radius_q8 / 256, in integers.
        let d = self.comm_radius_q8 as i32;
        if d == 0 {
            return -127;
        }
        let q = (127 * 256 * 2 + d) / (2 * d);
        -(if q > 127 { 127 } else { q }) as i8
    }

    /// Real value of one step of frame element `index` (host side: training and quantization).
    #[cfg(feature = "std")]
    pub fn feature_scale(&self, index: usize, action: &ActionSpec) -> f32 {
        let one = 1.0 / 127.0;
        let within = index % self.frame_len();
        let act = self.action_offset();
        if within < self.task_features as usize {
            if within == 1 {
                self.comm_radius_q8 as f32 / 256.0 / 127.0
            } else {
                one
            }
        } else if within < act {
            one
        } else if within == act {
            action.r_max() / 127.0
        } else {
            action.phi_max() / 127.0
        }
    }
}

/// Bounds of the action `[a_r, a_phi]`: `0 <= a_r <= r_max`, `|a_phi| <= phi_max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActionSpec {
    /// Largest forward step in world units, Q8.8 (the paper: 1.0 = 256).
    pub r_max_q8: u16,
    /// Largest turn in milliradians (the paper: π = 3142).
    pub phi_max_mrad: u16,
}

impl ActionSpec {
    /// The paper's bounds: a_r in [0, 1], a_phi in [-π, π].
    pub const PAPER: ActionSpec = ActionSpec {
        r_max_q8: 256,
        phi_max_mrad: 3142,
    };

    /// `r_max` in world units (host side; the robot never calls it).
    pub fn r_max(&self) -> f32 {
        self.r_max_q8 as f32 / 256.0
    }

    /// `phi_max` in radians, π exactly for the paper's 3142 mrad (host side).
    pub fn phi_max(&self) -> f32 {
        if self.phi_max_mrad == 3142 {
            core::f32::consts::PI
        } else {
            self.phi_max_mrad as f32 / 1000.0
        }
    }
}

/// Activation applied after a layer's requantization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    /// None: the requantized value is the output.
    Linear,
    /// ELU, by the layer's 256-entry lookup table.
    Elu,
}

/// One dense layer: `y = act(requant(W x + b))`.
///
/// The stored int32 bias already contains `-in_zp * sum_j W[o][j]`, so the inner product runs
/// on raw int8 inputs. Requantization is `clamp(acc_zp + round(acc * m * 2^(shift - 31)))` per
/// output channel `o`, with `m` the channel's multiplier (Q31, in `[2^30, 2^31)`) and `shift`
/// its exponent. ELU layers then map that int8 through their table to `out_zp`; linear layers
/// have `acc_zp == out_zp`. Only integers: this is what the robot keeps in RAM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LayerDesc {
    /// Input elements.
    pub inputs: u16,
    /// Output channels.
    pub outputs: u16,
    /// Activation after requantization.
    pub activation: Activation,
    /// Zero point of the input.
    pub in_zp: i8,
    /// Zero point of the requantized accumulator (pre-activation).
    pub acc_zp: i8,
    /// Zero point of the output (post-activation).
    pub out_zp: i8,
}

/// The real scales of one layer's quantization: informational for people and the host's
/// float reference; the robot never reads them. They follow the metadata in the image,
/// [`SCALES_LEN`] bytes per layer. For the last layer the output is the frame-encoded action
/// (see [`ActionSpec`]) and `acc_scale`/`out_scale` are 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LayerScales {
    /// Real value of one input step.
    pub in_scale: f32,
    /// Real value of one step of the requantized accumulator (pre-activation).
    pub acc_scale: f32,
    /// Real value of one output step (post-activation).
    pub out_scale: f32,
}

impl LayerDesc {
    /// Bytes this layer occupies in the blob.
    pub const fn blob_len(&self) -> usize {
        let o = self.outputs as usize;
        let lut = match self.activation {
            Activation::Linear => 0,
            Activation::Elu => crate::LUT_LEN,
        };
        o * self.inputs as usize + o * 4 + o * 4 + o + lut
    }
}

/// How the actor's layers read the history.
///
/// `Dense`: layer 0 reads the whole history (η frames) at once. `Streaming`: layer 0 is a
/// frame encoder (`frame_len` inputs, `C` code values) applied with the same weights to
/// every frame, and layer 1 reads the η codes, oldest first (`η * C` inputs); the robot
/// encodes only the newest frame per step and keeps the codes of the older ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActorLayout {
    /// Every layer dense over its whole input (all format versions).
    #[default]
    Dense,
    /// A frame encoder shared over the history, then dense layers (format version 2).
    Streaming,
}

impl ActorLayout {
    /// The oldest format version that can describe this layout.
    pub const fn min_version(self) -> u16 {
        match self {
            ActorLayout::Dense => 1,
            ActorLayout::Streaming => 2,
        }
    }

    /// The layout's name in configs and reports (`dense`, `streaming`).
    pub const fn name(self) -> &'static str {
        match self {
            ActorLayout::Dense => "dense",
            ActorLayout::Streaming => "streaming",
        }
    }
}

/// Everything in an image except the blob.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageMeta {
    /// The task the policy was trained for.
    pub task: TaskKind,
    /// What the policy observes.
    pub obs: ObservationSpec,
    /// Bounds of its actions.
    pub action: ActionSpec,
    /// Layers, input first.
    pub layers: heapless::Vec<LayerDesc, MAX_LAYERS>,
    /// How layer 0 reads the history. Not part of the postcard struct: version 1 images are
    /// dense, version 2 writes it as one variant byte right after the struct.
    #[serde(skip)]
    pub layout: ActorLayout,
}

impl ImageMeta {
    /// Multiply-accumulates of one control step: every layer once, the frame encoder of a
    /// streaming actor on the newest frame only (the codes of the older frames are kept).
    pub fn macs_per_step(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.inputs as usize * l.outputs as usize)
            .sum()
    }

    /// Multiply-accumulates of a forward pass over a whole history (what the trainer and a
    /// reader without the codes compute: the encoder on all η frames).
    pub fn macs_per_history(&self) -> usize {
        let encoder_repeats = match (self.layout, self.layers.first()) {
            (ActorLayout::Streaming, Some(l)) => {
                (self.obs.history as usize).saturating_sub(1)
                    * l.inputs as usize
                    * l.outputs as usize
            }
            _ => 0,
        };
        self.macs_per_step() + encoder_repeats
    }

    /// Bytes of int8 history the robot keeps: η frames (dense), or η codes and the newest
    /// frame they are encoded from (streaming).
    pub fn history_bytes(&self) -> usize {
        match (self.layout, self.layers.first()) {
            (ActorLayout::Streaming, Some(l)) if cfg!(feature = "streaming") => {
                self.obs.history as usize * l.outputs as usize + self.obs.frame_len()
            }
            _ => self.obs.input_len(),
        }
    }
}
