//! Robot-side logic of a Kilobot running a learned swarm policy.
//!
//! This crate owns everything a robot computes between "an IR message arrived" and "set the
//! motors": the kilolib message layout ([`message`]), the neighbour table ([`neighbours`]), the
//! distance histogram ([`histogram`]), the frame the network sees ([`frame`]), the history
//! ring ([`history`]), int8 inference over a
//! policy image ([`inference`]; a streaming actor's frame encoder and code ring in
//! [`streaming`]), the action-to-motor schedule ([`motion`]) and the
//! [`Controller`] that ties them together behind a small hardware trait ([`hal::Hal`]; [`Robot`]
//! wires the two). Apart from the policy, [`calibration`] lets a robot measure its own turn
//! rate from a stationary neighbour's distance, for the EEPROM cells the schedule reads.
//!
//! The histogram and history here are the only implementation in the project: the trainer and
//! the simulation harness call them, so the numbers a network learns on are the numbers the
//! robot computes.
//!
//! It must not allocate, use floats, panic, or touch hardware: registers, flash reads and
//! kilolib glue live behind [`hal::Hal`] and [`inference::WeightStore`] in the robot binary.
#![no_std]
#![deny(missing_docs)]

pub mod calibration;
pub mod controller;
pub mod frame;
pub mod hal;
pub mod histogram;
pub mod history;
pub mod inference;
pub mod mailbox;
pub mod message;
pub mod motion;
pub mod neighbours;
pub mod robot;
pub mod streaming;

pub use controller::{Controller, ControllerConfig, Fault, Status};
pub use hal::{Hal, Led, MotorCommand};
pub use inference::{ActionQ, Actor, Int8Network, WeightStore};
pub use policy_format;
pub use robot::Robot;
