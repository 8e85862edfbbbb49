//! Float networks, their reference forward pass, and post-training quantization into a
//! [`PolicyImage`] (host only).
//!
//! The scheme is the TFLM / CMSIS-NN one: weights int8 symmetric per output channel, int32
//! bias at scale `s_in * s_w[o]`, requantization by an integer multiplier and shift,
//! activations int8 asymmetric with a zero point calibrated on recorded inputs. The network
//! input is the robot's int8 frame itself (see `policy_format::ObservationSpec::feature_scale`): its per-element scales are
//! folded into the first layer's weights, so the robot feeds the ring buffer in unchanged.

use crate::meta::{
    ActionSpec, Activation, ActorLayout, ImageMeta, LayerDesc, LayerScales, ObservationSpec,
    TaskKind,
};
use crate::{FormatError, LayerData, PolicyImage, LUT_LEN};

mod correct;
pub use correct::quantize_bias_corrected;

/// A dense float layer, weights row-major `[outputs][inputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatLayer {
    /// Input elements.
    pub inputs: usize,
    /// Output channels.
    pub outputs: usize,
    /// `outputs * inputs` weights, row-major.
    pub weights: Vec<f32>,
    /// `outputs` biases.
    pub bias: Vec<f32>,
    /// Activation after the affine map.
    pub activation: Activation,
}

/// A float multi-layer perceptron: the reference the int8 path is measured against.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatMlp {
    /// How layer 0 reads the input: the whole history, or each frame with shared weights
    /// (streaming: layer 0 has one frame's inputs and its outputs for every frame, oldest
    /// first, are layer 1's input).
    pub layout: ActorLayout,
    /// Layers, input first.
    pub layers: Vec<FloatLayer>,
}

/// ELU with α = 1.
pub fn elu(x: f32) -> f32 {
    if x > 0.0 {
        x
    } else {
        x.exp_m1()
    }
}

impl FloatLayer {
    /// Pre-activation `W x + b`.
    pub fn affine(&self, x: &[f32]) -> Vec<f32> {
        (0..self.outputs)
            .map(|o| {
                let row = &self.weights[o * self.inputs..(o + 1) * self.inputs];
                row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>() + self.bias[o]
            })
            .collect()
    }

    fn activate(&self, pre: &[f32]) -> Vec<f32> {
        match self.activation {
            Activation::Linear => pre.to_vec(),
            Activation::Elu => pre.iter().map(|&v| elu(v)).collect(),
        }
    }
}

impl FloatMlp {
    /// Forward pass.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.trace(x).pop().map(|(_, y)| y).unwrap_or_default()
    }

    /// Layer `index`'s pre-activation over `h`: a streaming actor's encoder runs on each
    /// frame of `h` and returns the frames' pre-activations one after another.
    pub fn layer_affine(&self, index: usize, h: &[f32]) -> Vec<f32> {
        let l = &self.layers[index];
        if index == 0 && self.layout == ActorLayout::Streaming && l.inputs > 0 {
            h.chunks(l.inputs)
                .flat_map(|frame| l.affine(frame))
                .collect()
        } else {
            l.affine(h)
        }
    }

    /// Forward pass keeping each layer's (pre-activation, output).
    pub fn trace(&self, x: &[f32]) -> Vec<(Vec<f32>, Vec<f32>)> {
        let mut h = x.to_vec();
        let mut out = Vec::with_capacity(self.layers.len());
        for (i, l) in self.layers.iter().enumerate() {
            let pre = self.layer_affine(i, &h);
            h = l.activate(&pre);
            out.push((pre, h.clone()));
        }
        out
    }

    /// Inputs of one forward pass: η frames of layer 0's inputs when streaming over `frames`.
    pub fn input_len(&self, frames: usize) -> usize {
        let first = self.layers.first().map_or(0, |l| l.inputs);
        match self.layout {
            ActorLayout::Dense => first,
            ActorLayout::Streaming => first * frames,
        }
    }
}

/// The real value of an int8 frame-encoded network input, element by element.
pub fn dequantize_input(obs: &ObservationSpec, action: &ActionSpec, q: &[i8]) -> Vec<f32> {
    q.iter()
        .enumerate()
        .map(|(j, &v)| v as f32 * obs.feature_scale(j, action))
        .collect()
}

/// The float policy's action, clipped to the bounds (what the float path executes).
pub fn float_action(mlp: &FloatMlp, action: &ActionSpec, x: &[f32]) -> [f32; 2] {
    let y = mlp.forward(x);
    [
        y[0].clamp(0.0, action.r_max()),
        y[1].clamp(-action.phi_max(), action.phi_max()),
    ]
}

