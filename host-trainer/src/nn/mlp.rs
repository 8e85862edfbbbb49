//! A dense ELU network with flat parameter storage, batched forward and backward passes.
//!
//! All parameters live in one `Vec<f32>` (per layer: weights row-major `[out][in]`, then
//! biases), so optimisers and target updates are single loops over one slice and a gradient
//! has exactly the same layout as the parameters. Activations are cached in a [`Workspace`]
//! allocated once per batch size; the passes themselves never allocate.

use super::gemm::{Compute, MatMut, MatRef};
use super::kernels;
use policy_format::quant::{FloatLayer, FloatMlp};
use policy_format::{Activation, ActorLayout};
use rand_core::RngCore;
use std::ops::Range;

mod shared;

/// The shape of a network: hidden layers use ELU, the output layer is linear.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpSpec {
    /// Input features.
    pub inputs: usize,
    /// Hidden layer widths, input side first.
    pub hidden: Vec<usize>,
    /// Output features.
    pub outputs: usize,
    /// Output layer weights and biases start uniform in `[-output_init, output_init]`
    /// (paper: 3e-4 for the critic, 3e-3 for the actor), so first estimates are near zero.
    pub output_init: f32,
    /// `Some`: the first layer is a frame encoder shared over the history (the streaming
    /// actor); `None`: every layer is dense over its whole input.
    pub frame_encoder: Option<FrameEncoder>,
}

/// A first layer applied to each of `frames` equal slices of the input with the same weights
/// (one dense ELU layer per frame, `inputs / frames` in, `code` out); the next layer reads
/// the `frames * code` codes, oldest frame first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameEncoder {
    /// Frames in the input (the history length η).
    pub frames: usize,
    /// Code values per frame.
    pub code: usize,
}

impl MlpSpec {
    /// Widths of every layer boundary, input first, output last (with a frame encoder, the
    /// second is the `frames * code` codes of a whole history).
    pub fn widths(&self) -> Vec<usize> {
        let mut w = Vec::with_capacity(self.hidden.len() + 3);
        w.push(self.inputs);
        if let Some(e) = self.frame_encoder {
            w.push(e.frames * e.code);
        }
        w.extend_from_slice(&self.hidden);
        w.push(self.outputs);
        w
    }
}

/// Where one layer's parameters sit in the flat vector.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerShape {
    /// Input features.
    pub inputs: usize,
    /// Output features.
    pub outputs: usize,
    /// `outputs * inputs` weights, row-major `[out][in]`.
    pub weights: Range<usize>,
    /// `outputs` biases.
    pub bias: Range<usize>,
    /// Applied after the affine map.
    pub activation: Activation,
    /// Slices of the input this layer is applied to with the same weights: 1 for a dense
    /// layer, η for a frame encoder (its `inputs` and `outputs` are then per frame).
    pub shared_over: usize,
}

/// Uniform `[-bound, bound)` from the top 24 bits of a `u32` (exact in `f32`).
fn uniform(rng: &mut impl RngCore, bound: f32) -> f32 {
    let unit = (rng.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
    (2.0 * unit - 1.0) * bound
}

/// A multi-layer perceptron: the parameters and how they are laid out.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    spec: MlpSpec,
    layers: Vec<LayerShape>,
    params: Vec<f32>,
}

impl Mlp {
    /// A network initialised as in the paper: hidden layers `U[-1/sqrt(f), 1/sqrt(f)]` with `f`
    /// the layer's input size (weights and biases), the output layer `U[±spec.output_init]`.
    /// Parameters are drawn layer by layer, weights before biases.
    pub fn new(spec: &MlpSpec, rng: &mut impl RngCore) -> Self {
        let widths = spec.widths();
        assert!(
            widths.iter().all(|&w| w > 0),
            "layer widths must be positive"
        );
        if let Some(e) = spec.frame_encoder {
            assert!(
                e.frames > 0 && spec.inputs.is_multiple_of(e.frames),
                "the input must split into whole frames"
            );
        }
        let mut layers = Vec::with_capacity(widths.len() - 1);
        let mut offset = 0;
        for (l, pair) in widths.windows(2).enumerate() {
            let (mut inputs, mut outputs, mut shared_over) = (pair[0], pair[1], 1);
            if let (0, Some(e)) = (l, spec.frame_encoder) {
                (inputs, outputs, shared_over) = (spec.inputs / e.frames, e.code, e.frames);
            }
            let weights = offset..offset + inputs * outputs;
            let bias = weights.end..weights.end + outputs;
            offset = bias.end;
            let last = l + 2 == widths.len();
            let activation = if last {
                Activation::Linear
            } else {
                Activation::Elu
            };
            layers.push(LayerShape {
                inputs,
                outputs,
                weights,
                bias,
                activation,
                shared_over,
            });
        }
        let mut params = vec![0.0; offset];
        for (l, layer) in layers.iter().enumerate() {
            let bound = if l + 1 == layers.len() {
                spec.output_init
            } else {
                1.0 / (layer.inputs as f32).sqrt()
            };
            for p in &mut params[layer.weights.start..layer.bias.end] {
                *p = uniform(rng, bound);
            }
        }
        Self {
            spec: spec.clone(),
            layers,
            params,
        }
    }

