//! Action bounds enforced by inverting gradients (Hausknecht & Stone 2016).
//!
//! The actor's outputs are linear and unbounded; instead of squashing them, the gradient
//! that pushes an output toward a bound shrinks as the output nears it, and flips sign once the
//! output is past it. So actions learn to stay inside `[low, high]` without saturating units.

/// Number of action components per agent: `[a_r, a_φ]`.
pub const ACTION_DIM: usize = 2;

/// Per-component bounds of one agent's action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionBounds {
    /// Lower bounds, `[a_r, a_φ]`.
    pub low: [f32; ACTION_DIM],
    /// Upper bounds, `[a_r, a_φ]`.
    pub high: [f32; ACTION_DIM],
}

impl ActionBounds {
    /// The paper's: drive `a_r ∈ [0, 1]`, turn `a_φ ∈ [−π, π]`.
    pub fn paper() -> Self {
        Self {
            low: [0.0, -std::f32::consts::PI],
            high: [1.0, std::f32::consts::PI],
        }
    }

    /// Clamps one agent's action into the bounds (what an environment should execute).
    pub fn clamp(&self, action: &mut [f32]) {
        for (j, a) in action.iter_mut().enumerate() {
            *a = a.clamp(self.low[j], self.high[j]);
        }
    }
}

/// Rescales an ascent direction `grad = ∂Q/∂p` in place, for actions `actions`
/// (`[rows][ACTION_DIM]`, same layout): a component that would raise `p` is scaled by
/// `(high − p)/(high − low)`, one that would lower it by `(p − low)/(high − low)`.
pub fn invert_gradients(grad: &mut [f32], actions: &[f32], bounds: &ActionBounds) {
    assert_eq!(
        grad.len(),
        actions.len(),
        "one gradient per action component"
    );
    for (g_row, p_row) in grad
        .chunks_exact_mut(ACTION_DIM)
        .zip(actions.chunks_exact(ACTION_DIM))
    {
        for j in 0..ACTION_DIM {
            let (low, high, p) = (bounds.low[j], bounds.high[j], p_row[j]);
            let room = if g_row[j] > 0.0 { high - p } else { p - low };
            g_row[j] *= room / (high - low);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_by_the_room_left_and_flips_outside() {
        let b = ActionBounds::paper();
        let pi = std::f32::consts::PI;
        // Inside: a_r = 0.25 rising keeps 75 %; a_φ = π/2 falling keeps 75 %.
        let mut g = [2.0, -4.0];
        invert_gradients(&mut g, &[0.25, pi / 2.0], &b);
        assert!((g[0] - 1.5).abs() < 1e-6 && (g[1] - -3.0).abs() < 1e-5);
        // Past the top, a rising push turns into a falling one; past the bottom, vice versa.
        let mut g = [1.0, -1.0];
        invert_gradients(&mut g, &[1.5, -4.0], &b);
        assert!(g[0] < 0.0 && g[1] > 0.0);
        // At a bound the push outward vanishes, the push inward is kept in full.
        let mut g = [1.0, -1.0, -1.0, 1.0];
        invert_gradients(&mut g, &[1.0, -pi, 1.0, -pi], &b);
        assert_eq!(&g[..2], &[0.0, 0.0]);
        assert!((g[2] - -1.0).abs() < 1e-6 && (g[3] - 1.0).abs() < 1e-6);
    }
}
