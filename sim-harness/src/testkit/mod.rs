//! Firmware-in-the-loop testing as a product: a scenario builder and assertion helpers for
//! users' own `#[test]`s, the CI gate behind `sim-harness check`, its JUnit report, and
//! tick-by-tick traces.
//!
//! This module owns the test-facing surface of the Kilobot world: [`Scenario`] (world, robots,
//! policy, IR and motor settings, seed), [`RunReport`] (per-step metrics, per-robot traces and
//! the `check_*`/`assert_*` helpers), the gate's thresholds ([`gate`]), the JUnit writer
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
//! The world is built around the firmware's own robot: every robot is a
//! `firmware::Robot<SimHal, SharedImage, ..>` whose logic is the concrete
//! `firmware::Controller`, so a scenario's controller is always a policy image. A
//! user-supplied controller would need a trait in the firmware crate covering what the world
//! and the scoring read today: `on_raw_message(&KiloMessage, distance_mm) -> bool`,
//! `step(now) -> MotorCommand`, `outgoing() -> KiloMessage` with its change flag,
//! `control_steps()`, `action() -> ActionQ` (for the action penalty), `localized()` and
//! `status()`; `World` would then hold robots generic over (or boxed as) that trait. That is a
//! firmware-crate change and is not made here.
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
pub mod report;
pub mod scenario;
pub mod trace;

pub use gate::{parse_step_value, GateReport, Outcome, Threshold};
pub use junit::junit_xml;
pub use report::{Failure, RobotTrace, RunReport, ScenarioSummary, StepRow, Stop, TracePoint};
pub use scenario::{Scenario, ScenarioError};
pub use trace::{Record, RobotSample, Trace, TraceError, TraceHeader, TraceWriter};