/// `real ≈ m * 2^(shift - 31)` with `m` in `[2^30, 2^31)`; `(0, 0)` for zero.
pub fn quantize_multiplier(real: f64) -> (i32, i8) {
    if real.is_nan() || real <= 0.0 || !real.is_finite() {
        return (0, 0);
    }
    let mut exp = real.log2().floor() as i32 + 1; // real = f * 2^exp, f in [0.5, 1)
    let mut m = (real / 2f64.powi(exp) * 2f64.powi(31)).round() as i64;
    if m >= 1 << 31 {
        m >>= 1;
        exp += 1;
    }
    if exp < -100 {
        return (0, 0);
    }
    (m as i32, exp.clamp(-128, 30) as i8)
}

/// Observed range of one layer's pre-activation and output over calibration inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Smallest value seen (or 0 if larger).
    pub min: f32,
    /// Largest value seen (or 0 if smaller).
    pub max: f32,
}

impl Range {
    fn widen(&mut self, v: f32) {
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// Asymmetric int8 (scale, zero point) covering the range (which always includes 0).
    pub fn int8_params(&self) -> (f32, i8) {
        let span = (self.max - self.min).max(1e-6);
        let scale = span / 255.0;
        let zp = (-128.0 - self.min / scale).round().clamp(-128.0, 127.0);
        (scale, zp as i8)
    }
}

/// Per-layer ranges of (pre-activation, output), recorded by running the float network.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// One entry per layer.
    pub layers: Vec<(Range, Range)>,
}

impl Calibration {
    /// Records ranges over float inputs.
    pub fn record<'a>(mlp: &FloatMlp, inputs: impl IntoIterator<Item = &'a [f32]>) -> Self {
        let zero = Range { min: 0.0, max: 0.0 };
        let mut layers = vec![(zero, zero); mlp.layers.len()];
        for x in inputs {
            for (slot, (pre, post)) in layers.iter_mut().zip(mlp.trace(x)) {
                pre.iter().for_each(|&v| slot.0.widen(v));
                post.iter().for_each(|&v| slot.1.widen(v));
            }
        }
        Calibration { layers }
    }
}

/// The pre-activation range the accumulator's int8 grid covers.
///
/// For ELU it stops where the output has saturated: below `x_floor = ln(s_out / 2)`,
/// `elu(x) = e^x - 1` is within half an output step of -1, so every such pre-activation lands
/// on the same int8 output as `x_floor` does and the grid steps spent there are wasted. Trained
/// actors' first layers reach far below it (the default graph policy's to -11.6 against a
/// floor near -4.5), so clipping there makes the pre-activation grid up to about 1.7x finer
/// at no cost.
fn accumulator_range(activation: Activation, pre: Range, post: Range) -> Range {
    match activation {
        Activation::Linear => pre,
        Activation::Elu => {
            let (post_scale, _) = post.int8_params();
            let floor = (post_scale * 0.5).ln().min(0.0);
            Range {
                min: pre.min.max(floor),
                max: pre.max,
            }
        }
    }
}

fn round_i32(v: f64) -> i32 {
    v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
}

/// One quantized layer and the real value of one step of each channel's accumulator
/// (`w_scale[o]`: the layer's int32 accumulator of channel `o` times it is the real
/// pre-activation).
pub(crate) struct QuantizedLayer {
    pub(crate) data: LayerData,
    pub(crate) acc_step: Vec<f64>,
}

