//! What a [`Scenario`](super::Scenario) run measured, and the assertion helpers tests call on it.
//!
//! This module owns [`RunReport`] (per-step metrics, per-robot traces, the episode's figures),
//! [`Failure`] (a failed check with the seed, the scenario and the per-step table around the
//! step that failed) and the `check_*` / `assert_*` pairs: `check_*` returns the failure,
//! `assert_*` panics with it at the caller's line.

use crate::kilobot::{Boundary, ChannelStats, EpisodeReport, ExternalStats, Pose};
use firmware::{Led, Status};
use policy_format::TaskKind;
use std::fmt::Write as _;
use std::path::PathBuf;

/// How long a scenario ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Until the swarm completed this many control steps (or the tick cap).
    Steps(u32),
    /// This many kilo_ticks.
    Ticks(u32),
}

/// The scenario a report is of (printed with every failure).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioSummary {
    /// Task.
    pub task: TaskKind,
    /// Robots.
    pub robots: usize,
    /// Seed of the world.
    pub seed: u64,
    /// Arena boundary.
    pub boundary: Boundary,
    /// Arena side, mm.
    pub arena_side_mm: f64,
    /// The paper unit in mm.
    pub mm_per_unit: f64,
    /// How long it ran.
    pub stop: Stop,
    /// Robots that ran an external firmware (indices).
    pub external_robots: Vec<usize>,
}

impl core::fmt::Display for ScenarioSummary {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let boundary = self.boundary.name();
        let stop = match self.stop {
            Stop::Steps(n) => format!("{n} control steps"),
            Stop::Ticks(n) => format!("{n} ticks"),
        };
        write!(
            f,
            "{:?} task, {} robots, {boundary} {:.0} mm (1 u = {:.2} mm), {stop}, seed {}",
            self.task, self.robots, self.arena_side_mm, self.mm_per_unit, self.seed
        )?;
        if !self.external_robots.is_empty() {
            write!(
                f,
                ", external firmware on robots {:?}",
                self.external_robots
            )?;
        }
        Ok(())
    }
}

/// The swarm at the moment it completed a control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRow {
    /// The step (1-based).
    pub step: u32,
    /// The tick it completed at.
    pub tick: u32,
    /// Pairs in the paper's edge band `[1.5, 3]` u.
    pub edges: usize,
    /// Robots with the paper's localization bit set.
    pub localized: usize,
    /// Robots whose firmware latched "target found".
    pub firmware_localized: usize,
    /// Body-pair contacts started so far.
    pub collisions: u64,
    /// Wall contacts started so far.
    pub wall_contacts: u64,
    /// Message counters so far.
    pub messages: ChannelStats,
}

/// One robot at one sampled tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TracePoint {
    /// The tick (after its physics; 0 is the start).
    pub tick: u32,
    /// Body pose.
    pub pose: Pose,
    /// Motor duties the firmware set.
    pub motors: (u8, u8),
    /// LED the firmware set.
    pub led: Led,
    /// Control steps the firmware has run.
    pub control_steps: u32,
}

/// One robot's trace.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotTrace {
    /// Firmware id (`index + 1`).
    pub id: u16,
    /// Samples, every `sample_every` ticks and at tick 0.
    pub points: Vec<TracePoint>,
}

/// What a scenario run measured.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The scenario.
    pub summary: ScenarioSummary,
    /// One row per completed swarm control step (`rows[t - 1]` is step `t`).
    pub rows: Vec<StepRow>,
    /// The episode's figures: return (over the steps run), counters, ticks.
    pub episode: EpisodeReport,
    /// Per-robot traces.
    pub robots: Vec<RobotTrace>,
    /// Each robot's firmware status at the end.
    pub status: Vec<Status>,
    /// The trace file written, if one was asked for.
    pub trace_file: Option<PathBuf>,
    /// How the external robots did ([`Scenario::external`](super::Scenario::external)):
    /// passes, receptions, mismatches with their host shadows (the first few in full) and the
    /// first error. Empty without external robots.
    pub external: ExternalStats,
}

/// A failed check: what was asserted, what was measured, and the run it was measured on.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// The assertion, e.g. `edges at step 150 >= 15`.
    pub assertion: String,
    /// What was measured, e.g. `9 (short by 6)`.
    pub measured: String,
    /// The scenario, its seed and the per-step table.
    pub context: String,
}

impl core::fmt::Display for Failure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "check failed: {}\n  measured: {}\n{}",
            self.assertion, self.measured, self.context
        )
    }
}

impl std::error::Error for Failure {}

/// Mismatches listed in a failure at most.
const SHOWN_MISMATCHES: usize = 5;
/// Rows shown in a failure's table at most (plus the rows around the step asserted on).
const TABLE_ROWS: usize = 16;

impl RunReport {
    /// Control steps the swarm completed.
    pub fn steps_completed(&self) -> u32 {
        self.rows.len() as u32
    }

