//! Post-training quantization against the float reference it approximates, through the
//! firmware's own int8 inference: the ELU-aware accumulator range and bias correction
//! (`policy_format::quant`).

use firmware::inference::{forward, Scratch};
use policy_format::quant::{
    dequantize_input, float_action, quantize, quantize_bias_corrected, random_mlp, Calibration,
    FloatMlp,
};
use policy_format::{ActionSpec, ObservationSpec, PolicyImage, PolicyView, TaskKind};

/// Frame-encoded inputs like a robot's: histogram counts and action codes, skewed positive
/// (a systematic input, so rounding errors of the weights add up instead of cancelling).
fn inputs(obs: &ObservationSpec, n: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            let q: Vec<i8> = (0..obs.input_len())
                .map(|_| {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    ((s % 64) as i8).saturating_mul(if s & 0x100 == 0 { 1 } else { 2 })
                })
                .collect();
            dequantize_input(obs, &ActionSpec::PAPER, &q)
        })
        .collect()
}

/// Mean signed and mean absolute int8-minus-float action error per component.
fn errors(mlp: &FloatMlp, image: &PolicyImage, xs: &[Vec<f32>]) -> ([f64; 2], [f64; 2]) {
    let bytes = image.to_bytes().unwrap();
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let obs = view.meta().obs;
    let action = ActionSpec::PAPER;
    let mut scratch = Scratch::<64>::new();
    let (mut signed, mut abs) = ([0.0; 2], [0.0; 2]);
    for x in xs {
        let q: Vec<i8> = x
            .iter()
            .enumerate()
            .map(|(j, &v)| (v / obs.feature_scale(j, &action)).round() as i8)
            .collect();
        let int8 = forward(&view, (&q, &[]), &mut scratch).to_real(&action);
        let float = float_action(mlp, &action, x);
        for c in 0..2 {
            let e = (int8[c] - float[c]) as f64 / xs.len() as f64;
            signed[c] += e;
            abs[c] += e.abs();
        }
    }
    (signed, abs)
}

fn setup(seed: u64) -> (FloatMlp, ObservationSpec, Calibration, Vec<Vec<f32>>) {
    let obs = ObservationSpec::paper(TaskKind::Graph);
    let mut mlp = random_mlp(&obs, &[32, 16], seed);
    // Shaped like a trained actor: first-layer pre-activations reaching far below where ELU
    // saturates, and actions inside the bounds (the random output layer's would mostly clamp).
    mlp.layers[0].weights.iter_mut().for_each(|w| *w *= 4.0);
    let last = mlp.layers.last_mut().unwrap();
    last.weights.iter_mut().for_each(|w| *w *= 0.1);
    last.bias = vec![0.5, 0.0];
    let calib_inputs = inputs(&obs, 512, seed ^ 0xC0FFEE);
    let calib = Calibration::record(&mlp, calib_inputs.iter().map(|v| v.as_slice()));
    (mlp, obs, calib, calib_inputs)
}

#[test]
fn bias_correction_removes_the_systematic_action_offset() {
    let action = ActionSpec::PAPER;
    for seed in [1u64, 2, 3] {
        let (mlp, obs, calib, calib_inputs) = setup(seed);
        let held_out = inputs(&obs, 512, seed ^ 0xBEEF);
        let plain = quantize(&mlp, TaskKind::Graph, obs, action, &calib).unwrap();
        let corrected = quantize_bias_corrected(
            &mlp,
            TaskKind::Graph,
            (obs, action),
            &calib,
            calib_inputs.iter().map(|v| v.as_slice()),
        )
        .unwrap();
        let (plain_bias, plain_abs) = errors(&mlp, &plain, &held_out);
        let (bias, abs) = errors(&mlp, &corrected, &held_out);
        let offset =
            |b: [f64; 2]| b[0].abs() / action.r_max() as f64 + b[1].abs() / action.phi_max() as f64;
        assert!(
            offset(bias) < offset(plain_bias),
            "seed {seed}: offset {bias:?} against {plain_bias:?} without correction"
        );
        let size = |a: [f64; 2]| a[0] / action.r_max() as f64 + a[1] / action.phi_max() as f64;
        assert!(
            size(abs) <= size(plain_abs) * 1.02,
            "seed {seed}: mean error {abs:?} against {plain_abs:?} without correction"
        );
    }
}

#[test]
fn bias_correction_without_inputs_is_plain_quantization() {
    let (mlp, obs, calib, _) = setup(4);
    let action = ActionSpec::PAPER;
    let plain = quantize(&mlp, TaskKind::Graph, obs, action, &calib).unwrap();
    let corrected =
        quantize_bias_corrected(&mlp, TaskKind::Graph, (obs, action), &calib, []).unwrap();
    assert_eq!(plain, corrected);
}

#[test]
fn elu_layers_spend_no_accumulator_steps_where_the_output_has_saturated() {
    let (mlp, obs, calib, _) = setup(5);
    let image = quantize(&mlp, TaskKind::Graph, obs, ActionSpec::PAPER, &calib).unwrap();
    let mut clipped = 0;
    for (layer, (pre, _)) in image.layers.iter().zip(&calib.layers) {
        let Some(lut) = layer.lut else { continue };
        let s = layer.scales;
        let lowest = (-128.0 - layer.desc.acc_zp as f32) * s.acc_scale;
        // The grid starts at ln(s_out / 2), or at the calibration's minimum if that is higher
        // (up to one step of rounding the zero point)...
        let floor = (s.out_scale * 0.5).ln().max(pre.min);
        assert!((lowest - floor).abs() <= s.acc_scale, "{lowest} {floor}");
        clipped += usize::from(pre.min < lowest - s.acc_scale);
        // ...and loses nothing: its lowest table entry is the ELU output there, about -1.
        let bottom = (lut[0] as f32 - layer.desc.out_zp as f32) * s.out_scale;
        let expected = policy_format::quant::elu(lowest);
        assert!(
            (bottom - expected).abs() <= s.out_scale,
            "{bottom} {expected}"
        );
    }
    // The first layer's range reached below the floor: the clip did something.
    assert!(clipped >= 1);
}