/// Quantizes layer `i` of `mlp` given its input's int8 grid (`in_scale`, `in_zp`; layer 0
/// reads the frame encoding of `obs`).
fn quantize_layer(
    mlp: &FloatMlp,
    i: usize,
    (obs, action): (&ObservationSpec, &ActionSpec),
    (pre_range, post_range): (Range, Range),
    (in_scale, in_zp): (f32, i8),
) -> Result<QuantizedLayer, FormatError> {
    let fl = &mlp.layers[i];
    let last = i + 1 == mlp.layers.len();
    if fl.weights.len() != fl.inputs * fl.outputs || fl.bias.len() != fl.outputs {
        return Err(FormatError::ShapeMismatch {
            layer: i as u8,
            expected: (fl.inputs * fl.outputs) as u32,
            found: fl.weights.len() as u32,
        });
    }
    if last && fl.activation != Activation::Linear {
        return Err(FormatError::MalformedMeta);
    }
    // Real value of one input step, per input element.
    let input_step = |j: usize| -> f64 {
        if i == 0 {
            obs.feature_scale(j, action) as f64
        } else {
            in_scale as f64
        }
    };
    let (acc_scale, acc_zp) = if last {
        (1.0, 0)
    } else {
        accumulator_range(fl.activation, pre_range, post_range).int8_params()
    };
    let mut weights = Vec::with_capacity(fl.weights.len());
    let (mut bias, mut multiplier, mut shift) = (vec![], vec![], vec![]);
    let mut acc_step = Vec::with_capacity(fl.outputs);
    for o in 0..fl.outputs {
        let row: Vec<f64> = (0..fl.inputs)
            .map(|j| fl.weights[o * fl.inputs + j] as f64 * input_step(j))
            .collect();
        let max_abs = row.iter().fold(0.0f64, |m, w| m.max(w.abs()));
        let w_scale = if max_abs > 0.0 { max_abs / 127.0 } else { 1.0 };
        let q_row: Vec<i8> = row
            .iter()
            .map(|w| (w / w_scale).round().clamp(-127.0, 127.0) as i8)
            .collect();
        let row_sum: i64 = q_row.iter().map(|&w| w as i64).sum();
        let b = round_i32(fl.bias[o] as f64 / w_scale) as i64 - in_zp as i64 * row_sum;
        bias.push(b.clamp(i32::MIN as i64, i32::MAX as i64) as i32);
        let out_step = if !last {
            acc_scale as f64
        } else if o == 0 {
            action.r_max() as f64 / 127.0
        } else {
            action.phi_max() as f64 / 127.0
        };
        let (m, s) = quantize_multiplier(w_scale / out_step);
        multiplier.push(m);
        shift.push(s);
        weights.extend(q_row);
        acc_step.push(w_scale);
    }
    let (out_scale, out_zp, lut) = match fl.activation {
        Activation::Linear => (acc_scale, acc_zp, None),
        Activation::Elu => {
            let (post_scale, post_zp) = post_range.int8_params();
            let mut lut = [0i8; LUT_LEN];
            for (k, entry) in lut.iter_mut().enumerate() {
                let q = (k as u8 ^ 0x80) as i8;
                let x = (q as f32 - acc_zp as f32) * acc_scale;
                let y = (elu(x) / post_scale).round() + post_zp as f32;
                *entry = y.clamp(-128.0, 127.0) as i8;
            }
            (post_scale, post_zp, Some(lut))
        }
    };
    let desc = LayerDesc {
        inputs: fl.inputs as u16,
        outputs: fl.outputs as u16,
        activation: fl.activation,
        in_zp,
        acc_zp,
        out_zp,
    };
    let data = LayerData {
        desc,
        scales: LayerScales {
            in_scale,
            acc_scale,
            out_scale,
        },
        weights,
        bias,
        multiplier,
        shift,
        lut,
    };
    Ok(QuantizedLayer { data, acc_step })
}

/// Quantizes a float actor whose input is the frame-encoded history of `obs`.
///
/// The last layer must be linear with two outputs; its requantization targets the
/// frame encoding of the action directly (`127 / r_max` and `127 / phi_max` per step), so
/// the robot's output needs no further scaling, only the clamp to the bounds.
pub fn quantize(
    mlp: &FloatMlp,
    task: TaskKind,
    obs: ObservationSpec,
    action: ActionSpec,
    calibration: &Calibration,
) -> Result<PolicyImage, FormatError> {
    quantize_layers(mlp, task, (obs, action), calibration, |_, _| Ok(()))
}

/// The layer loop of [`quantize`]; `adjust(i, layer)` may change layer `i`'s biases before
/// the next layer is quantized (bias correction does).
pub(crate) fn quantize_layers(
    mlp: &FloatMlp,
    task: TaskKind,
    (obs, action): (ObservationSpec, ActionSpec),
    calibration: &Calibration,
    mut adjust: impl FnMut(usize, &mut QuantizedLayer) -> Result<(), FormatError>,
) -> Result<PolicyImage, FormatError> {
    let n = mlp.layers.len();
    if n == 0 || calibration.layers.len() != n {
        return Err(FormatError::ShapeMismatch {
            layer: 0,
            expected: n as u32,
            found: calibration.layers.len() as u32,
        });
    }
    let mut layers = Vec::with_capacity(n);
    let mut input = (1.0f32, 0i8);
    for (i, &ranges) in calibration.layers.iter().enumerate() {
        let mut layer = quantize_layer(mlp, i, (&obs, &action), ranges, input)?;
        adjust(i, &mut layer)?;
        input = (layer.data.scales.out_scale, layer.data.desc.out_zp);
        layers.push(layer.data);
    }
    let mut meta = ImageMeta {
        task,
        obs,
        action,
        layers: heapless::Vec::new(),
        layout: mlp.layout,
    };
    for l in &layers {
        meta.layers
            .push(l.desc)
            .map_err(|_| FormatError::CapacityExceeded {
                what: crate::Limit::Layers,
                needed: n as u32,
                capacity: crate::MAX_LAYERS as u32,
            })?;
    }
    Ok(PolicyImage { meta, layers })
}

