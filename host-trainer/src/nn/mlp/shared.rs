//! The frame encoder's passes: one layer applied with the same weights to each frame of the
//! input. In the feature-major layout frame `t` of a history is the contiguous block of rows
//! `t * inputs..(t + 1) * inputs` of `Xᵀ`, and its codes the block `t * code..(t + 1) * code`
//! of `Yᵀ`, so each frame is one ordinary GEMM over a slice, with no copies.

use super::super::gemm::{Compute, MatMut, MatRef};
use super::super::kernels;
use super::Mlp;
use policy_format::Activation;

impl Mlp {
    /// `Yᵀ_t = act(W Xᵀ_t + b)` for every frame `t`; `x_t` is `[frames * inputs][rows]`,
    /// `y_t` `[frames * outputs][rows]`.
    pub(super) fn forward_shared(
        &self,
        compute: &Compute,
        l: usize,
        x_t: &[f32],
        y_t: &mut [f32],
        rows: usize,
    ) {
        let layer = &self.layers[l];
        let (fin, fout) = (layer.inputs * rows, layer.outputs * rows);
        let w = MatRef::row_major(self.weights(l), layer.outputs, layer.inputs);
        for (x, y) in x_t.chunks_exact(fin).zip(y_t.chunks_exact_mut(fout)) {
            compute.matmul(
                MatMut::row_major(y, layer.outputs, rows),
                w,
                MatRef::row_major(x, layer.inputs, rows),
                false,
            );
            match layer.activation {
                Activation::Elu => kernels::add_bias_elu(y, self.bias(l), rows),
                Activation::Linear => kernels::add_bias(y, self.bias(l), rows),
            }
        }
    }

    /// The encoder's gradients: `∂L/∂W = Σ_t δᵀ_t X_t` and `∂L/∂b = Σ_t δᵀ_t 1` (the same
    /// weights serve every frame, so their gradients add up), and `∂L/∂input` for the
    /// requested columns from `(∂L/∂X_t)ᵀ = Wᵀ δᵀ_t`. `delta` holds `δᵀ` of all frames'
    /// codes, `[frames * outputs][rows]`; `delta_next` is scratch of at least the input's size.
    pub(super) fn backward_shared(
        &self,
        compute: &Compute,
        l: usize,
        x_t: &[f32],
        (delta, delta_next): (&[f32], &mut [f32]),
        grads: Option<&mut [f32]>,
        d_input: Option<(&mut [f32], usize, usize)>,
    ) {
        let layer = &self.layers[l];
        let rows = x_t.len() / (layer.inputs * layer.shared_over);
        let (fin, fout) = (layer.inputs * rows, layer.outputs * rows);
        let frames = || {
            x_t.chunks_exact(fin)
                .zip(delta[..fout * layer.shared_over].chunks_exact(fout))
        };
        if let Some(g) = grads {
            let (head, tail) = g.split_at_mut(layer.bias.start);
            let dw = &mut head[layer.weights.clone()];
            for (t, (x, d)) in frames().enumerate() {
                compute.matmul(
                    MatMut::row_major(dw, layer.outputs, layer.inputs),
                    MatRef::row_major(d, layer.outputs, rows),
                    MatRef::row_major(x, layer.inputs, rows).t(),
                    t > 0,
                );
            }
            let db = &mut tail[..layer.outputs];
            db.fill(0.0);
            for (_, d) in frames() {
                for (sum, row) in db.iter_mut().zip(d.chunks_exact(rows)) {
                    *sum += row.iter().sum::<f32>();
                }
            }
        }
        if let Some((dx, first, count)) = d_input {
            assert_eq!(dx.len(), rows * count, "input gradient shape");
            let w = MatRef::row_major(self.weights(l), layer.outputs, layer.inputs);
            let dx_all = &mut delta_next[..fin * layer.shared_over];
            for (t, (_, d)) in frames().enumerate() {
                compute.matmul(
                    MatMut::row_major(&mut dx_all[t * fin..(t + 1) * fin], layer.inputs, rows),
                    w.t(),
                    MatRef::row_major(d, layer.outputs, rows),
                    false,
                );
            }
            kernels::transpose(
                dx,
                &dx_all[first * rows..(first + count) * rows],
                count,
                rows,
            );
        }
    }
}
