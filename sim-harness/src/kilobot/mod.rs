//! The Kilobot world: every robot is an unchanged `firmware::Robot` over a simulated HAL, in an
//! arena with 33 mm bodies, two-vibration-motor kinematics and an IR channel with contention,
//! loss, corruption and noisy distance estimates.
//!
//! This module owns the realism side of the harness: the world ([`world`]), its pieces
//! ([`arena`] geometry, [`collide`] collisions, [`motion`] motor model, [`channel`] IR
//! channel, [`hal`] simulated hardware, [`calibrate`] the robots' turn-rate self-calibration), the spatial index that keeps every pairwise rule
//! linear in the robot count ([`neighbors`]), start layouts ([`layout`], [`layout_csv`]), its
//! settings and units ([`config`]), and firmware-in-the-loop evaluation with the paper's
//! reward ([`eval`], entry point [`evaluate`]), and the float reference that can stand in for
//! the int8 network ([`actor`]). It must not re-implement robot logic: histograms, history,
//! inference and motor schedules are the firmware's, run as they run on a robot.
//!
//! # Time and units
//! The world advances in kilo_ticks (31 per second). One paper control step is one firmware
//! control step (its motor schedule). Positions are mm; the bridge to the paper's units is
//! `1 u = comm_radius_mm / comm_radius` from the image (17.5 mm by default), used for edges,
//! the localization radius and the default arena sides (20 u graph, 30 u localization).
//!
//! # Determinism
//! Everything random is drawn from `crate::rng` streams derived from one seed (placement,
//! channel, motor traits, per-robot motion noise, per-robot `rand_hard`), in index order: the
//! same seed gives bit-identical results. The neighbour index changes which pairs are looked
//! at, never the order or the draws (`tests/kilobot_recorded.rs` holds runs recorded before it
//! existed). `World::set_threads` runs the robots' firmware and motor steps on threads; each
//! touches only its own robot, so any thread count gives the same bits.

pub mod actor;
pub mod arena;
#[cfg(feature = "avr")]
pub mod avr;
pub mod calibrate;
pub mod channel;
pub mod collide;
pub mod config;
pub mod eval;
mod eval_report;
pub mod external;
pub mod hal;
pub mod image;
pub mod layout;
pub mod layout_csv;
pub mod motion;
pub mod neighbors;
mod pairs;
mod threads;
pub mod world;

pub use actor::{Baseline, FloatActor};
pub use arena::{Arena, Body, Point};
pub use channel::{Channel, ChannelEvent, ChannelEventKind, ChannelStats, Node, Reception};
pub use config::{
    ArenaConfig, BeaconConfig, Boundary, ChannelConfig, CollisionConfig, DistanceNoise,
    KilobotConfig, MotorModel, Units, BODY_DIAMETER_MM, TICKS_PER_SECOND,
};
pub use eval::{
    evaluate, evaluate_acting, evaluate_observed, evaluate_with_progress, Acting, EpisodeObserver,
    EpisodeReport, EvalError, EvalReport,
};
pub use external::{ExternalFirmware, ExternalOutput, ExternalStats, Mismatch};
pub use hal::{SharedImage, SimController, SimFirmware, SimHal};
pub use image::random_policy_image;
pub use layout::{hex_layout, side_for_density, PAPER_DENSITY};
pub use layout_csv::{read_layout_csv, LayoutFileError};
pub use motion::{Pose, RobotTraits};
pub use world::{Layout, SimRobot, StepTimes, World, WorldError};
