//! The CI gate behind `sim-harness check`: thresholds on an evaluation, what each measured,
//! by how much it passed or failed, and the failure table.
//!
//! This module owns the threshold kinds, their parsing and validation, how each is measured on
//! an [`EvalReport`] and its episodes, and the [`GateReport`] the CLI prints (as a table or
//! JSON) and writes as JUnit ([`super::junit`]). It runs nothing itself: the CLI evaluates with
//! `kilobot::evaluate_observed` and hands the figures here.

use crate::kilobot::{EpisodeReport, EvalReport};
use policy_format::TaskKind;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

/// One threshold of a check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    /// Graph: mean edges over episodes at control step `step` at least `edges`.
    MinEdgesAt {
        /// Control step (1-based, at most the episode's steps).
        step: u32,
        /// Least mean edge count.
        edges: f64,
    },
    /// Mean return over episodes at least this.
    MinReturn(f64),
    /// Body-pair contacts started per control step (summed over episodes, divided by
    /// `episodes × episode_steps`) at most this.
    MaxCollisionsPerStep(f64),
    /// Localization: mean fraction of robots localized (the paper's bit) at the end at least
    /// this.
    MinLocalizedAtEnd(f64),
}

/// Parses `STEP=VALUE` (as in `--min-edges-at 150=15`).
pub fn parse_step_value(s: &str) -> Result<(u32, f64), String> {
    let bad = || format!("`{s}` is not STEP=VALUE (e.g. 150=15)");
    let (step, value) = s.split_once('=').ok_or_else(bad)?;
    let step: u32 = step.trim().parse().map_err(|_| bad())?;
    let value: f64 = value.trim().parse().map_err(|_| bad())?;
    if step == 0 || !value.is_finite() {
        return Err(bad());
    }
    Ok((step, value))
}

impl Threshold {
    /// The threshold as its command-line flag, e.g. `min-edges-at 150=15`.
    pub fn label(&self) -> String {
        match self {
            Threshold::MinEdgesAt { step, edges } => format!("min-edges-at {step}={edges}"),
            Threshold::MinReturn(x) => format!("min-return {x}"),
            Threshold::MaxCollisionsPerStep(y) => format!("max-collisions-per-step {y}"),
            Threshold::MinLocalizedAtEnd(f) => format!("min-localized-at-end {f}"),
        }
    }

    /// The limit's value.
    pub fn limit(&self) -> f64 {
        match *self {
            Threshold::MinEdgesAt { edges, .. } => edges,
            Threshold::MinReturn(x) => x,
            Threshold::MaxCollisionsPerStep(y) => y,
            Threshold::MinLocalizedAtEnd(f) => f,
        }
    }

    /// Whether the measured value must be at least (true) or at most (false) the limit.
    pub fn is_minimum(&self) -> bool {
        !matches!(self, Threshold::MaxCollisionsPerStep(_))
    }

    /// Refuses a threshold that cannot be measured on this run (bad input, exit code 2).
    pub fn validate(&self, task: TaskKind, episode_steps: u32) -> Result<(), String> {
        match *self {
            Threshold::MinEdgesAt { .. } if task != TaskKind::Graph => Err(format!(
                "--{} needs the graph task (this is {task:?})",
                self.label()
            )),
            Threshold::MinEdgesAt { step, .. } if step == 0 || step > episode_steps => {
                Err(format!(
                    "--{}: step {step} is outside 1..={episode_steps}",
                    self.label()
                ))
            }
            Threshold::MinLocalizedAtEnd(_) if task != TaskKind::Localization => Err(format!(
                "--{} needs the localization task (this is {task:?})",
                self.label()
            )),
            Threshold::MinLocalizedAtEnd(f) if !(0.0..=1.0).contains(&f) => Err(format!(
                "--{}: {f} is not a fraction in [0, 1]",
                self.label()
            )),
            _ if !self.limit().is_finite() => Err(format!("--{}: not a number", self.label())),
            _ => Ok(()),
        }
    }

    /// The value this threshold measures on a run.
    pub fn measure(&self, report: &EvalReport, episodes: &[EpisodeReport]) -> f64 {
        let n = episodes.len().max(1) as f64;
        match *self {
            Threshold::MinEdgesAt { step, .. } => {
                let idx = step as usize - 1;
                episodes
                    .iter()
                    .map(|e| e.state_at.get(idx).copied().unwrap_or(0.0))
                    .sum::<f64>()
                    / n
            }
            Threshold::MinReturn(_) => report.mean_return,
            Threshold::MaxCollisionsPerStep(_) => {
                let steps = (episodes.len() as f64 * report.episode_steps as f64).max(1.0);
                report.collisions as f64 / steps
            }
            Threshold::MinLocalizedAtEnd(_) => report.localized_fraction_at_end.unwrap_or(0.0),
        }
    }