    /// The shape this network was built from.
    pub fn spec(&self) -> &MlpSpec {
        &self.spec
    }

    /// Layer layouts, input side first.
    pub fn layers(&self) -> &[LayerShape] {
        &self.layers
    }

    /// All parameters, flat.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, flat and writable (optimisers, target updates, loading).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Input features.
    pub fn inputs(&self) -> usize {
        self.spec.inputs
    }

    /// Output features.
    pub fn outputs(&self) -> usize {
        self.spec.outputs
    }

    /// Layer `l`'s weights, row-major `[out][in]`.
    pub fn weights(&self, l: usize) -> &[f32] {
        &self.params[self.layers[l].weights.clone()]
    }

    /// Layer `l`'s biases.
    pub fn bias(&self, l: usize) -> &[f32] {
        &self.params[self.layers[l].bias.clone()]
    }

    /// The float reference network the exporter quantizes.
    pub fn to_float_mlp(&self) -> FloatMlp {
        FloatMlp {
            layout: match self.spec.frame_encoder {
                None => ActorLayout::Dense,
                Some(_) => ActorLayout::Streaming,
            },
            layers: (0..self.layers.len())
                .map(|l| FloatLayer {
                    inputs: self.layers[l].inputs,
                    outputs: self.layers[l].outputs,
                    weights: self.weights(l).to_vec(),
                    bias: self.bias(l).to_vec(),
                    activation: self.layers[l].activation,
                })
                .collect(),
        }
    }

