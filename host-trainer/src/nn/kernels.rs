//! Element-wise kernels: bias + ELU, the ELU derivative, column sums, Adam, soft updates.
//!
//! The default x86-64 target only promises SSE2, so each kernel is compiled three times
//! (AVX-512, AVX2, baseline) and picks one at run time. The loops are written so the compiler
//! vectorises them (no branches, no `mul_add`: without FMA hardware that is a libm call, and
//! plain `*`/`+` give the same bits on every instruction set). Every lane computes the same
//! IEEE operations in the same order whatever the vector width, so results do not depend on
//! which version ran.

/// Compiles `$body` once per instruction-set level and dispatches at run time.
macro_rules! multiversion {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn generic($($arg: $ty),*) $(-> $ret)? $body

            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
                fn v4($($arg: $ty),*) $(-> $ret)? { generic($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                fn v3($($arg: $ty),*) $(-> $ret)? { generic($($arg),*) }
                if std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                {
                    // SAFETY: the CPU supports every feature `v4` is compiled for.
                    return unsafe { v4($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU supports every feature `v3` is compiled for.
                    return unsafe { v3($($arg),*) };
                }
            }
            generic($($arg),*)
        }
    };
}

/// `exp(x) - 1` for `x <= 0`, accurate near zero (no cancellation), branch-free so it
/// vectorises. Cephes `expf` range reduction with the `- 1` folded into the polynomial:
/// `expm1(x) = 2^n (p(r) - 1) + (2^n - 1)` with `x = n ln2 + r`, `|r| <= ln2 / 2`.
#[inline(always)]
fn expm1_nonpositive(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 * 2^23: adding it rounds to the nearest integer, readable back from the bits.
    const ROUND: f32 = 12_582_912.0;
    // Below this exp(x) is under 2^-126; ELU returns -1 to f32 precision anyway.
    let x = x.clamp(-87.0, 0.0);
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    let n_int = (shifted.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let r = x - n * LN2_HI - n * LN2_LO;
    let poly = ((((1.987_569_1e-4 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let pm1 = r + r * r * poly;
    let scale = f32::from_bits(((n_int + 127) as u32) << 23);
    scale * pm1 + (scale - 1.0)
}

/// ELU with α = 1.
#[inline(always)]
pub(crate) fn elu(x: f32) -> f32 {
    let neg = expm1_nonpositive(x);
    if x > 0.0 {
        x
    } else {
        neg
    }
}

multiversion! {
    /// Feature-major `y` (`[bias.len()][cols]`): `y[o][j] = elu(y[o][j] + bias[o])`.
    pub fn add_bias_elu(y: &mut [f32], bias: &[f32], cols: usize) {
        for (row, &b) in y.chunks_exact_mut(cols).zip(bias) {
            for v in row.iter_mut() {
                *v = elu(*v + b);
            }
        }
    }
}

multiversion! {
    /// Feature-major `y` (`[bias.len()][cols]`): `y[o][j] += bias[o]`.
    pub fn add_bias(y: &mut [f32], bias: &[f32], cols: usize) {
        for (row, &b) in y.chunks_exact_mut(cols).zip(bias) {
            for v in row.iter_mut() {
                *v += b;
            }
        }
    }
}

multiversion! {
    /// `delta *= elu'(z)`, from the ELU output `y = elu(z)`: the derivative is 1 for `z > 0`
    /// and `exp(z) = y + 1` otherwise, so the pre-activation need not be kept.
    pub fn elu_backward(delta: &mut [f32], y: &[f32]) {
        for (d, &v) in delta.iter_mut().zip(y) {
            let slope = if v > 0.0 { 1.0 } else { v + 1.0 };
            *d *= slope;
        }
    }
}

multiversion! {
    /// `sums[o] = Σ_j m[o][j]` for row-major `m` with `sums.len()` rows of `cols`. Sixteen
    /// fixed partial sums per row: vectorised, and the same order on every instruction set.
    pub fn row_sums(sums: &mut [f32], m: &[f32], cols: usize) {
        for (s, row) in sums.iter_mut().zip(m.chunks_exact(cols)) {
            let mut lanes = [0.0f32; 16];
            let mut chunks = row.chunks_exact(16);
            for chunk in &mut chunks {
                for (l, v) in lanes.iter_mut().zip(chunk) {
                    *l += v;
                }
            }
            let tail: f32 = chunks.remainder().iter().sum();
            *s = lanes.iter().sum::<f32>() + tail;
        }
    }
}

/// `dst[j][i] = src[i][j]` for row-major `src` of `rows x cols`.
pub fn transpose(dst: &mut [f32], src: &[f32], rows: usize, cols: usize) {
    let (dst, src) = (&mut dst[..rows * cols], &src[..rows * cols]);
    // Tiles keep both sides in cache; the matrices here are at most a few hundred wide.
    const TILE: usize = 16;
    for i0 in (0..rows).step_by(TILE) {
        for j0 in (0..cols).step_by(TILE) {
            for i in i0..(i0 + TILE).min(rows) {
                for j in j0..(j0 + TILE).min(cols) {
                    dst[j * rows + i] = src[i * cols + j];
                }
            }
        }
    }
}

/// Scalars for one Adam step, bias corrections folded in.
#[derive(Debug, Clone, Copy)]
pub struct AdamScalars {
    /// `lr / (1 - β1^t)`.
    pub step_size: f32,
    /// `1 / sqrt(1 - β2^t)`.
    pub inv_sqrt_bias2: f32,
    /// β1.
    pub beta1: f32,
    /// β2.
    pub beta2: f32,
    /// ε, added after the bias-corrected square root (as PyTorch does).
    pub eps: f32,
}

multiversion! {
    /// One Adam step over flat parameter, gradient and moment arrays of equal length.
    pub fn adam_step(params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32], s: AdamScalars) {
        let n = params.len();
        let (grads, m, v) = (&grads[..n], &mut m[..n], &mut v[..n]);
        let (b1, b2) = (s.beta1, s.beta2);
        let (c1, c2) = (1.0 - b1, 1.0 - b2);
        for i in 0..n {
            let g = grads[i];
            let mi = b1 * m[i] + c1 * g;
            let vi = b2 * v[i] + c2 * (g * g);
            m[i] = mi;
            v[i] = vi;
            params[i] -= s.step_size * mi / (vi.sqrt() * s.inv_sqrt_bias2 + s.eps);
        }
    }
}

multiversion! {
    /// [`adam_step`] followed by `target = tau * params + (1 - tau) * target` in the same pass:
    /// at the paper's sizes both are memory-bound, and one pass reads `params` once.
    pub fn adam_soft_step(
        params: &mut [f32],
        grads: &[f32],
        m: &mut [f32],
        v: &mut [f32],
        target: &mut [f32],
        tau: f32,
        s: AdamScalars,
    ) {
        let n = params.len();
        let (grads, m, v, target) = (&grads[..n], &mut m[..n], &mut v[..n], &mut target[..n]);
        let (b1, b2) = (s.beta1, s.beta2);
        let (c1, c2) = (1.0 - b1, 1.0 - b2);
        let keep = 1.0 - tau;
        for i in 0..n {
            let g = grads[i];
            let mi = b1 * m[i] + c1 * g;
            let vi = b2 * v[i] + c2 * (g * g);
            m[i] = mi;
            v[i] = vi;
            let p = params[i] - s.step_size * mi / (vi.sqrt() * s.inv_sqrt_bias2 + s.eps);
            params[i] = p;
            target[i] = tau * p + keep * target[i];
        }
    }
}

multiversion! {
    /// `target = tau * source + (1 - tau) * target`.
    pub fn soft_update(target: &mut [f32], source: &[f32], tau: f32) {
        let keep = 1.0 - tau;
        for (t, &s) in target.iter_mut().zip(source) {
            *t = tau * s + keep * *t;
        }
    }
}

multiversion! {
    /// Whether every element is finite. `x * 0` is 0 for finite `x` and NaN for NaN or ±inf,
    /// so one branch-free sum answers it.
    pub fn all_finite(x: &[f32]) -> bool {
        let mut lanes = [0.0f32; 16];
        let mut chunks = x.chunks_exact(16);
        for chunk in &mut chunks {
            for (l, &v) in lanes.iter_mut().zip(chunk) {
                *l += v * 0.0;
            }
        }
        let tail: f32 = chunks.remainder().iter().map(|&v| v * 0.0).sum();
        (lanes.iter().sum::<f32>() + tail) == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_elu_matches_libm() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let x = -30.0 + i as f32 * 3.5e-4;
            let exact = if x > 0.0 {
                x as f64
            } else {
                (x as f64).exp_m1()
            };
            let err = (elu(x) as f64 - exact).abs() / exact.abs().max(1e-30);
            worst = worst.max(err);
        }
        assert!(worst < 4e-7, "relative error {worst}");
        assert_eq!(elu(-200.0), -1.0);
        assert_eq!(elu(0.0), 0.0);
        assert_eq!(elu(2.5), 2.5);
        assert!((elu(-1e-7) - -1e-7).abs() < 1e-13);
    }

    #[test]
    fn dispatched_kernels_match_scalar_definitions() {
        let bias = [0.5, -1.0, 0.25];
        let mut y: Vec<f32> = (0..12).map(|i| i as f32 * 0.3 - 2.0).collect();
        let pre: Vec<f32> = y.iter().enumerate().map(|(i, v)| v + bias[i / 4]).collect();
        add_bias_elu(&mut y, &bias, 4);
        for (a, z) in y.iter().zip(&pre) {
            assert!((a - elu(*z)).abs() <= 1e-7);
        }
        let mut delta = vec![2.0f32; 12];
        elu_backward(&mut delta, &y);
        for ((d, v), z) in delta.iter().zip(&y).zip(&pre) {
            let slope = if *z > 0.0 { 1.0 } else { z.exp() };
            assert!((d - 2.0 * slope).abs() < 1e-6, "{v}");
        }
        let long: Vec<f32> = (0..3 * 37).map(|i| (i % 11) as f32 - 5.0).collect();
        let mut sums = [0.0f32; 3];
        row_sums(&mut sums, &long, 37);
        for (o, s) in sums.iter().enumerate() {
            let expect: f32 = long[o * 37..(o + 1) * 37].iter().sum();
            assert!((s - expect).abs() < 1e-4);
        }
        let mut t = vec![0.0; long.len()];
        transpose(&mut t, &long, 3, 37);
        assert_eq!(t[5 * 3 + 2], long[2 * 37 + 5]);
    }

    #[test]
    fn finiteness_check_sees_nan_and_inf_anywhere() {
        let mut x = vec![1.0f32; 37];
        assert!(all_finite(&x));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for pos in [0, 15, 16, 36] {
                x[pos] = bad;
                assert!(!all_finite(&x));
                x[pos] = 1.0;
            }
        }
    }
}