    /// The episode (0-based, as in the trace) that did worst on what this threshold measures:
    /// fewest edges at the step, lowest return, most contacts, fewest localized at the end.
    pub fn worst_episode(&self, episodes: &[EpisodeReport]) -> Option<usize> {
        let score = |e: &EpisodeReport| match *self {
            Threshold::MinEdgesAt { step, .. } => {
                e.state_at.get(step as usize - 1).copied().unwrap_or(0.0)
            }
            Threshold::MinReturn(_) => e.ret,
            Threshold::MaxCollisionsPerStep(_) => -(e.collisions as f64),
            Threshold::MinLocalizedAtEnd(_) => e.localized_fraction,
        };
        (0..episodes.len()).min_by(|&a, &b| score(&episodes[a]).total_cmp(&score(&episodes[b])))
    }

    /// Measures and judges this threshold.
    pub fn judge(&self, report: &EvalReport, episodes: &[EpisodeReport]) -> Outcome {
        let measured = self.measure(report, episodes);
        let limit = self.limit();
        let margin = if self.is_minimum() {
            measured - limit
        } else {
            limit - measured
        };
        Outcome {
            threshold: self.label(),
            limit,
            measured,
            margin,
            passed: margin >= 0.0,
            at_least: self.is_minimum(),
            worst_episode: self.worst_episode(episodes),
        }
    }
}

/// One threshold's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The threshold as its flag, e.g. `min-edges-at 150=15`.
    pub threshold: String,
    /// The limit.
    pub limit: f64,
    /// What was measured.
    pub measured: f64,
    /// How far inside the limit the measurement is (negative: by how much it failed).
    pub margin: f64,
    /// Whether it held.
    pub passed: bool,
    /// Whether the limit is a minimum (else a maximum).
    pub at_least: bool,
    /// The episode that did worst on it (0-based, the trace's episode index; see
    /// [`Threshold::worst_episode`]).
    pub worst_episode: Option<usize>,
}

impl Outcome {
    /// One line: `min-edges-at 150=15: measured 12.300, needed >= 15 (short by 2.700)`.
    pub fn message(&self) -> String {
        let (cmp, miss) = if self.at_least {
            (">=", "short by")
        } else {
            ("<=", "over by")
        };
        if self.passed {
            format!(
                "{}: measured {:.3}, needed {cmp} {} (margin {:.3})",
                self.threshold, self.measured, self.limit, self.margin
            )
        } else {
            format!(
                "{}: measured {:.3}, needed {cmp} {} ({miss} {:.3})",
                self.threshold, self.measured, self.limit, -self.margin
            )
        }
    }
}

/// A check's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GateReport {
    /// Whether every threshold held.
    pub passed: bool,
    /// Thresholds that failed.
    pub failed: usize,
    /// Each threshold's result, in the order given.
    pub thresholds: Vec<Outcome>,
    /// The evaluation they were measured on.
    pub report: EvalReport,
    /// The trace file of the run, if one was written.
    pub trace: Option<PathBuf>,
}

impl GateReport {
    /// Judges `thresholds` on an evaluation.
    pub fn judge(
        thresholds: &[Threshold],
        report: EvalReport,
        episodes: &[EpisodeReport],
        trace: Option<PathBuf>,
    ) -> Self {
        let outcomes: Vec<Outcome> = thresholds
            .iter()
            .map(|t| t.judge(&report, episodes))
            .collect();
        let failed = outcomes.iter().filter(|o| !o.passed).count();
        GateReport {
            passed: failed == 0,
            failed,
            thresholds: outcomes,
            report,
            trace,
        }
    }

    /// The table of every threshold (`only_failed`: of the failed ones).
    pub fn table(&self, only_failed: bool) -> String {
        let width = self
            .thresholds
            .iter()
            .map(|o| o.threshold.len())
            .max()
            .unwrap_or(0)
            .max("threshold".len());
        let mut out = format!(
            "{:<width$}  {:>12}  {:>12}  {:>12}  result\n",
            "threshold", "limit", "measured", "margin"
        );
        for o in self.thresholds.iter().filter(|o| !only_failed || !o.passed) {
            let cmp = if o.at_least { ">=" } else { "<=" };
            let _ = writeln!(
                out,
                "{:<width$}  {cmp}{:>10.3}  {:>12.3}  {:>+12.3}  {}",
                o.threshold,
                o.limit,
                o.measured,
                o.margin,
                if o.passed { "pass" } else { "FAIL" }
            );
        }
        out
    }

    /// Where to look at a failed check: the trace, and for each failed threshold the command
    /// that replays its worst episode. Empty when every threshold held; without a trace, how
    /// to record one.
    pub fn trace_hints(&self) -> String {
        if self.passed {
            return String::new();
        }
        let Some(path) = &self.trace else {
            return "no trace recorded (rerun with --trace FILE)\n".into();
        };
        let mut out = format!("trace of the run: {}\n", path.display());
        for o in self.thresholds.iter().filter(|o| !o.passed) {
            if let Some(e) = o.worst_episode {
                let _ = writeln!(
                    out,
                    "  {}: worst episode {e}, replay it with `sim-harness render --trace {} --episode {e}`",
                    o.threshold,
                    path.display()
                );
            }
        }
        out
    }

    /// The run in one line: task, robots, episodes, steps, seed.
    pub fn describe(&self) -> String {
        let r = &self.report;
        format!(
            "{:?}, {} robots, {} episodes x {} control steps, seed {}",
            r.task, r.agents, r.episodes, r.episode_steps, r.seed
        )
    }
}
