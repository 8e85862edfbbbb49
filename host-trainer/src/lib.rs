//! The host side of guided swarm DDPG (Hüttenrauch et al., "Guided Deep Reinforcement Learning
//! for Swarm Systems").
//!
//! The library, from the bottom up: hand-written f32 networks ([`nn`]); the guided DDPG update
//! with a central critic on the global state and one actor shared by all agents ([`ddpg`]);
//! the frame replay memory ([`replay`]); weight-space blends of two checkpoints ([`blend`]);
//! one training run with its config, checkpoints,
//! metrics and learning curve ([`train`]); evaluation of checkpoints, policy images and
//! baselines ([`evaluate`]); export of a trained actor as a calibrated int8 image with its
//! HEX, C header, manifest and measurements ([`export`]); the firmware-in-the-loop comparison
//! against the float checkpoint ([`firmware_vs_float`]); the paper's evaluation of a folder
//! of runs as `REPORT.md` ([`runs_report`]); grids of runs ([`sweep`]); the whole `train` job
//! as one call ([`pipeline::run`]: paper stage → robot stage → selection → export → the run's
//! report, with progress through a [`pipeline::PipelineObserver`]); timings
//! ([`bench_update`], [`bench_env`]); progress on stderr ([`progress`]); and the largest sizes
//! a command takes ([`limits`]). Every failure is an error value: [`GateFailed`] when a gate
//! the user set was not met (exit 1), anything else bad input or an I/O failure (exit 2,
//! [`exit_code`]).
//!
//! The command line ([`cli`], one file per subcommand, and `main.rs`) only parses arguments
//! into the library's request types and prints results; no library module imports it or
//! the argument parser (`tests/architecture.rs` checks this).
//!
//! This crate owns training-time numerics, the training schedule and its files. It must not
//! define the policy image format (that is `policy-format`) or the files it ships in
//! (`policy-files`), the observation pipeline (histogram and history live once, in
//! `firmware`), int8 inference (`firmware::inference`), or the worlds (`sim-harness`); it calls
//! them. Everything here is reproducible from a seed: no global random state, no
//! thread-count-dependent reductions.

pub mod bench_env;
pub mod bench_update;
pub mod blend;
pub mod cli;
pub mod ddpg;
pub mod evaluate;
pub mod export;
pub mod firmware_vs_float;
pub mod limits;
pub mod nn;
pub mod pipeline;
pub mod progress;
pub mod replay;
pub mod runs_report;
pub mod sweep;
pub mod train;

/// An error caused by the user's input (a missing or malformed file, a bad value, wrong
/// shapes): the command line reports it on one line and exits with status 2, as it does for
/// every error that is not a [`GateFailed`] (an unreadable or unwritable file, a full disk).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// A gate or threshold the user set was not met (`firmware-vs-float --max-loss`, runs of a
/// sweep that failed): the command ran to its end, and the command line exits with status 1.
/// Every other error exits with status 2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GateFailed(pub String);

impl std::fmt::Display for GateFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for GateFailed {}

/// The exit status of a failed command: 1 when a gate was not met ([`GateFailed`]), 2 for
/// bad input and I/O failures (everything else).
pub fn exit_code(e: &anyhow::Error) -> i32 {
    if e.chain().any(|c| c.is::<GateFailed>()) {
        1
    } else {
        2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_gate_not_met_exits_1_and_everything_else_2() {
        let gate: anyhow::Error = GateFailed("below the floor".into()).into();
        assert_eq!(exit_code(&gate), 1);
        assert_eq!(exit_code(&gate.context("firmware-vs-float")), 1);
        let bad: anyhow::Error = BadInput("config: gamma = 1.5".into()).into();
        assert_eq!(exit_code(&bad), 2);
        let io: anyhow::Error = std::io::Error::other("No space left on device").into();
        assert_eq!(exit_code(&io), 2);
        let file: anyhow::Error =
            policy_files::io::FileError::new(std::path::Path::new("x"), "full").into();
        assert_eq!(exit_code(&file), 2);
    }
}