/// A seeded random network of the given hidden sizes for `obs` (tests and benchmarks).
/// Uses the paper's initialisation ranges so its activations look like an untrained actor's.
pub fn random_mlp(obs: &ObservationSpec, hidden: &[usize], seed: u64) -> FloatMlp {
    FloatMlp {
        layout: ActorLayout::Dense,
        layers: random_layers(obs.input_len(), hidden, obs.action_features as usize, seed),
    }
}

/// A seeded random streaming actor for `obs`: a frame encoder of `code` values per frame, then
/// `hidden` dense layers over the η codes and the action layer (tests and benchmarks, with
/// [`random_mlp`]'s ranges).
pub fn random_streaming_mlp(
    obs: &ObservationSpec,
    code: usize,
    hidden: &[usize],
    seed: u64,
) -> FloatMlp {
    let mut layers = random_layers(obs.frame_len(), &[code], 1, seed);
    layers.truncate(1);
    let codes = obs.history as usize * code;
    layers.extend(random_layers(
        codes,
        hidden,
        obs.action_features as usize,
        seed ^ 0xC0DE,
    ));
    FloatMlp {
        layout: ActorLayout::Streaming,
        layers,
    }
}

/// Seeded random layers `inputs → hidden… → outputs`, ELU but the last (linear).
fn random_layers(inputs: usize, hidden: &[usize], outputs: usize, seed: u64) -> Vec<FloatLayer> {
    let mut state = seed ^ 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        // splitmix64: small, good enough for test weights.
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut sizes = vec![inputs];
    sizes.extend_from_slice(hidden);
    sizes.push(outputs);
    sizes
        .windows(2)
        .enumerate()
        .map(|(i, w)| {
            let last = i + 2 == sizes.len();
            let bound = if last {
                0.5
            } else {
                2.0 / (w[0] as f64).sqrt()
            };
            FloatLayer {
                inputs: w[0],
                outputs: w[1],
                weights: (0..w[0] * w[1]).map(|_| (next() * bound) as f32).collect(),
                bias: (0..w[1]).map(|_| (next() * bound) as f32).collect(),
                activation: if last {
                    Activation::Linear
                } else {
                    Activation::Elu
                },
            }
        })
        .collect()
}

/// The robot builds' built-in image (robot-avr's benchmark, robot-cortexm's firmware): a
/// seeded random actor with hidden layers `hidden` for `task`'s paper observation, calibrated
/// on 64 frame-encoded inputs spread over the int8 range a robot produces. Deterministic in
/// `seed`, so every build carries the same bytes.
pub fn builtin_image(task: TaskKind, hidden: &[usize], seed: u64) -> Result<Vec<u8>, FormatError> {
    let obs = ObservationSpec::paper(task);
    builtin_image_of(task, &random_mlp(&obs, hidden, seed), seed)
}

/// [`builtin_image`] for a streaming actor: a frame encoder of `code` values, then `hidden`.
pub fn builtin_streaming_image(
    task: TaskKind,
    code: usize,
    hidden: &[usize],
    seed: u64,
) -> Result<Vec<u8>, FormatError> {
    let obs = ObservationSpec::paper(task);
    builtin_image_of(task, &random_streaming_mlp(&obs, code, hidden, seed), seed)
}

fn builtin_image_of(task: TaskKind, mlp: &FloatMlp, seed: u64) -> Result<Vec<u8>, FormatError> {
    let obs = ObservationSpec::paper(task);
    let action = ActionSpec::PAPER;
    let mut state = seed;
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
    let calibration = Calibration::record(mlp, inputs.iter().map(|v| v.as_slice()));
    quantize(mlp, task, obs, action, &calibration)?.to_bytes()
}
