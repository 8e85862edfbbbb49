//! Gradients, initialisation and target updates checked against independent references.
//!
//! The reference is a naive f64 forward pass over the same (f32) parameters; central finite
//! differences of it give gradients exact to ~1e-9, so the f32 analytic gradients are compared
//! at f32 tolerance without finite-difference noise.

use super::*;
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// `Σ_ij c[i][j] · net(x)[i][j]` in f64, for parameters `params` and inputs `x`.
fn reference_loss(net: &Mlp, params: &[f64], x: &[f64], rows: usize, c: &[f32]) -> f64 {
    let mut h: Vec<f64> = x.to_vec();
    for layer in net.layers() {
        // A frame encoder is the same layer on each of `shared_over` slices of a row: as
        // rows, those slices are a batch `shared_over` times longer.
        let rows = rows * layer.shared_over;
        let mut out = vec![0.0; rows * layer.outputs];
        for r in 0..rows {
            for o in 0..layer.outputs {
                let mut acc = params[layer.bias.start + o];
                for i in 0..layer.inputs {
                    acc += params[layer.weights.start + o * layer.inputs + i]
                        * h[r * layer.inputs + i];
                }
                out[r * layer.outputs + o] = match layer.activation {
                    policy_format::Activation::Elu if acc <= 0.0 => acc.exp_m1(),
                    _ => acc,
                };
            }
        }
        h = out;
    }
    h.iter().zip(c).map(|(y, &c)| y * c as f64).sum()
}

