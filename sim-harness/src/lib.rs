//! The swarm world.
//!
//! This crate owns the two worlds robots live in: the paper world ([`paper`]), where the
//! trainer steps many environments as a batch at training speed (optionally with the
//! Kilobot's bodies, leg pivots and noise folded in: [`paper::robot_model`]), and the Kilobot world
//! ([`kilobot`]), where every robot is an instance of the firmware controller, unchanged, against
//! a simulated IR channel and motor model. Both build observations with the firmware crate's
//! histogram and history code (there is no second implementation here). [`testkit`] makes
//! the Kilobot world a test tool: a scenario builder with assertion helpers for users' own
//! tests, the CI gate behind `sim-harness check`, and tick-by-tick traces.
//!
//! It must not learn (that is the trainer's) or re-implement robot logic. The library needs no
//! command-line or image-encoding crates: rendering ([`render`]) is the `render` feature, the
//! `sim-harness` binary the `cli` feature (both on by default).

pub mod kilobot;
pub mod paper;
pub mod pivot;
#[cfg(feature = "render")]
pub mod render;
pub mod rng;
pub mod testkit;
