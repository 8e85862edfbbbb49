//! The off-world grid of the robustness report: each policy image as int8 firmware in the
//! Kilobot world, in every arena (walled box, torus, open table) crossed with robots whose
//! actual turn and forward rates are not the 45°/s and 10 mm/s the firmware's schedule
//! assumes, beside two baselines in the network's place on the same episodes: robots that
//! stand still, and robots that act at random.
//!
//! Every cell runs the same episode seeds, so cells differ by the arena and the rates alone.
//! The figure is the task's count at control step 150 (edges; the localized fraction) and
//! at the end.

use crate::export::measure::StepBar;
use crate::train::config::Task;
use indicatif::ProgressBar;
use serde::Serialize;
use sim_harness::kilobot::eval::REPORT_SECONDS;
use sim_harness::kilobot::{evaluate_acting, Acting, Baseline, Boundary, EpisodeReport};
use sim_harness::kilobot::{EvalReport, KilobotConfig, TICKS_PER_SECOND};

/// The control step the grid reports at (the paper's 8-agent figure is at t = 150 too).
pub const REPORT_STEP: usize = 150;

/// The arenas, in column order.
pub const ARENAS: [Boundary; 3] = [Boundary::Walls, Boundary::Torus, Boundary::Open];

/// One row's robots: their actual rates, and whether their firmware knows them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rates {
    /// Actual turn rate, °/s.
    pub turn_deg_s: f64,
    /// Actual forward speed, mm/s.
    pub forward_mm_s: f64,
    /// Each robot's EEPROM holds its rates and the schedule uses them.
    pub stored: bool,
    /// Each robot measured its own turn rate first (`firmware::calibration`) and the
    /// schedule uses what it measured.
    pub self_calibrated: bool,
}

impl Rates {
    /// The nominal robot (what the schedule assumes).
    pub const NOMINAL: Rates = Rates {
        turn_deg_s: 45.0,
        forward_mm_s: 10.0,
        stored: false,
        self_calibrated: false,
    };

    /// A short label: `turn 13 °/s, forward 10 mm/s` (`, stored`; `, self-calibrated`).
    pub fn label(&self) -> String {
        format!(
            "turn {:.0} °/s, forward {:.0} mm/s{}{}",
            self.turn_deg_s,
            self.forward_mm_s,
            if self.stored { ", stored" } else { "" },
            if self.self_calibrated {
                ", self-calibrated"
            } else {
                ""
            }
        )
    }

    /// `base` with every robot at these rates (the per-robot spread still on top); the
    /// nominal rates leave `base` as it is.
    pub fn apply(&self, mut base: KilobotConfig) -> KilobotConfig {
        let m = &mut base.motors;
        if self.turn_deg_s != m.turn_rate_deg_s {
            m.turn_rate_range_deg_s = Some((self.turn_deg_s, self.turn_deg_s));
        }
        if self.forward_mm_s != m.forward_speed_mm_s {
            m.forward_speed_range_mm_s = Some((self.forward_mm_s, self.forward_mm_s));
        }
        m.rates_stored = self.stored;
        m.self_calibrated = self.self_calibrated;
        base
    }
}

/// The grid's rows: the nominal robot, slower turning (25 and 13 °/s), slower and faster
/// driving (5 and 12 mm/s), and the 13 °/s robot whose firmware knows its rate: stored, or
/// measured by the robot itself.
pub fn rate_rows() -> Vec<Rates> {
    let at = |turn_deg_s, forward_mm_s, stored| Rates {
        turn_deg_s,
        forward_mm_s,
        stored,
        self_calibrated: false,
    };
    vec![
        Rates::NOMINAL,
        at(25.0, 10.0, false),
        at(13.0, 10.0, false),
        at(45.0, 5.0, false),
        at(45.0, 12.0, false),
        at(13.0, 10.0, true),
        Rates {
            self_calibrated: true,
            ..at(13.0, 10.0, false)
        },
    ]
}

/// What one actor scored in one cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    /// Mean count at [`REPORT_STEP`] (edges, or the localized fraction).
    pub at_150: f64,
    /// Its standard deviation over episodes.
    pub std_150: f64,
    /// Mean simulated seconds the swarm took to [`REPORT_STEP`] (a control step lasts 1.8 s
    /// at 45 °/s and 4.4 s at 13 °/s).
    pub seconds_150: f64,
    /// Mean count when the clock reached 150 s (episodes ended before it count their end).
    pub at_150_s: f64,
    /// Mean count at the last control step.
    pub at_end: f64,
    /// Mean return.
    pub mean_return: f64,
}

