//! What an export reports: the image, the calibration, float-vs-int8 action errors, returns
//! in both worlds and the export's goals, as JSON (`<stem>.report.json`, `export --json`) and
//! as a table for people (`ExportOutcome::table`, in `table.rs`).

use super::inspect::ImageSummary;
use super::{ExportFiles, ExportOptions};
use crate::train::config::{Task, TrainConfig};
use crate::train::metrics::EvalSummary;
use serde::Serialize;
use sim_harness::kilobot::{Boundary, EvalReport as KilobotReport};
use sim_harness::paper::EvalReport;
use std::collections::BTreeMap;

/// The int8 return must be at least this fraction of the float return (paper world).
pub const INT8_GOAL: f64 = 0.98;
/// The firmware's Kilobot-world return must be at least this fraction of the float
/// paper-world return.
pub const KILOBOT_GOAL: f64 = 0.95;

/// Absolute error of one action component, and as a percentage of its range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComponentError {
    /// The component's range (`r_max` for `a_r`, `2 φ_max` for `a_φ`).
    pub range: f64,
    /// Mean absolute error.
    pub mean_abs: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// `100 · mean_abs / range`.
    pub mean_pct_of_range: f64,
    /// `100 · max_abs / range`.
    pub max_pct_of_range: f64,
}

impl ComponentError {
    /// From per-history absolute errors.
    pub fn new(errors: &[f64], range: f64) -> Self {
        let mean_abs = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        let max_abs = errors.iter().copied().fold(0.0, f64::max);
        ComponentError {
            range,
            mean_abs,
            max_abs,
            mean_pct_of_range: 100.0 * mean_abs / range,
            max_pct_of_range: 100.0 * max_abs / range,
        }
    }
}

/// Float (clamped to the bounds) vs int8 actions on held-out histories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionError {
    /// Histories compared (a sample of the held-out episodes' control steps).
    pub histories: usize,
    /// Forward step.
    pub a_r: ComponentError,
    /// Turn.
    pub a_phi: ComponentError,
}

/// Float vs int8 on the same paper-world episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperWorldFigures {
    /// Episodes (world streams `0..episodes` of `seed`).
    pub episodes: usize,
    /// Seed.
    pub seed: u64,
    /// Steps per episode.
    pub horizon: usize,
    /// The float actor.
    pub float: EvalSummary,
    /// The int8 image through `firmware::inference::forward`.
    pub int8: EvalSummary,
    /// `int8.mean_return / float.mean_return` (absent when the float return is not positive).
    pub int8_to_float: Option<f64>,
    /// Mean over episodes of (int8 return − float return), the same episode each time.
    pub int8_minus_float: f64,
    /// Standard error of that mean (the episodes' paired differences): how much of the gap
    /// is noise.
    pub paired_standard_error: f64,
}

/// Mean and standard error of the per-episode differences `b − a`.
pub(crate) fn paired(a: &[f64], b: &[f64]) -> (f64, f64) {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    let n = d.len().max(1) as f64;
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, (var / n).sqrt())
}

/// The image as firmware in the Kilobot world.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KilobotFigures {
    /// Episodes.
    pub episodes: usize,
    /// Seed (`sim-harness run --seed`).
    pub seed: u64,
    /// Control steps per episode.
    pub episode_steps: u32,
    /// Mean return (the paper's reward, world units).
    pub mean_return: f64,
    /// Its standard deviation over episodes.
    pub std_return: f64,
    /// Graph: mean edges at control steps 50, 150, 350, 500.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edges_per_step_at: Option<BTreeMap<String, f64>>,
    /// Mean simulated seconds at which the swarm completed those control steps.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub seconds_at_step: BTreeMap<String, f64>,
    /// Graph: mean edges at 50, 150, 350, 500 s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edges_at_seconds: Option<BTreeMap<String, f64>>,
    /// Localization: mean fraction localized at the end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized_fraction_at_end: Option<f64>,
    /// Simulated seconds per episode.
    pub mean_episode_seconds: f64,
    /// Episodes the tick cap ended.
    pub truncated_episodes: usize,
    /// Body contacts started, all episodes.
    pub collisions: u64,
    /// Walls or torus.
    pub boundary: Boundary,
    /// Arena side, mm.
    pub arena_side_mm: f64,
    /// mm per world unit.
    pub mm_per_unit: f64,
    /// `mean_return / float paper-world mean return` (absent when that is not positive).
    pub to_float_paper: Option<f64>,
    /// The float checkpoint in the int8 network's place, same episodes: `(mean, σ)` of the
    /// return (absent where only the firmware ran, e.g. the robot-stage selection).
    pub float_return: Option<(f64, f64)>,
    /// `mean_return / float_return.0`: what int8 inference alone costs on the robot.
    pub to_float_kilobot: Option<f64>,
}

impl KilobotFigures {
    /// From the harness's report (the ratio is filled in by [`ExportFigures::new`]).
    pub fn from_report(r: &KilobotReport) -> Self {
        KilobotFigures {
            episodes: r.episodes,
            seed: r.seed,
            episode_steps: r.episode_steps,
            mean_return: r.mean_return,
            std_return: r.std_return,
            edges_per_step_at: r.edges_per_step_at.clone(),
            seconds_at_step: r.seconds_at_step.clone(),
            edges_at_seconds: r.edges_at_seconds.clone(),
            localized_fraction_at_end: r.localized_fraction_at_end,
            mean_episode_seconds: r.mean_episode_seconds,
            truncated_episodes: r.truncated_episodes,
            collisions: r.collisions,
            boundary: r.boundary,
            arena_side_mm: r.arena_side_mm,
            mm_per_unit: r.mm_per_unit,
            to_float_paper: None,
            float_return: None,
            to_float_kilobot: None,
        }
    }
}

