//! Training guided DDPG on the paper world: the run loop ([`train`]), its config
//! ([`config`]), checkpoints ([`checkpoint`]), evaluation records ([`metrics`]) and the
//! learning-curve figure ([`plot`]).
//!
//! # The schedule (deterministic: the same config and seed give the same run)
//! One *batch-episode* runs `E` environments in lockstep for `T` steps; batch-episode `k`
//! starts every environment `e` from world stream `k·E + e` of the seed, so initial states do
//! not depend on anything before. Each step:
//! 1. the rollout side writes the agents' histories, runs the actor *snapshot* on all `E·M`
//!    rows, adds exploration noise (Gaussian, std `noise × range` per action component,
//!    decaying linearly over episodes; uniform random actions during warm-up), clips, and steps
//!    the environments;
//! 2. at the same time (with `threads = 2`, on a second thread) the learner runs
//!    `updates_per_step` updates on minibatches sampled from the replay memory as it stood
//!    before this step;
//! 3. both join; the step's slot goes into the replay memory and the learner's actor is copied
//!    into the snapshot.
//!
//! Because the rollout only reads the snapshot and the learner only reads the replay memory,
//! running the two sides on one thread or two gives bit-identical runs. Evaluations (noise-free,
//! `eval_episodes` fixed episodes from `eval_seed`) and checkpoints happen between
//! batch-episodes, every `eval_every` episodes, at episode 0 and at the end.
//!
//! # Resume
//! A checkpoint is taken at a batch-episode boundary with the replay memory (when
//! `checkpoint_replay`), both RNG states and every counter, so `--resume` after a kill
//! continues exactly as the uninterrupted run would have from that checkpoint (tested: equal
//! final weights). Without a saved replay memory, the resumed run refills it with
//! `warmup_transitions` of fresh collection by the current policy before updating again.
//! Each checkpoint keeps the generation before it (`checkpoint.prev.safetensors`,
//! `replay.prev.safetensors`); a resume takes it when the current file is missing or corrupt,
//! says what it restored from which file, and writes nothing into the run folder until
//! everything has loaded.

pub mod checkpoint;
pub mod config;
pub mod metrics;
pub mod plot;
pub mod policy;
pub mod replay_file;
mod run;

#[cfg(test)]
mod tests;

pub use config::{CriticInput, Observation, Preset, Task, TrainConfig};
pub use run::{train, train_with_notes, StopReason, TrainOptions, TrainOutcome};