    /// Forward pass over `rows` inputs (`input` is `[rows][inputs]`); returns the outputs
    /// `[rows][outputs]`, which stay cached in `work` with every hidden activation for
    /// [`Mlp::backward`].
    pub fn forward<'w>(
        &self,
        compute: &Compute,
        input: &[f32],
        rows: usize,
        work: &'w mut Workspace,
    ) -> &'w [f32] {
        assert!(rows <= work.max_rows, "batch larger than the workspace");
        assert_eq!(input.len(), rows * self.spec.inputs, "input shape");
        work.rows = rows;
        kernels::transpose(&mut work.input_t, input, rows, self.spec.inputs);
        for (l, layer) in self.layers.iter().enumerate() {
            let (before, after) = work.activations.split_at_mut(l);
            let x_t = if l == 0 {
                &work.input_t[..]
            } else {
                &before[l - 1][..]
            };
            if layer.shared_over > 1 {
                let y_t = &mut after[0][..layer.outputs * layer.shared_over * rows];
                self.forward_shared(compute, l, x_t, y_t, rows);
                continue;
            }
            let y_t = &mut after[0][..layer.outputs * rows];
            // Yᵀ = W Xᵀ, feature-major.
            compute.matmul(
                MatMut::row_major(y_t, layer.outputs, rows),
                MatRef::row_major(self.weights(l), layer.outputs, layer.inputs),
                MatRef::row_major(&x_t[..layer.inputs * rows], layer.inputs, rows),
                false,
            );
            match layer.activation {
                Activation::Elu => kernels::add_bias_elu(y_t, self.bias(l), rows),
                Activation::Linear => kernels::add_bias(y_t, self.bias(l), rows),
            }
        }
        let outputs = self.spec.outputs;
        let last = work.activations.last().expect("a network has layers");
        kernels::transpose(&mut work.output, last, outputs, rows);
        &work.output[..rows * outputs]
    }

    /// Backward pass for the batch of the last [`Mlp::forward`] on `work`, which must have
    /// seen these parameters. `d_output` is `∂L/∂output`, `[rows][outputs]`.
    ///
    /// * `grads`, when given, receives `∂L/∂params` in the parameter layout (overwritten).
    /// * `d_input`, when given as `(buffer, first, count)`, receives `∂L/∂input` for input
    ///   columns `first..first + count` only, `[rows][count]` (the critic needs just its
    ///   action columns).
    pub fn backward(
        &self,
        compute: &Compute,
        work: &mut Workspace,
        d_output: &[f32],
        mut grads: Option<&mut [f32]>,
        mut d_input: Option<(&mut [f32], usize, usize)>,
    ) {
        let rows = work.rows;
        assert_eq!(
            d_output.len(),
            rows * self.spec.outputs,
            "output gradient shape"
        );
        if let Some(g) = grads.as_deref() {
            assert_eq!(g.len(), self.params.len(), "gradient buffer length");
        }
        let Workspace {
            input_t,
            activations,
            delta,
            delta_next,
            ..
        } = work;
        // `delta` holds ∂L/∂(pre-activation)ᵀ of the current layer, feature-major.
        kernels::transpose(delta, d_output, rows, self.spec.outputs);
        for l in (0..self.layers.len()).rev() {
            let layer = &self.layers[l];
            if layer.shared_over > 1 {
                let x_t = &input_t[..layer.inputs * layer.shared_over * rows];
                let d_input = d_input.take();
                let grads = grads.as_deref_mut();
                self.backward_shared(compute, l, x_t, (delta, delta_next), grads, d_input);
                break;
            }
            let d_t = MatRef::row_major(&delta[..layer.outputs * rows], layer.outputs, rows);
            let x_t = if l == 0 {
                &input_t[..layer.inputs * rows]
            } else {
                &activations[l - 1][..layer.inputs * rows]
            };
            if let Some(g) = grads.as_deref_mut() {
                let (head, tail) = g.split_at_mut(layer.bias.start);
                // ∂L/∂W = δᵀ X, [out][in]; ∂L/∂b = δᵀ 1.
                compute.matmul(
                    MatMut::row_major(
                        &mut head[layer.weights.clone()],
                        layer.outputs,
                        layer.inputs,
                    ),
                    d_t,
                    MatRef::row_major(x_t, layer.inputs, rows).t(),
                    false,
                );
                kernels::row_sums(
                    &mut tail[..layer.outputs],
                    &delta[..layer.outputs * rows],
                    rows,
                );
            }
            let w = MatRef::row_major(self.weights(l), layer.outputs, layer.inputs);
            if l > 0 {
                // (∂L/∂X)ᵀ = Wᵀ δᵀ, then through the previous layer's ELU.
                let dx_t = &mut delta_next[..layer.inputs * rows];
                compute.matmul(
                    MatMut::row_major(dx_t, layer.inputs, rows),
                    w.t(),
                    d_t,
                    false,
                );
                if self.layers[l - 1].activation == Activation::Elu {
                    kernels::elu_backward(dx_t, x_t);
                }
                std::mem::swap(delta, delta_next);
            } else if let Some((dx, first, count)) = d_input.take() {
                assert_eq!(dx.len(), rows * count, "input gradient shape");
                let dx_t = &mut delta_next[..count * rows];
                compute.matmul(
                    MatMut::row_major(dx_t, count, rows),
                    w.cols(first, count).t(),
                    d_t,
                    false,
                );
                kernels::transpose(dx, dx_t, count, rows);
            }
        }
    }
}

/// Cached activations and scratch for one network at up to `max_rows` rows. Inside, every
/// matrix is feature-major (`[features][rows]`): with weights row-major `[out][in]` that makes
/// all three products of a layer fast GEMM layouts (measured: about twice as fast as
/// row-major activations for the 1024x512 layer at 128 rows).
#[derive(Debug, Clone)]
pub struct Workspace {
    max_rows: usize,
    rows: usize,
    /// The last input, feature-major `[inputs][rows]`.
    input_t: Vec<f32>,
    /// Output of each layer, feature-major `[outputs][rows]`.
    activations: Vec<Vec<f32>>,
    /// The network output, row-major `[rows][outputs]`.
    output: Vec<f32>,
    delta: Vec<f32>,
    delta_next: Vec<f32>,
}

impl Workspace {
    /// Buffers for `net` at batches of up to `max_rows` rows.
    pub fn new(net: &Mlp, max_rows: usize) -> Self {
        let widest = net.spec.widths().into_iter().max().unwrap_or(0);
        Self {
            max_rows,
            rows: 0,
            input_t: vec![0.0; max_rows * net.spec.inputs],
            activations: net
                .layers
                .iter()
                .map(|l| vec![0.0; max_rows * l.outputs * l.shared_over])
                .collect(),
            output: vec![0.0; max_rows * net.spec.outputs],
            delta: vec![0.0; max_rows * widest],
            delta_next: vec![0.0; max_rows * widest],
        }
    }

    /// Outputs of the last forward pass, `[rows][outputs]`.
    pub fn output(&self) -> &[f32] {
        let per_row = self.output.len() / self.max_rows.max(1);
        &self.output[..self.rows * per_row]
    }
}