fn random_vec(rng: &mut impl RngCore, n: usize, scale: f32) -> Vec<f32> {
    (0..n)
        .map(|_| ((rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * scale)
        .collect()
}

fn assert_close(what: &str, analytic: &[f32], numeric: &[f64]) {
    let scale = numeric.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
    for (i, (a, n)) in analytic.iter().zip(numeric).enumerate() {
        let err = (*a as f64 - n).abs();
        assert!(
            err <= 2e-4 * scale + 1e-5 * n.abs(),
            "{what}[{i}]: analytic {a} vs numeric {n} (scale {scale})"
        );
    }
}

fn check_shape(inputs: usize, hidden: &[usize], outputs: usize, rows: usize, seed: u64) {
    check_spec(inputs, hidden, outputs, None, rows, seed);
}

fn check_spec(
    inputs: usize,
    hidden: &[usize],
    outputs: usize,
    frame_encoder: Option<FrameEncoder>,
    rows: usize,
    seed: u64,
) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let spec = MlpSpec {
        inputs,
        hidden: hidden.to_vec(),
        outputs,
        // A large output init so the output layer carries real gradient to earlier layers.
        output_init: 0.5,
        frame_encoder,
    };
    let net = Mlp::new(&spec, &mut rng);
    let x = random_vec(&mut rng, rows * inputs, 2.0);
    let c = random_vec(&mut rng, rows * outputs, 1.0);
    let compute = Compute::single();
    let mut work = Workspace::new(&net, rows + 3);
    net.forward(&compute, &x, rows, &mut work);
    let mut grads = vec![0.0; net.params().len()];
    let (first, count) = (inputs / 3, inputs - inputs / 3);
    let mut d_input = vec![0.0; rows * count];
    net.backward(
        &compute,
        &mut work,
        &c,
        Some(&mut grads),
        Some((&mut d_input, first, count)),
    );

    let params: Vec<f64> = net.params().iter().map(|&p| p as f64).collect();
    let xs: Vec<f64> = x.iter().map(|&v| v as f64).collect();
    let h = 1e-6;
    let numeric = |values: &[f64], at: usize, eval: &dyn Fn(&[f64]) -> f64| {
        let mut v = values.to_vec();
        v[at] += h;
        let up = eval(&v);
        v[at] -= 2.0 * h;
        let down = eval(&v);
        (up - down) / (2.0 * h)
    };
    let by_params = |p: &[f64]| reference_loss(&net, p, &xs, rows, &c);
    let num_grads: Vec<f64> = (0..params.len())
        .map(|i| numeric(&params, i, &by_params))
        .collect();
    for (l, layer) in net.layers().iter().enumerate() {
        assert_close(
            &format!("{inputs}/{hidden:?}/{outputs} W{l}"),
            &grads[layer.weights.clone()],
            &num_grads[layer.weights.clone()],
        );
        assert_close(
            &format!("{inputs}/{hidden:?}/{outputs} b{l}"),
            &grads[layer.bias.clone()],
            &num_grads[layer.bias.clone()],
        );
    }
    let by_input = |v: &[f64]| reference_loss(&net, &params, v, rows, &c);
    let mut num_input = Vec::with_capacity(rows * count);
    for r in 0..rows {
        for j in first..first + count {
            num_input.push(numeric(&xs, r * inputs + j, &by_input));
        }
    }
    assert_close("input", &d_input, &num_input);

    // The forward pass itself agrees with the f64 reference and the float export.
    let out = work.output().to_vec();
    let float = net.to_float_mlp();
    for r in 0..rows {
        let row = float.forward(&x[r * inputs..(r + 1) * inputs]);
        for (a, b) in out[r * outputs..(r + 1) * outputs].iter().zip(&row) {
            assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }
}

#[test]
fn gradients_match_finite_differences_on_several_shapes() {
    check_shape(5, &[7, 4], 2, 3, 1);
    check_shape(9, &[16], 1, 5, 2);
    check_shape(6, &[], 3, 4, 3);
    check_shape(12, &[10, 8, 6], 2, 7, 4);
    // Widths past one SIMD register and a row count that is not a multiple of anything.
    check_shape(33, &[40, 17], 2, 11, 5);
}

/// The streaming actor's frame encoder: one weight matrix serves every frame, so its gradient
/// is the sum over frames; finite differences of the reference see the sharing directly.
#[test]
fn shared_frame_encoder_gradients_match_finite_differences() {
    let encoder = |frames, code| Some(FrameEncoder { frames, code });
    // η = 3 frames of 5 inputs, a 4-value code, then dense layers over the 12 codes.
    check_spec(15, &[6], 2, encoder(3, 4), 5, 11);
    // No hidden layer after the codes; a code wider than the frame.
    check_spec(8, &[], 2, encoder(2, 5), 3, 12);
    // The robot's shape, scaled down in rows: η = 10 frames of 23, code 8, then 32, 16.
    check_spec(230, &[32, 16], 2, encoder(10, 8), 2, 13);
}

#[test]
fn initialisation_follows_the_paper_and_the_seed() {
    let spec = MlpSpec {
        inputs: 230,
        hidden: vec![64, 32],
        outputs: 2,
        output_init: 3e-3,
        frame_encoder: None,
    };
    let a = Mlp::new(&spec, &mut Xoshiro256PlusPlus::seed_from_u64(9));
    let b = Mlp::new(&spec, &mut Xoshiro256PlusPlus::seed_from_u64(9));
    let c = Mlp::new(&spec, &mut Xoshiro256PlusPlus::seed_from_u64(10));
    assert_eq!(a, b);
    assert_ne!(a.params(), c.params());
    for (l, layer) in a.layers().iter().enumerate() {
        let bound = if l == 2 {
            3e-3
        } else {
            1.0 / (layer.inputs as f32).sqrt()
        };
        let values = &a.params()[layer.weights.start..layer.bias.end];
        assert!(values.iter().all(|v| v.abs() <= bound));
        // Spread over the whole interval, not a corner of it.
        let max = values.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(max > 0.9 * bound, "layer {l}: max {max} of bound {bound}");
    }
    assert_eq!(a.params().len(), 230 * 64 + 64 + 64 * 32 + 32 + 32 * 2 + 2);
}

#[test]
fn soft_update_blends_parameters() {
    let spec = MlpSpec {
        inputs: 3,
        hidden: vec![4],
        outputs: 1,
        output_init: 0.1,
        frame_encoder: None,
    };
    let source = Mlp::new(&spec, &mut Xoshiro256PlusPlus::seed_from_u64(1));
    let mut target = Mlp::new(&spec, &mut Xoshiro256PlusPlus::seed_from_u64(2));
    let before = target.params().to_vec();
    soft_update(&mut target, &source, 0.25);
    for ((t, b), s) in target.params().iter().zip(&before).zip(source.params()) {
        assert!((t - (0.25 * s + 0.75 * b)).abs() < 1e-7);
    }
    soft_update(&mut target, &source, 1.0);
    assert_eq!(target.params(), source.params());
}

#[test]
fn passes_are_deterministic_and_reuse_the_workspace() {
    let spec = MlpSpec {
        inputs: 20,
        hidden: vec![32, 16],
        outputs: 2,
        output_init: 0.1,
        frame_encoder: None,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let net = Mlp::new(&spec, &mut rng);
    let x = random_vec(&mut rng, 8 * 20, 1.0);
    let d = random_vec(&mut rng, 8 * 2, 1.0);
    let compute = Compute::single();
    let mut work = Workspace::new(&net, 8);
    let run = |work: &mut Workspace, rows: usize| {
        let out = net.forward(&compute, &x[..rows * 20], rows, work).to_vec();
        let mut g = vec![0.0; net.params().len()];
        net.backward(&compute, work, &d[..rows * 2], Some(&mut g), None);
        (out, g)
    };
    let first = run(&mut work, 8);
    let _smaller = run(&mut work, 3);
    assert_eq!(first, run(&mut work, 8));
    assert_eq!(first, run(&mut Workspace::new(&net, 8), 8));
}
