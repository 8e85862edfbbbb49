//! Empirical bias correction (Nagel et al., "Data-Free Quantization", 2019, Section 4.2, with
//! calibration data): after each layer is quantized, its int32 biases absorb the mean
//! difference between the int8 path's accumulators and the float network's pre-activations
//! over recorded inputs, so rounding the weights and the activations upstream leaves no
//! systematic offset in any channel.
//!
//! The int8 path is emulated here layer by layer on the layers already quantized (the
//! firmware's requantization to within its rounding), starting from each input's frame
//! encoding.

use super::{quantize_layers, Calibration, FloatMlp, QuantizedLayer};
use crate::meta::{ActionSpec, ActorLayout, ObservationSpec, TaskKind};
use crate::{FormatError, LayerData, PolicyImage};

/// [`super::quantize`] followed, layer by layer, by bias correction over `inputs` (float
/// network inputs: frame-encoded histories, as [`Calibration::record`] takes them). With no
/// inputs it is [`super::quantize`].
pub fn quantize_bias_corrected<'a>(
    mlp: &FloatMlp,
    task: TaskKind,
    (obs, action): (ObservationSpec, ActionSpec),
    calibration: &Calibration,
    inputs: impl IntoIterator<Item = &'a [f32]>,
) -> Result<PolicyImage, FormatError> {
    let inputs: Vec<&[f32]> = inputs.into_iter().collect();
    let traces: Vec<_> = inputs.iter().map(|x| mlp.trace(x)).collect();
    // Each input's int8 activation entering the layer being quantized.
    let mut activations: Vec<Vec<i8>> = inputs
        .iter()
        .map(|x| {
            x.iter()
                .enumerate()
                .map(|(j, &v)| {
                    (v / obs.feature_scale(j, &action))
                        .round()
                        .clamp(-128.0, 127.0) as i8
                })
                .collect()
        })
        .collect();
    quantize_layers(
        mlp,
        task,
        (obs, action),
        calibration,
        |i, layer: &mut QuantizedLayer| {
            if activations.is_empty() {
                return Ok(());
            }
            let outputs = layer.data.desc.outputs as usize;
            // A streaming actor's encoder sees each frame of an input as one sample.
            let per_sample = match (i, mlp.layout) {
                (0, ActorLayout::Streaming) => layer.data.desc.inputs as usize,
                _ => usize::MAX,
            };
            let mut offset = vec![0.0f64; outputs];
            let mut n = 0.0;
            for (x, trace) in activations.iter().zip(&traces) {
                for (k, sample) in x.chunks(per_sample).enumerate() {
                    let float_pre = &trace[i].0[k * outputs..];
                    for (o, sum) in offset.iter_mut().enumerate() {
                        let acc = accumulator(&layer.data, o, sample);
                        *sum += acc as f64 - float_pre[o] as f64 / layer.acc_step[o];
                    }
                    n += 1.0;
                }
            }
            for (b, sum) in layer.data.bias.iter_mut().zip(offset) {
                let corrected = *b as f64 - (sum / n).round();
                *b = corrected.clamp(i32::MIN as f64, i32::MAX as f64) as i32;
            }
            for x in activations.iter_mut() {
                *x = x
                    .chunks(per_sample)
                    .flat_map(|sample| run_layer(&layer.data, sample))
                    .collect();
            }
            Ok(())
        },
    )
}

/// Channel `o`'s int32 accumulator (inner product plus bias) over `x`.
fn accumulator(layer: &LayerData, o: usize, x: &[i8]) -> i64 {
    let inputs = layer.desc.inputs as usize;
    let row = &layer.weights[o * inputs..(o + 1) * inputs];
    let dot: i64 = row.iter().zip(x).map(|(&w, &v)| w as i64 * v as i64).sum();
    dot + layer.bias[o] as i64
}

/// The layer's int8 output over `x`, as `firmware::inference` computes it (requantization by
/// the multiplier's 16 most significant bits, zero point, clamp, ELU table).
fn run_layer(layer: &LayerData, x: &[i8]) -> Vec<i8> {
    (0..layer.desc.outputs as usize)
        .map(|o| {
            let m16 = ((layer.multiplier[o] as u32 as u64 + (1 << 15)) >> 16) as f64;
            let right = 15 - layer.shift[o] as i32;
            let scaled = (accumulator(layer, o, x) as f64 * m16 / 2f64.powi(right)).round();
            let q = (scaled + layer.desc.acc_zp as f64).clamp(-128.0, 127.0) as i8;
            match &layer.lut {
                Some(lut) => lut[(q as u8 ^ 0x80) as usize],
                None => q,
            }
        })
        .collect()
}