    /// The row of control step `step` (1-based).
    pub fn row(&self, step: u32) -> Option<&StepRow> {
        step.checked_sub(1).and_then(|i| self.rows.get(i as usize))
    }

    /// Edges at control step `step`.
    pub fn edges_at(&self, step: u32) -> Option<usize> {
        self.row(step).map(|r| r.edges)
    }

    /// Robots localized (paper bit) at control step `step`.
    pub fn localized_at(&self, step: u32) -> Option<usize> {
        self.row(step).map(|r| r.localized)
    }

    /// Message counters at the end.
    pub fn messages(&self) -> ChannelStats {
        self.episode.messages
    }

    /// The per-step table: every row when there are few, else evenly spaced rows, the rows
    /// within 2 of `mark` and the last one; `mark`'s row is flagged with `>`.
    pub fn table(&self, mark: Option<u32>) -> String {
        let n = self.rows.len();
        let every = n.div_ceil(TABLE_ROWS).max(1);
        let near = |s: u32| mark.is_some_and(|m| s.abs_diff(m) <= 2);
        let mut out = String::from(
            "     step   tick  edges  localized  fw-loc  collisions  walls    sent  delivered    lost  corrupted\n",
        );
        let mut last_shown = 0;
        for (i, r) in self.rows.iter().enumerate() {
            if !(i % every == 0 || i + 1 == n || near(r.step)) {
                continue;
            }
            if i > last_shown + 1 {
                out.push_str("      ...\n");
            }
            last_shown = i;
            let m = &r.messages;
            let flag = if mark == Some(r.step) { ">" } else { " " };
            let _ = writeln!(
                out,
                "  {flag}{:>6} {:>6} {:>6} {:>10} {:>7} {:>11} {:>6} {:>7} {:>10} {:>7} {:>10}",
                r.step,
                r.tick,
                r.edges,
                r.localized,
                r.firmware_localized,
                r.collisions,
                r.wall_contacts,
                m.sent,
                m.delivered,
                m.lost,
                m.corrupted
            );
        }
        out
    }

    fn failure(&self, assertion: String, measured: String, mark: Option<u32>) -> Failure {
        let trace = self
            .trace_file
            .as_ref()
            .map(|p| {
                format!(
                    "  trace: {} (replay: sim-harness render --trace {})\n",
                    p.display(),
                    p.display()
                )
            })
            .unwrap_or_default();
        Failure {
            assertion,
            measured,
            context: format!(
                "  scenario: {}\n  seed {} ({} control steps completed)\n{trace}{}",
                self.summary,
                self.summary.seed,
                self.rows.len(),
                self.table(mark)
            ),
        }
    }

    fn step_row(&self, what: &str, step: u32) -> Result<&StepRow, Failure> {
        self.row(step).ok_or_else(|| {
            self.failure(
                format!("{what} at step {step}"),
                format!(
                    "step {step} was never reached ({} steps completed)",
                    self.rows.len()
                ),
                None,
            )
        })
    }

    /// At control step `step` the swarm had at least `n` edges.
    pub fn check_edges_at_least(&self, step: u32, n: usize) -> Result<(), Failure> {
        let row = self.step_row("edges", step)?;
        if row.edges >= n {
            return Ok(());
        }
        Err(self.failure(
            format!("edges at step {step} >= {n}"),
            format!("{} (short by {})", row.edges, n - row.edges),
            Some(step),
        ))
    }

    /// At control step `step` at least `n` robots were localized (the paper's bit).
    pub fn check_localized_at_least(&self, step: u32, n: usize) -> Result<(), Failure> {
        let row = self.step_row("localized robots", step)?;
        if row.localized >= n {
            return Ok(());
        }
        Err(self.failure(
            format!("localized robots at step {step} >= {n}"),
            format!("{} (short by {})", row.localized, n - row.localized),
            Some(step),
        ))
    }

    /// At most `n` body-pair contacts started over the run.
    pub fn check_collisions_at_most(&self, n: u64) -> Result<(), Failure> {
        let c = self.episode.collisions;
        if c <= n {
            return Ok(());
        }
        let first = self.rows.iter().find(|r| r.collisions > n).map(|r| r.step);
        Err(self.failure(
            format!("collisions <= {n}"),
            format!(
                "{c} (over by {}; first exceeded at step {})",
                c - n,
                first.map_or("-".into(), |s| s.to_string())
            ),
            first,
        ))
    }

    /// At least `n` receptions were accepted by the firmware.
    pub fn check_delivered_at_least(&self, n: u64) -> Result<(), Failure> {
        let d = self.episode.messages.delivered;
        if d >= n {
            return Ok(());
        }
        Err(self.failure(
            format!("messages delivered >= {n}"),
            format!("{d} (short by {})", n - d),
            None,
        ))
    }

