//! The float actor as a batched policy: forward over many agents' histories, the input mask of
//! the no-communication baseline, and clamping into the action bounds.

use super::config::Observation;
use crate::ddpg::{ActionBounds, ACTION_DIM};
use crate::nn::{Compute, Mlp, Workspace};
use policy_format::ObservationSpec;

/// `1.0` for every actor input the observation keeps, `0.0` for masked ones (`input_len`
/// entries), or `None` when nothing is masked. No-communication keeps each frame's `l` and
/// `d_T` (the first two task features) only.
pub fn input_mask(obs: &ObservationSpec, observation: Observation) -> Option<Vec<f32>> {
    match observation {
        Observation::Full => None,
        Observation::NoCommunication => Some(
            (0..obs.input_len())
                .map(|j| if j % obs.frame_len() < 2 { 1.0 } else { 0.0 })
                .collect(),
        ),
    }
}

/// Multiplies every row of `inputs` (`[rows][mask.len()]`) by `mask`.
pub fn apply_mask(inputs: &mut [f32], mask: &[f32]) {
    for row in inputs.chunks_exact_mut(mask.len()) {
        for (x, &m) in row.iter_mut().zip(mask) {
            *x *= m;
        }
    }
}

/// Zeroes the first-layer weights of masked inputs. With masked inputs those weights get zero
/// gradients, so they stay zero through training and the network ignores the features even
/// when they are present.
pub fn zero_masked_columns(net: &mut Mlp, mask: &[f32]) {
    let layer = net.layers()[0].clone();
    let params = &mut net.params_mut()[layer.weights];
    for row in params.chunks_exact_mut(layer.inputs) {
        for (w, &m) in row.iter_mut().zip(mask) {
            *w *= m;
        }
    }
}

/// A float actor with its scratch, applied to batches of histories.
#[derive(Debug, Clone)]
pub struct ActorPolicy {
    net: Mlp,
    work: Workspace,
    rows: usize,
    mask: Option<Vec<f32>>,
    masked: Vec<f32>,
    bounds: ActionBounds,
}

impl ActorPolicy {
    /// `net` as a policy; `mask` from [`input_mask`].
    pub fn new(net: Mlp, mask: Option<Vec<f32>>) -> Self {
        ActorPolicy {
            work: Workspace::new(&net, 1),
            rows: 1,
            net,
            mask,
            masked: Vec::new(),
            bounds: ActionBounds::paper(),
        }
    }

    /// The network.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// Copies `source`'s parameters (same shape) into this policy's network.
    pub fn load_params(&mut self, source: &Mlp) {
        self.net.params_mut().copy_from_slice(source.params());
    }

    /// Raw (unclamped) actions `[rows][2]` for `inputs` `[rows][input_len]`.
    pub fn raw(&mut self, inputs: &[f32], rows: usize) -> &[f32] {
        if rows > self.rows {
            self.work = Workspace::new(&self.net, rows);
            self.rows = rows;
        }
        let x = match &self.mask {
            Some(mask) => {
                self.masked.clear();
                self.masked.extend_from_slice(inputs);
                apply_mask(&mut self.masked, mask);
                &self.masked[..]
            }
            None => inputs,
        };
        self.net
            .forward(&Compute::single(), x, rows, &mut self.work)
    }

    /// Actions clamped into the bounds, written to `out` (`[rows][2]`).
    pub fn act(&mut self, inputs: &[f32], rows: usize, out: &mut [f32]) {
        let bounds = self.bounds;
        let raw = self.raw(inputs, rows);
        out[..rows * ACTION_DIM].copy_from_slice(raw);
        for a in out[..rows * ACTION_DIM].chunks_exact_mut(ACTION_DIM) {
            bounds.clamp(a);
        }
    }
}
