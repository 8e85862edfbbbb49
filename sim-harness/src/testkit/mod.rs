//! Firmware-in-the-loop testing as a product: a scenario builder and assertion helpers for
//! users' own `#[test]`s, the CI gate behind `sim-harness check`, its JUnit report, and
//! tick-by-tick traces.
//!
//! This module owns the test-facing surface of the Kilobot world: [`Scenario`] (world, robots,
//! policy, IR and motor settings, seed), [`RunReport`] (per-step metrics, per-robot traces and
//! the `check_*`/`assert_*` helpers), external firmware on chosen robots ([`HostReplica`] as
//! the reference), the gate's thresholds ([`gate`]), the JUnit writer
//! ([`junit`]) and the trace format ([`trace`]). The world, its physics and the episode loop
//! stay in [`crate::kilobot`]; nothing here re-implements robot logic.
//!
//! # A test
//! ```
//! use sim_harness::testkit::Scenario;
//!
//! // Four robots in a 120 mm box, each running a seeded random graph policy as firmware.
//! let report = Scenario::graph()
//!     .random_policy(&[16], 3)
//!     .in_box(120.0)
//!     .robots(4)
//!     .seed(7)
//!     .run_steps(20)
//!     .expect("the scenario runs");
//! report
//!     .assert_all_running()
//!     .assert_delivered_at_least(10)
//!     .assert_edges_at_least(20, 0);
//! assert_eq!(report.rows.len(), 20);
//! assert_eq!(report.robots.len(), 4);
//! // A failed check says what, how much, the seed, and shows the per-step table:
//! let failure = report.check_edges_at_least(20, 100).unwrap_err();
//! assert!(failure.to_string().contains("edges at step 20 >= 100"));
//! assert!(failure.to_string().contains("seed 7"));
//! ```
//! `cargo run -p sim-harness --example testkit_scenario` runs a longer one and prints its
//! table. Robots can also be placed by hand ([`Scenario::robot_at`], [`Scenario::beacon_at`]),
//! run for a number of ticks ([`Scenario::run_ticks`]) and traced to a file
//! ([`Scenario::trace_file`]).
//!
//! # The controller
//! Every robot of the world is the firmware's own robot, a `firmware::Robot<SimHal,
//! SharedImage, ..>` running the scenario's policy image. Any other controller can run chosen
//! robots through the [`ExternalFirmware`](crate::kilobot::ExternalFirmware) interface (feed
//! receptions, run a main-loop pass, read motors, LED, outgoing message and which receptions
//! it accepted): [`Scenario::external`] takes a factory called on each run's fresh world. The
//! robot's host firmware stays as its shadow; the external one drives the body and the radio,
//! and every output where the two differ is a mismatch in [`RunReport::external`], which
//! [`RunReport::assert_no_external_mismatch`] turns into a readable failure (robot, tick,
//! output, both values, and the step it happened in). [`HostReplica`] is a second host
//! firmware behind that interface, so it always agrees; wrap it to model a difference:
//! ```
//! use sim_harness::kilobot::{ExternalFirmware, ExternalOutput};
//! use sim_harness::testkit::{HostReplica, Scenario};
//! use firmware::message::KiloMessage;
//!
//! let scenario = Scenario::graph()
//!     .random_policy(&[16], 3)
//!     .in_box(150.0)
//!     .robots(3)
//!     .seed(7);
//! // Robot 1 runs a replica of the host firmware: no mismatch.
//! let report = scenario
//!     .clone()
//!     .external(1, |world, robot| Ok(Box::new(HostReplica::for_robot(world, robot)?)))
//!     .run_steps(3)
//!     .expect("the scenario runs");
//! report.assert_no_external_mismatch();
//! assert_eq!(report.external.robots, vec![1]);
//! assert!(report.external.passes > 0);
//!
//! // A firmware whose LED stays off: every pass differs from the host's.
//! struct DarkLed(HostReplica);
//! impl ExternalFirmware for DarkLed {
//!     fn describe(&self) -> String {
//!         "replica with its LED off".into()
//!     }
//!     fn boot_outgoing(&self) -> KiloMessage {
//!         self.0.boot_outgoing()
//!     }
//!     fn pass(&mut self, now: u32, rx: &[(KiloMessage, u16)]) -> Result<ExternalOutput, String> {
//!         let out = self.0.pass(now, rx)?;
//!         Ok(ExternalOutput { led: 0, ..out })
//!     }
//! }
//! let report = scenario
//!     .external(2, |world, robot| Ok(Box::new(DarkLed(HostReplica::for_robot(world, robot)?))))
//!     .run_steps(3)
//!     .expect("the scenario runs");
//! let failure = report.check_no_external_mismatch().unwrap_err().to_string();
//! assert!(failure.contains("robot 2 tick"), "{failure}");
//! assert!(failure.contains("motors and led"), "{failure}");
//! ```
//! With feature `avr` (libsimavr) and the firmware built (`cargo xtask avr-build`),
//! [`Scenario::avr_robots`](Scenario) runs robots as the real AVR binary in simavr:
//! ```ignore
//! Scenario::graph()
//!     .policy(std::fs::read("policy.kpol")?)
//!     .robots(4)
//!     .avr_robots(&[0, 2])
//!     .run_steps(20)?
//!     .assert_no_external_mismatch();
//! ```
//!
//! # The gate
//! `sim-harness check --policy FILE --task T --agents M --episodes N --seed S` with
//! thresholds (`--min-edges-at STEP=N`, repeatable; `--min-return X`;
//! `--max-collisions-per-step Y`; `--min-localized-at-end F`) evaluates exactly as `run` does
//! (same episodes from the same seed) and exits 0 when every threshold holds, 1 with a table of
//! the failures (threshold, measured, margin), 2 on bad input. `--junit FILE` writes the
//! JUnit XML, `--json` prints one object ([`GateReport`]), `--trace FILE` records the run.

pub mod gate;
pub mod junit;
mod layouts;
pub mod replica;
pub mod report;
pub mod scenario;
pub mod trace;

pub use gate::{parse_step_value, GateReport, Outcome, Threshold};
pub use junit::junit_xml;
pub use replica::HostReplica;
pub use report::{Failure, RobotTrace, RunReport, ScenarioSummary, StepRow, Stop, TracePoint};
pub use scenario::{ExternalFactory, Scenario, ScenarioError};
pub use trace::{Record, RobotSample, Trace, TraceError, TraceHeader, TraceWriter};