/// One of the export's goals, checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Goal {
    /// What is required.
    pub name: String,
    /// The required fraction.
    pub at_least: f64,
    /// The measured ratio (absent when the reference return is not positive).
    pub measured: Option<f64>,
    /// Whether it holds: `value >= reference - (1 - at_least)·|reference|`.
    pub pass: bool,
}

impl Goal {
    fn check(name: &str, at_least: f64, value: f64, reference: f64) -> Self {
        Goal {
            name: name.into(),
            at_least,
            measured: ratio(value, reference),
            pass: value >= reference - (1.0 - at_least) * reference.abs(),
        }
    }
}

/// `value / reference`, absent unless the reference is positive.
pub(crate) fn ratio(value: f64, reference: f64) -> Option<f64> {
    (reference > 0.0).then(|| value / reference)
}

/// The calibration an export used: what [`ExportFigures::new`] records.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationChoice {
    /// Episodes of the chosen calibration.
    pub episodes: usize,
    /// Their seed.
    pub seed: u64,
    /// Histories its ranges were recorded on.
    pub histories: usize,
    /// Whether the biases were corrected on them.
    pub bias_correction: bool,
    /// Every candidate tried (empty without a search).
    pub search: Vec<CalibrationTrial>,
}

/// One candidate of the calibration search.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationTrial {
    /// Calibration episodes.
    pub calibration_episodes: usize,
    /// Whether the int8 biases were corrected on them.
    pub bias_correction: bool,
    /// The image's mean int8 return on the validation episodes.
    pub validation_int8_return: f64,
}

/// Every figure of an export.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportFigures {
    /// Task.
    pub task: Task,
    /// Agents in both worlds.
    pub agents: usize,
    /// The export's seed.
    pub seed: u64,
    /// Calibration episodes (of the chosen candidate when there was a search).
    pub calibration_episodes: usize,
    /// The calibration search: every candidate's int8 return on the validation episodes
    /// (empty when one calibration was asked for).
    pub calibration_search: Vec<CalibrationTrial>,
    /// Their seed (`seed ^ CALIBRATION_SALT`).
    pub calibration_seed: u64,
    /// Histories the activation ranges were recorded on.
    pub calibration_histories: usize,
    /// Whether the int8 biases were corrected on those histories.
    pub bias_correction: bool,
    /// Float vs int8 actions on held-out histories.
    pub action_error: ActionError,
    /// Float vs int8 returns in the paper world.
    pub paper_world: PaperWorldFigures,
    /// The firmware in the Kilobot world (absent with `--kilobot-episodes 0`).
    pub kilobot_world: Option<KilobotFigures>,
    /// The export's goals: int8 against float in the paper world, firmware in the Kilobot
    /// world against float in the paper world.
    pub goals: Vec<Goal>,
}

impl ExportFigures {
    /// Assembles the figures and checks the goals.
    pub fn new(
        cfg: &TrainConfig,
        agents: usize,
        opts: &ExportOptions,
        calibration: CalibrationChoice,
        action_error: ActionError,
        (float, int8): (&EvalReport, &EvalReport),
        mut kilobot: Option<KilobotFigures>,
    ) -> Self {
        let (int8_minus_float, paired_standard_error) = paired(&float.returns, &int8.returns);
        let float = EvalSummary::from_report(cfg.task, float);
        let int8 = EvalSummary::from_report(cfg.task, int8);
        let reference = float.mean_return;
        let mut goals = vec![Goal::check(
            "int8 return >= 98 % of float return (paper world)",
            INT8_GOAL,
            int8.mean_return,
            reference,
        )];
        if let Some(k) = &mut kilobot {
            k.to_float_paper = ratio(k.mean_return, reference);
            goals.push(Goal::check(
                "firmware return in the Kilobot world >= 95 % of float paper-world return",
                KILOBOT_GOAL,
                k.mean_return,
                reference,
            ));
        }
        ExportFigures {
            task: cfg.task,
            agents,
            seed: opts.seed,
            calibration_episodes: calibration.episodes,
            calibration_search: calibration.search,
            calibration_seed: calibration.seed,
            calibration_histories: calibration.histories,
            bias_correction: calibration.bias_correction,
            action_error,
            paper_world: PaperWorldFigures {
                episodes: opts.eval_episodes,
                seed: opts.seed,
                horizon: cfg.horizon,
                int8_to_float: ratio(int8.mean_return, reference),
                int8_minus_float,
                paired_standard_error,
                float,
                int8,
            },
            kilobot_world: kilobot,
            goals,
        }
    }
}

/// What `export` prints and writes to `<stem>.report.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportOutcome {
    /// The files written.
    pub files: ExportFiles,
    /// The image (what `inspect` prints).
    pub image: ImageSummary,
    /// The measurements and goals.
    pub figures: ExportFigures,
}

impl ExportOutcome {
    /// Whether every goal holds.
    pub fn goals_met(&self) -> bool {
        self.figures.goals.iter().all(|g| g.pass)
    }
}
