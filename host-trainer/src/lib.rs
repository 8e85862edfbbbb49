//! The host side of guided swarm DDPG (Hüttenrauch et al., "Guided Deep Reinforcement Learning
//! for Swarm Systems"): hand-written f32 networks ([`nn`]), the guided DDPG update with a
//! central critic on the global state and one actor shared by all agents ([`ddpg`]), and the
//! command line ([`cli`]).
//!
//! This crate owns training-time numerics only. It must not define the policy image format
//! (that is `policy-format`), the observation pipeline (histogram and history live once, in
//! `firmware`), or the worlds (`sim-harness`); it calls them. Everything here is reproducible
//! from a seed: no global random state, no thread-count-dependent reductions.

pub mod bench_update;
pub mod cli;
pub mod ddpg;
pub mod nn;
pub mod replay;