    /// At most a fraction `f` of receptions in range were lost by the channel.
    pub fn check_lost_fraction_at_most(&self, f: f64) -> Result<(), Failure> {
        let m = &self.episode.messages;
        let lost = m.lost as f64 / m.receptions.max(1) as f64;
        if lost <= f {
            return Ok(());
        }
        Err(self.failure(
            format!("lost fraction <= {f}"),
            format!("{lost:.4} ({} of {} receptions)", m.lost, m.receptions),
            None,
        ))
    }

    /// The return (over the steps run) is at least `x`.
    pub fn check_return_at_least(&self, x: f64) -> Result<(), Failure> {
        let r = self.episode.ret;
        if r >= x {
            return Ok(());
        }
        Err(self.failure(
            format!("return >= {x}"),
            format!("{r:.3} (short by {:.3})", x - r),
            None,
        ))
    }

    /// Every robot's firmware is running its policy (none faulted).
    pub fn check_all_running(&self) -> Result<(), Failure> {
        let faulted: Vec<String> = self
            .status
            .iter()
            .enumerate()
            .filter(|(_, s)| **s != Status::Running)
            .map(|(i, s)| format!("robot {}: {s:?}", i + 1))
            .collect();
        if faulted.is_empty() {
            return Ok(());
        }
        Err(self.failure("every robot running".into(), faulted.join("; "), None))
    }

    /// Every external robot's outputs equalled its host shadow's on every pass, and none
    /// reported an error. Fails too when no robot ran external firmware (nothing was
    /// compared). The failure lists the first mismatches (robot, tick, output, host and
    /// external values) and flags the step during which the first one happened.
    pub fn check_no_external_mismatch(&self) -> Result<(), Failure> {
        let x = &self.external;
        let what = "external firmware matches the host firmware".to_string();
        if x.robots.is_empty() {
            return Err(self.failure(
                what,
                "no robot ran external firmware (add Scenario::external)".into(),
                None,
            ));
        }
        if x.mismatch_count == 0 && x.error.is_none() {
            return Ok(());
        }
        let mut measured = format!(
            "{} mismatches over {} passes of robots {:?}",
            x.mismatch_count, x.passes, x.robots
        );
        if let Some(e) = &x.error {
            let _ = write!(measured, "; error: {e}");
        }
        for m in x.mismatches.iter().take(SHOWN_MISMATCHES) {
            let _ = write!(
                measured,
                "\n    robot {} tick {}: {}: host {} external {}",
                m.robot, m.tick, m.field, m.host, m.external
            );
        }
        if x.mismatches.len() > SHOWN_MISMATCHES {
            let _ = write!(measured, "\n    ...");
        }
        // The step the first mismatch happened in: the first row completed at or after it.
        let mark = x
            .mismatches
            .first()
            .and_then(|m| self.rows.iter().find(|r| r.tick >= m.tick))
            .map(|r| r.step);
        Err(self.failure(what, measured, mark))
    }

    /// [`check_no_external_mismatch`](Self::check_no_external_mismatch), panicking with the
    /// failure.
    #[track_caller]
    pub fn assert_no_external_mismatch(&self) -> &Self {
        fail(self.check_no_external_mismatch());
        self
    }

    /// [`check_edges_at_least`](Self::check_edges_at_least), panicking with the failure.
    #[track_caller]
    pub fn assert_edges_at_least(&self, step: u32, n: usize) -> &Self {
        fail(self.check_edges_at_least(step, n));
        self
    }

    /// [`check_localized_at_least`](Self::check_localized_at_least), panicking with the failure.
    #[track_caller]
    pub fn assert_localized_at_least(&self, step: u32, n: usize) -> &Self {
        fail(self.check_localized_at_least(step, n));
        self
    }

    /// [`check_collisions_at_most`](Self::check_collisions_at_most), panicking with the failure.
    #[track_caller]
    pub fn assert_collisions_at_most(&self, n: u64) -> &Self {
        fail(self.check_collisions_at_most(n));
        self
    }

    /// [`check_delivered_at_least`](Self::check_delivered_at_least), panicking with the failure.
    #[track_caller]
    pub fn assert_delivered_at_least(&self, n: u64) -> &Self {
        fail(self.check_delivered_at_least(n));
        self
    }

    /// [`check_lost_fraction_at_most`](Self::check_lost_fraction_at_most), panicking with the
    /// failure.
    #[track_caller]
    pub fn assert_lost_fraction_at_most(&self, f: f64) -> &Self {
        fail(self.check_lost_fraction_at_most(f));
        self
    }

    /// [`check_return_at_least`](Self::check_return_at_least), panicking with the failure.
    #[track_caller]
    pub fn assert_return_at_least(&self, x: f64) -> &Self {
        fail(self.check_return_at_least(x));
        self
    }

    /// [`check_all_running`](Self::check_all_running), panicking with the failure.
    #[track_caller]
    pub fn assert_all_running(&self) -> &Self {
        fail(self.check_all_running());
        self
    }
}

#[track_caller]
fn fail(result: Result<(), Failure>) {
    if let Err(f) = result {
        panic!("{f}");
    }
}
