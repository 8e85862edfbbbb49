//! The int8 path against the float reference on random networks of several shapes.

use firmware::inference::{forward, requantize, ActionQ, Scratch};
use policy_format::quant::{
    dequantize_input, float_action, quantize, quantize_multiplier, random_mlp, Calibration,
};
use policy_format::{ActionSpec, ObservationSpec, PolicyView, TaskKind};
use proptest::prelude::*;

/// Frames whose statistics resemble real ones: a sparse histogram, actions anywhere.
fn random_frames(obs: &ObservationSpec, n: usize, seed: u64) -> Vec<Vec<i8>> {
    let mut s = seed | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    (0..n)
        .map(|_| {
            (0..obs.input_len())
                .map(|j| {
                    let within = j % obs.frame_len();
                    let r = next();
                    if within < obs.task_features as usize {
                        [0i8, 127][(r % 2) as usize]
                    } else if within < obs.action_offset() {
                        if r % 4 == 0 {
                            (r % 128) as i8
                        } else {
                            0
                        }
                    } else if within == obs.action_offset() {
                        (r % 128) as i8
                    } else {
                        ((r % 255) as i32 - 127) as i8
                    }
                })
                .collect()
        })
        .collect()
}

struct Errors {
    mean_r: f32,
    max_r: f32,
    mean_phi: f32,
    max_phi: f32,
}

fn compare(task: TaskKind, hidden: &[usize], seed: u64) -> Errors {
    let obs = ObservationSpec::paper(task);
    let bounds = ActionSpec::PAPER;
    let mlp = random_mlp(&obs, hidden, seed);
    let calib_frames = random_frames(&obs, 512, seed ^ 1);
    let calib_inputs: Vec<Vec<f32>> = calib_frames
        .iter()
        .map(|q| dequantize_input(&obs, &bounds, q))
        .collect();
    let calib = Calibration::record(&mlp, calib_inputs.iter().map(|v| v.as_slice()));
    let bytes = quantize(&mlp, task, obs, bounds, &calib)
        .unwrap()
        .to_bytes()
        .unwrap();
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let mut scratch = Scratch::<64>::default();
    let held_out = random_frames(&obs, 256, seed ^ 2);
    let (mut sum_r, mut max_r, mut sum_phi, mut max_phi) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for q in &held_out {
        // Split the input as the ring buffer would.
        let split = obs.frame_len() * 3;
        let got = forward(&view, (&q[..split], &q[split..]), &mut scratch).to_real(&bounds);
        let want = float_action(&mlp, &bounds, &dequantize_input(&obs, &bounds, q));
        let er = (got[0] - want[0]).abs();
        let ephi = (got[1] - want[1]).abs();
        sum_r += er;
        sum_phi += ephi;
        max_r = max_r.max(er);
        max_phi = max_phi.max(ephi);
    }
    let n = held_out.len() as f32;
    Errors {
        mean_r: sum_r / n,
        max_r,
        mean_phi: sum_phi / n,
        max_phi,
    }
}

/// Stated tolerance, as fractions of each action's range (a_r: 1, a_phi: 2π):
/// mean error at most 1.5 %, worst case at most 8 %, when the calibration inputs cover the
/// held-out ones (as recorded histories do).
#[test]
fn int8_agrees_with_float_on_several_shapes() {
    let shapes: [&[usize]; 5] = [&[], &[16], &[48, 32], &[64, 32], &[32, 32, 16]];
    for (i, hidden) in shapes.iter().enumerate() {
        for task in [TaskKind::Graph, TaskKind::Localization] {
            let e = compare(task, hidden, 100 + i as u64);
            let tau = core::f32::consts::TAU;
            eprintln!(
                "{task:?} {hidden:?}: a_r mean {:.4} max {:.4}; a_phi/2pi mean {:.4} max {:.4}",
                e.mean_r,
                e.max_r,
                e.mean_phi / tau,
                e.max_phi / tau
            );
            assert!(
                e.mean_r <= 0.015 && e.max_r <= 0.08,
                "{task:?} {hidden:?} a_r"
            );
            assert!(
                e.mean_phi / tau <= 0.015 && e.max_phi / tau <= 0.08,
                "{task:?} {hidden:?} a_phi"
            );
        }
    }
}

proptest! {
    #[test]
    fn requantize_matches_real_arithmetic(acc in -4_000_000i32..4_000_000, real in 1e-6f64..4.0) {
        let (m, s) = quantize_multiplier(real);
        let got = requantize(acc, m, s) as f64;
        let want = acc as f64 * real;
        // The robot uses the multiplier's top 16 bits (relative error <= 2^-15), then rounds.
        prop_assert!((got - want).abs() <= 1.0 + want.abs() * 2f64.powi(-14), "{got} vs {want}");
    }

    #[test]
    fn action_encoding_round_trips(r in 0i8..=127, phi in -127i8..=127) {
        let q = ActionQ { r, phi };
        let real = q.to_real(&ActionSpec::PAPER);
        prop_assert_eq!(ActionQ::from_real(real[0], real[1], &ActionSpec::PAPER), q);
    }
}

#[test]
fn out_of_bounds_actions_are_clamped() {
    let q = ActionQ::from_real(3.0, -10.0, &ActionSpec::PAPER);
    assert_eq!(q, ActionQ { r: 127, phi: -127 });
    let q = ActionQ::from_real(-1.0, 10.0, &ActionSpec::PAPER);
    assert_eq!(q, ActionQ { r: 0, phi: 127 });
}
