//! What an evaluation reports: one episode's figures ([`EpisodeReport`]) and the summary of
//! a run ([`EvalReport`], what `sim-harness run --json` prints), and how episodes are summed
//! into it.

use super::channel::ChannelStats;
use super::config::{Boundary, KilobotConfig, TICKS_PER_SECOND};
use super::eval::{REPORT_SECONDS, REPORT_STEPS};
use policy_format::TaskKind;
use serde::Serialize;
use std::collections::BTreeMap;

/// One episode's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeReport {
    /// The paper's return: Σ_t state reward − 0.05 Σ_i Σ_t ‖a‖.
    pub ret: f64,
    /// State reward at each control step `1..=T` (edges, or localized robots).
    pub state_at: Vec<f64>,
    /// The clock, in ticks, when each of those control steps completed.
    pub tick_at: Vec<u32>,
    /// State reward when the clock reached each of [`REPORT_SECONDS`] (`None`: the episode
    /// ended first).
    pub state_at_seconds: [Option<f64>; REPORT_SECONDS.len()],
    /// Summed action norms over every robot's first `T` actions.
    pub action_norm_sum: f64,
    /// Fraction of robots whose paper localization bit is set at the end.
    pub localized_fraction: f64,
    /// Fraction of robots whose firmware has latched "target found" at the end.
    pub firmware_localized_fraction: f64,
    /// Ticks simulated.
    pub ticks: u32,
    /// Whether the tick cap ended the episode.
    pub truncated: bool,
    /// Message counters.
    pub messages: ChannelStats,
    /// Body-pair contacts started.
    pub collisions: u64,
    /// Wall contacts started.
    pub wall_contacts: u64,
    /// Largest overlap after any tick, mm.
    pub max_overlap_mm: f64,
}

/// An evaluation's figures (the CLI prints this as JSON).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// Task.
    pub task: TaskKind,
    /// Robots per episode.
    pub agents: usize,
    /// Episodes run.
    pub episodes: usize,
    /// Seed of the run.
    pub seed: u64,
    /// Control steps per episode (T).
    pub episode_steps: u32,
    /// Mean return over episodes.
    pub mean_return: f64,
    /// Standard deviation of the return over episodes (population).
    pub std_return: f64,
    /// Each episode's return.
    pub returns: Vec<f64>,
    /// Graph: mean edges at control steps "50", "150", "350", "500" (those `<= T`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edges_per_step_at: Option<BTreeMap<String, f64>>,
    /// Mean simulated seconds at which the swarm completed those control steps.
    pub seconds_at_step: BTreeMap<String, f64>,
    /// Graph: mean edges when the clock reached "50", "150", "350", "500" s (those every
    /// episode reached).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edges_at_seconds: Option<BTreeMap<String, f64>>,
    /// Localization: mean localized robots at those seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized_at_seconds: Option<BTreeMap<String, f64>>,
    /// Localization: mean fraction of robots localized (paper bit) at the end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized_fraction_at_end: Option<f64>,
    /// Localization: the same by the firmware's own latch.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub firmware_localized_fraction_at_end: Option<f64>,
    /// Localization: mean localized robots at the report steps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized_per_step_at: Option<BTreeMap<String, f64>>,
    /// Mean ticks per episode.
    pub mean_ticks_per_episode: f64,
    /// Mean simulated seconds per episode.
    pub mean_episode_seconds: f64,
    /// Episodes the tick cap ended.
    pub truncated_episodes: usize,
    /// Message counters summed over episodes.
    pub messages: ChannelStats,
    /// Body-pair contacts started, summed over episodes.
    pub collisions: u64,
    /// Wall contacts started, summed over episodes.
    pub wall_contacts: u64,
    /// Largest overlap after any tick of any episode, mm.
    pub max_overlap_mm: f64,
    /// The unit bridge used (mm per world unit).
    pub mm_per_unit: f64,
    /// Arena side, mm.
    pub arena_side_mm: f64,
    /// Arena boundary.
    pub boundary: Boundary,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

pub(super) fn summarize(
    reports: &[EpisodeReport],
    config: &KilobotConfig,
    task: TaskKind,
    agents: usize,
    seed: u64,
    image: &[u8],
) -> EvalReport {
    let returns: Vec<f64> = reports.iter().map(|r| r.ret).collect();
    let mean_return = mean(returns.iter().copied());
    let std_return = mean(returns.iter().map(|r| (r - mean_return).powi(2))).sqrt();
    let steps = config.episode_steps;
    let at = || -> BTreeMap<String, f64> {
        REPORT_STEPS
            .iter()
            .filter(|&&t| t >= 1 && t <= steps)
            .map(|&t| {
                let idx = t as usize - 1;
                (t.to_string(), mean(reports.iter().map(|r| r.state_at[idx])))
            })
            .collect()
    };
    let seconds_at_step: BTreeMap<String, f64> = REPORT_STEPS
        .iter()
        .filter(|&&t| t >= 1 && t <= steps)
        .map(|&t| {
            let idx = t as usize - 1;
            let ticks = reports.iter().filter_map(|r| r.tick_at.get(idx));
            (
                t.to_string(),
                mean(ticks.map(|&k| k as f64)) / TICKS_PER_SECOND,
            )
        })
        .collect();
    let at_seconds = || -> BTreeMap<String, f64> {
        REPORT_SECONDS
            .iter()
            .enumerate()
            .filter(|&(i, _)| reports.iter().all(|r| r.state_at_seconds[i].is_some()))
            .map(|(i, s)| {
                let v = reports.iter().filter_map(|r| r.state_at_seconds[i]);
                (s.to_string(), mean(v))
            })
            .collect()
    };
    let mut messages = ChannelStats::default();
    reports.iter().for_each(|r| messages.add(&r.messages));
    let units = super::config::Units::from_obs(&super::world::image_obs(image, task));
    let mean_ticks = mean(reports.iter().map(|r| r.ticks as f64));
    let localization = task == TaskKind::Localization;
    EvalReport {
        task,
        agents,
        episodes: reports.len(),
        seed,
        episode_steps: steps,
        mean_return,
        std_return,
        returns,
        edges_per_step_at: (!localization).then(at),
        seconds_at_step,
        edges_at_seconds: (!localization).then(at_seconds),
        localized_at_seconds: localization.then(at_seconds),
        localized_fraction_at_end: localization
            .then(|| mean(reports.iter().map(|r| r.localized_fraction))),
        firmware_localized_fraction_at_end: localization
            .then(|| mean(reports.iter().map(|r| r.firmware_localized_fraction))),
        localized_per_step_at: localization.then(at),
        mean_ticks_per_episode: mean_ticks,
        mean_episode_seconds: mean_ticks / TICKS_PER_SECOND,
        truncated_episodes: reports.iter().filter(|r| r.truncated).count(),
        messages,
        collisions: reports.iter().map(|r| r.collisions).sum(),
        wall_contacts: reports.iter().map(|r| r.wall_contacts).sum(),
        max_overlap_mm: reports.iter().map(|r| r.max_overlap_mm).fold(0.0, f64::max),
        mm_per_unit: units.mm_per_unit,
        arena_side_mm: config.arena.side_for(task, &units, agents),
        boundary: config.arena.boundary,
    }
}