/// One cell: the policy and the two baselines on the same episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cell {
    /// The arena.
    pub arena: Boundary,
    /// The policy as firmware.
    pub policy: Score,
    /// Robots that stand still.
    pub still: Score,
    /// Robots that act at random.
    pub random: Score,
}

/// One row: a rate setting in every arena.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridRow {
    /// The robots' rates.
    pub rates: Rates,
    /// One cell per arena of [`ARENAS`].
    pub cells: Vec<Cell>,
}

/// The grid's runs: firmware, still and random in each of the rows × arenas.
pub fn actors_per_image() -> u64 {
    3 * (rate_rows().len() * ARENAS.len()) as u64
}

/// The count at step `step` (1-based) of an episode (the last one it has, if shorter), per
/// robot for localization.
fn count_at(task: Task, e: &EpisodeReport, step: usize, agents: usize) -> f64 {
    let v = e
        .state_at
        .get(step.saturating_sub(1))
        .or(e.state_at.last())
        .copied()
        .unwrap_or(0.0);
    match task {
        Task::Graph => v,
        Task::Localization => v / agents.max(1) as f64,
    }
}

/// Summarises episodes into a [`Score`].
pub fn score(task: Task, r: &EvalReport, episodes: &[EpisodeReport], agents: usize) -> Score {
    let n = episodes.len().max(1) as f64;
    let at: Vec<f64> = episodes
        .iter()
        .map(|e| count_at(task, e, REPORT_STEP, agents))
        .collect();
    let mean = at.iter().sum::<f64>() / n;
    let var = at.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let ticks = |e: &EpisodeReport| {
        let t = e.tick_at.get(REPORT_STEP - 1).or(e.tick_at.last());
        t.copied().unwrap_or(0) as f64
    };
    // The world records the state at each of REPORT_SECONDS; the grid reads the 150 s one.
    let slot = REPORT_SECONDS
        .iter()
        .position(|&s| s as usize == REPORT_STEP);
    let at_seconds = |e: &EpisodeReport| match slot.and_then(|i| e.state_at_seconds[i]) {
        Some(v) if task == Task::Localization => v / agents.max(1) as f64,
        Some(v) => v,
        None => count_at(task, e, usize::MAX, agents),
    };
    Score {
        at_150: mean,
        std_150: var.sqrt(),
        seconds_150: episodes.iter().map(ticks).sum::<f64>() / n / TICKS_PER_SECOND,
        at_150_s: episodes.iter().map(at_seconds).sum::<f64>() / n,
        at_end: episodes
            .iter()
            .map(|e| count_at(task, e, usize::MAX, agents))
            .sum::<f64>()
            / n,
        mean_return: r.mean_return,
    }
}

/// Runs the grid for one image (`bytes`, for `task` on `agents` robots): `episodes` Kilobot
/// episodes per actor and cell from `seed`, each from `base` (its horizon kept).
pub fn evaluate_grid(
    bytes: &[u8],
    task: Task,
    base: KilobotConfig,
    (agents, episodes, seed): (usize, usize, u64),
    bar: &ProgressBar,
) -> anyhow::Result<Vec<GridRow>> {
    let mut rows = Vec::new();
    for rates in rate_rows() {
        let mut cells = Vec::new();
        for arena in ARENAS {
            let mut config = rates.apply(base);
            config.arena.boundary = arena;
            let run = |acting| -> anyhow::Result<Score> {
                let run = (agents, episodes, seed);
                let (r, e) =
                    evaluate_acting(bytes, acting, &config, task.kind(), run, &mut StepBar(bar))
                        .map_err(|e| anyhow::anyhow!("Kilobot world ({}): {e}", arena.name()))?;
                Ok(score(task, &r, &e, agents))
            };
            cells.push(Cell {
                arena,
                policy: run(Acting::Firmware)?,
                still: run(Acting::Baseline(Baseline::Still))?,
                random: run(Acting::Baseline(Baseline::Random))?,
            });
        }
        rows.push(GridRow { rates, cells });
    }
    Ok(rows)
}

/// A count as the grid prints it: edges with one decimal, a localized fraction in %.
fn count(task: Task, v: f64) -> String {
    match task {
        Task::Graph => format!("{v:.1}"),
        Task::Localization => format!("{:.0} %", 100.0 * v),
    }
}

