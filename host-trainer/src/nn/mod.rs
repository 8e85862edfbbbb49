//! Hand-written f32 networks: dense ELU layers over a GEMM crate, batched forward/backward
//! with cached activations, Adam, and soft target updates on flat parameter vectors.

mod adam;
mod gemm;
mod kernels;
mod mlp;

#[cfg(test)]
mod gradcheck;

pub use adam::{Adam, AdamConfig};
pub use gemm::{Compute, MatMut, MatRef};
pub use mlp::{FrameEncoder, LayerShape, Mlp, MlpSpec, Workspace};

/// `target ← τ·source + (1 − τ)·target`, element by element (the DDPG target update).
pub fn soft_update(target: &mut Mlp, source: &Mlp, tau: f32) {
    assert_eq!(
        target.spec(),
        source.spec(),
        "soft update between different shapes"
    );
    kernels::soft_update(target.params_mut(), source.params(), tau);
}

/// Whether every value is finite (no NaN, no ±inf).
pub fn all_finite(values: &[f32]) -> bool {
    kernels::all_finite(values)
}
