//! Adam (Kingma & Ba 2015) over a flat parameter vector, bias-corrected as PyTorch does.

use super::kernels::{self, AdamScalars};

/// Adam's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Added to the bias-corrected root of the second moment.
    pub eps: f32,
}

impl AdamConfig {
    /// The usual β1 = 0.9, β2 = 0.999, ε = 1e-8 at learning rate `lr`.
    pub fn with_lr(lr: f32) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Moment estimates and step count for one parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    config: AdamConfig,
    m: Vec<f32>,
    v: Vec<f32>,
    steps: u64,
}

impl Adam {
    /// Zeroed moments for `len` parameters.
    pub fn new(config: AdamConfig, len: usize) -> Self {
        Self {
            config,
            m: vec![0.0; len],
            v: vec![0.0; len],
            steps: 0,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The settings.
    pub fn config(&self) -> AdamConfig {
        self.config
    }

    /// The first- and second-moment estimates, in the parameter layout (checkpoints).
    pub fn moments(&self) -> (&[f32], &[f32]) {
        (&self.m, &self.v)
    }

    /// Restores moments and the step count saved by [`Adam::moments`] and [`Adam::steps`].
    pub fn restore(&mut self, m: &[f32], v: &[f32], steps: u64) -> Result<(), String> {
        if m.len() != self.m.len() || v.len() != self.v.len() {
            return Err(format!(
                "Adam moments have {}/{} values, expected {}",
                m.len(),
                v.len(),
                self.m.len()
            ));
        }
        self.m.copy_from_slice(m);
        self.v.copy_from_slice(v);
        self.steps = steps;
        Ok(())
    }

    /// `params -= lr * m̂ / (sqrt(v̂) + ε)` after folding `grads` into the moments.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        let scalars = self.advance(params, grads);
        kernels::adam_step(params, grads, &mut self.m, &mut self.v, scalars);
    }

    /// [`Adam::step`], then the soft target update `target ← τ·params + (1 − τ)·target`, fused
    /// into one pass over memory (same results as the two calls in sequence).
    pub fn step_and_track(
        &mut self,
        params: &mut [f32],
        grads: &[f32],
        target: &mut [f32],
        tau: f32,
    ) {
        assert_eq!(target.len(), params.len(), "target parameter count");
        let scalars = self.advance(params, grads);
        kernels::adam_soft_step(
            params,
            grads,
            &mut self.m,
            &mut self.v,
            target,
            tau,
            scalars,
        );
    }

    fn advance(&mut self, params: &[f32], grads: &[f32]) -> AdamScalars {
        assert_eq!(params.len(), self.m.len(), "parameter count");
        assert_eq!(grads.len(), self.m.len(), "gradient count");
        self.steps += 1;
        let c = self.config;
        // Bias corrections in f64: β2^t underflows slowly but loses digits fast in f32.
        let t = self.steps as i32;
        let bias1 = 1.0 - (c.beta1 as f64).powi(t);
        let bias2 = 1.0 - (c.beta2 as f64).powi(t);
        AdamScalars {
            step_size: (c.lr as f64 / bias1) as f32,
            inv_sqrt_bias2: (1.0 / bias2.sqrt()) as f32,
            beta1: c.beta1,
            beta2: c.beta2,
            eps: c.eps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two steps computed by hand from the textbook formulas, in f64.
    #[test]
    fn matches_hand_computed_steps() {
        let config = AdamConfig::with_lr(0.1);
        let mut adam = Adam::new(config, 3);
        let mut p = vec![1.0f32, -2.0, 0.5];
        let g1 = [0.5f32, -1.0, 0.0];
        let g2 = [0.25f32, 2.0, -3.0];
        let mut expect: Vec<f64> = p.iter().map(|&x| x as f64).collect();
        let (mut m, mut v) = (vec![0.0f64; 3], vec![0.0f64; 3]);
        for (t, g) in [g1, g2].iter().enumerate() {
            adam.step(&mut p, g);
            let t = t as i32 + 1;
            for i in 0..3 {
                let gi = g[i] as f64;
                m[i] = 0.9 * m[i] + 0.1 * gi;
                v[i] = 0.999 * v[i] + 0.001 * gi * gi;
                let mh = m[i] / (1.0 - 0.9f64.powi(t));
                let vh = v[i] / (1.0 - 0.999f64.powi(t));
                expect[i] -= 0.1 * mh / (vh.sqrt() + 1e-8);
            }
            for (a, e) in p.iter().zip(&expect) {
                assert!((*a as f64 - e).abs() < 1e-6, "step {t}: {a} vs {e}");
            }
        }
        assert_eq!(adam.steps(), 2);
    }

    #[test]
    fn fused_target_tracking_equals_step_then_soft_update() {
        let config = AdamConfig::with_lr(0.01);
        let grads: Vec<f32> = (0..40).map(|i| (i as f32 * 0.37).sin()).collect();
        let start: Vec<f32> = (0..40).map(|i| (i as f32 * 0.11).cos()).collect();
        let (mut a, mut b) = (Adam::new(config, 40), Adam::new(config, 40));
        let (mut pa, mut pb) = (start.clone(), start.clone());
        let (mut ta, mut tb) = (vec![0.5f32; 40], vec![0.5f32; 40]);
        for _ in 0..3 {
            a.step(&mut pa, &grads);
            kernels::soft_update(&mut ta, &pa, 0.1);
            b.step_and_track(&mut pb, &grads, &mut tb, 0.1);
        }
        assert_eq!((pa, ta), (pb, tb));
        assert_eq!(a, b);
    }
}
