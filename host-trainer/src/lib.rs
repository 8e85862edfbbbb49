//! The host side of guided swarm DDPG (Hüttenrauch et al., "Guided Deep Reinforcement Learning
//! for Swarm Systems"): hand-written f32 networks ([`nn`]), the guided DDPG update with a
//! central critic on the global state and one actor shared by all agents ([`ddpg`]), the frame
//! replay memory ([`replay`]), the training run with checkpoints, metrics and learning curves
//! ([`train`]; `train_cmd` adds the robot stage: fine-tuning in the paper world's Kilobot
//! model), evaluation of checkpoints, policy images and baselines ([`eval_cmd`]), export of
//! a trained actor as a calibrated int8 image with its HEX, C header, manifest and figures
//! ([`export`]), the firmware-in-the-loop gate against the float checkpoint ([`fitl_cmd`]),
//! and the command line ([`cli`]: `train`, `eval`, `export`, `inspect`, `fitl`, `report`,
//! `sweep`, `bench-update`, `bench-env`).
//!
//! This crate owns training-time numerics, the training schedule and its files. It must not
//! define the policy image format (that is `policy-format`), the observation pipeline
//! (histogram and history live once, in `firmware`), int8 inference (`firmware::inference`), or
//! the worlds (`sim-harness`); it calls them. Everything here is reproducible from a seed: no
//! global random state, no thread-count-dependent reductions.

pub mod bench_env;
pub mod bench_update;
pub mod cli;
pub mod ddpg;
pub mod eval_cmd;
pub mod export;
pub mod export_cmd;
pub mod fitl_cmd;
pub mod inspect_cmd;
pub mod nn;
pub mod replay;
pub mod report;
pub mod report_cmd;
pub mod sweep;
pub mod sweep_cmd;
pub mod train;
pub mod train_cmd;

/// An error caused by the user's input (a missing or malformed file, a bad value, wrong
/// shapes): the command line reports it on one line and exits with status 2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}
