//! The one seedable generator used by the worlds: xoshiro256++ behind `rand_core`, so a run is
//! reproducible from one seed.

pub use rand_core::{RngCore, SeedableRng};
pub use rand_xoshiro::Xoshiro256PlusPlus as WorldRng;

/// A generator for stream `stream` of run `seed` (environments, robots and channels each draw
/// from their own stream so adding one never shifts another's numbers).
pub fn stream(seed: u64, stream: u64) -> WorldRng {
    // seed_from_u64 runs splitmix64, which decorrelates nearby (seed, stream) pairs.
    let mut mix = WorldRng::seed_from_u64(seed);
    WorldRng::seed_from_u64(mix.next_u64() ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// A uniform f32 in `[0, 1)`.
pub fn unit_f32(rng: &mut impl RngCore) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}

/// A standard normal f32 (Box-Muller).
pub fn normal_f32(rng: &mut impl RngCore) -> f32 {
    let u1 = unit_f32(rng).max(1e-7);
    let u2 = unit_f32(rng);
    (-2.0 * u1.ln()).sqrt() * (core::f32::consts::TAU * u2).cos()
}