/// `part` as a percentage of `whole` (`—` when `whole` is 0).
fn percent(part: f64, whole: f64) -> String {
    if whole.abs() < 1e-12 {
        "—".into()
    } else {
        format!("{:.0} %", 100.0 * part / whole)
    }
}

/// The grid as a Markdown table: per row and arena, the policy's count at t = 150 with the
/// still and random baselines' beside it; then the open arena's figure as a share of the
/// box's, and the box figure as a share of the nominal robot's.
pub fn markdown(task: Task, grid: &[GridRow]) -> String {
    let nominal_box = grid
        .first()
        .and_then(|r| r.cells.first())
        .map_or(0.0, |c| c.policy.at_150);
    let rows: Vec<Vec<String>> = grid
        .iter()
        .map(|row| {
            let mut v = vec![row.rates.label()];
            for c in &row.cells {
                v.push(format!(
                    "{} ± {} at {:.0} s; {} at 150 s (still {}, random {})",
                    count(task, c.policy.at_150),
                    count(task, c.policy.std_150),
                    c.policy.seconds_150,
                    count(task, c.policy.at_150_s),
                    count(task, c.still.at_150),
                    count(task, c.random.at_150)
                ));
            }
            let at = |b: Boundary| {
                row.cells
                    .iter()
                    .find(|c| c.arena == b)
                    .map_or(0.0, |c| c.policy.at_150)
            };
            v.push(percent(at(Boundary::Open), at(Boundary::Walls)));
            v.push(percent(at(Boundary::Walls), nominal_box));
            v
        })
        .collect();
    let mut header = vec!["robots".to_string()];
    header.extend(
        ARENAS
            .iter()
            .map(|a| format!("{} at t = {REPORT_STEP}", a.name())),
    );
    header.push("open of box".into());
    header.push("box of nominal".into());
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    super::markdown::table(&header, &rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_rows_change_only_the_rates_and_the_nominal_row_nothing() {
        let base = KilobotConfig::default();
        let rows = rate_rows();
        assert_eq!(rows[0].apply(base), base);
        for r in &rows[1..] {
            let c = r.apply(base);
            assert_ne!(c.motors, base.motors, "{}", r.label());
            assert_eq!((c.channel, c.arena), (base.channel, base.arena));
        }
        let slow = rows.iter().find(|r| r.turn_deg_s == 13.0 && !r.stored);
        let c = slow.unwrap().apply(base);
        assert_eq!(c.motors.turn_rate_range_deg_s, Some((13.0, 13.0)));
        assert_eq!(c.motors.forward_speed_range_mm_s, None);
        assert!(!c.motors.rates_stored);
        assert!(rows.iter().any(|r| r.stored));
        let measured = rows.iter().find(|r| r.self_calibrated).unwrap().apply(base);
        assert!(measured.motors.self_calibrated && !measured.motors.rates_stored);
        assert_eq!(measured.motors.turn_rate_range_deg_s, Some((13.0, 13.0)));
    }

    #[test]
    fn a_score_carries_the_seconds_to_its_step_and_the_count_at_150_seconds() {
        // One episode of 200 steps, each 62 ticks (2 s), its state the step number; the
        // count at 150 s is whatever the world recorded then.
        let episode = EpisodeReport {
            ret: 0.0,
            state_at: (1..=200).map(f64::from).collect(),
            tick_at: (1..=200).map(|k| 62 * k).collect(),
            state_at_seconds: [Some(25.0), Some(75.0), None, None],
            action_norm_sum: 0.0,
            localized_fraction: 0.0,
            firmware_localized_fraction: 0.0,
            ticks: 62 * 200,
            truncated: false,
            messages: Default::default(),
            collisions: 0,
            wall_contacts: 0,
            max_overlap_mm: 0.0,
        };
        let cfg = KilobotConfig::default();
        let image =
            sim_harness::kilobot::random_policy_image(policy_format::TaskKind::Graph, &[8], 1)
                .unwrap();
        let (report, _) = sim_harness::kilobot::evaluate_acting(
            &image,
            Acting::Firmware,
            &KilobotConfig {
                episode_steps: 2,
                ..cfg
            },
            policy_format::TaskKind::Graph,
            (2, 1, 0),
            &mut (),
        )
        .unwrap();
        let s = score(Task::Graph, &report, &[episode], 4);
        assert_eq!(s.at_150, 150.0);
        assert!((s.seconds_150 - 300.0).abs() < 1e-9, "{}", s.seconds_150);
        assert_eq!(s.at_150_s, 75.0);
    }
}
