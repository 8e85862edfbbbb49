//! What an evaluation reports ([`EvalSummary`], shared by `train` and `eval`) and the
//! per-evaluation training record written to `metrics.jsonl` ([`EvalRecord`]).

use super::config::Task;
use serde::{Deserialize, Serialize};
use sim_harness::paper::EvalReport;
use std::collections::BTreeMap;
use std::path::Path;

/// Steps at which the edge count (graph) or the localized fraction (localization) is reported
/// (those within the horizon).
pub const REPORT_STEPS: [usize; 4] = [50, 150, 350, 500];

/// Steps at the end of an episode averaged into `mean_edges_last_100`.
pub const LAST_STEPS: usize = 100;

/// Which figure of an evaluation ranks the checkpoints: `best.safetensors` and the kept
/// candidates are those of the highest.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BestBy {
    /// The headline figure ([`EvalSummary::headline`]): edges over the last 100 steps, or
    /// the localized fraction at the end.
    #[default]
    Headline,
    /// The mean return: the paper's measure for localization (Fig. 9), where the fraction
    /// localized at the end saturates near 1 and cannot tell a fast search from a slow one.
    Return,
}

impl BestBy {
    /// True for the default (configs that leave it out).
    pub fn is_headline(&self) -> bool {
        *self == BestBy::Headline
    }
}

/// Figures of one evaluation: noise-free episodes of one policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Episodes run.
    pub episodes: usize,
    /// Mean undiscounted return.
    pub mean_return: f64,
    /// Standard deviation of the return over episodes.
    pub std_return: f64,
    /// Graph: mean edges at each of [`REPORT_STEPS`] (keys are the step numbers).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edges_per_step_at: Option<BTreeMap<String, f64>>,
    /// Graph: mean edges per step over the last [`LAST_STEPS`] steps (steps `T−99..=T`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_edges_last_100: Option<f64>,
    /// Localization: mean fraction of agents localized at each of [`REPORT_STEPS`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub localized_fraction_at: Option<BTreeMap<String, f64>>,
    /// Localization: mean fraction of agents localized after the last step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub localized_fraction_at_end: Option<f64>,
}

fn at_steps(curve: &[f64]) -> BTreeMap<String, f64> {
    REPORT_STEPS
        .iter()
        .filter(|&&t| t < curve.len())
        .map(|&t| (t.to_string(), curve[t]))
        .collect()
}

impl EvalSummary {
    /// Summarises `report` for `task`.
    pub fn from_report(task: Task, report: &EvalReport) -> Self {
        let n = report.returns.len();
        let mean = report.mean_return();
        let var = if n > 1 {
            report
                .returns
                .iter()
                .map(|r| (r - mean) * (r - mean))
                .sum::<f64>()
                / n as f64
        } else {
            0.0
        };
        let mut s = EvalSummary {
            episodes: n,
            mean_return: mean,
            std_return: var.sqrt(),
            edges_per_step_at: None,
            mean_edges_last_100: None,
            localized_fraction_at: None,
            localized_fraction_at_end: None,
        };
        match task {
            Task::Graph => {
                let curve = report.mean_edges();
                // curve[t] is the state after step t; the last 100 steps are T-99..=T.
                let tail = &curve[curve
                    .len()
                    .saturating_sub(LAST_STEPS)
                    .max(1)
                    .min(curve.len())..];
                s.mean_edges_last_100 = Some(tail.iter().sum::<f64>() / tail.len().max(1) as f64);
                s.edges_per_step_at = Some(at_steps(&curve));
            }
            Task::Localization => {
                let curve = report.mean_localized_fraction();
                s.localized_fraction_at_end = curve.last().copied();
                s.localized_fraction_at = Some(at_steps(&curve));
            }
        }
        s
    }

    /// The figure a learning curve plots: edges over the last 100 steps (graph) or the
    /// localized fraction at the end (localization).
    pub fn headline(&self) -> f64 {
        self.mean_edges_last_100
            .or(self.localized_fraction_at_end)
            .unwrap_or(self.mean_return)
    }

    /// The figure `by` ranks checkpoints on.
    pub fn score(&self, by: BestBy) -> f64 {
        match by {
            BestBy::Headline => self.headline(),
            BestBy::Return => self.mean_return,
        }
    }
}

/// How one figure spreads over the episodes at one step: nearest-rank quantiles, so each is
/// a value some episode had. The paper's 8-agent figures are single illustrated episodes,
/// which a mean alone cannot be set against.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpread {
    /// 10th percentile.
    pub p10: f64,
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// The best episode.
    pub max: f64,
}

impl EpisodeSpread {
    /// The spread of `values` (`None` when there are none).
    pub fn of(values: &mut [f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        values.sort_by(f64::total_cmp);
        let rank =
            |q: f64| values[((q * values.len() as f64).ceil() as usize).clamp(1, values.len()) - 1];
        Some(Self {
            p10: rank(0.1),
            median: rank(0.5),
            p90: rank(0.9),
            max: values[values.len() - 1],
        })
    }
}

/// The spread over episodes at each of [`REPORT_STEPS`] of the task's figure: edges (graph)
/// or the localized fraction (localization).
pub fn spread_at(task: Task, report: &EvalReport) -> BTreeMap<String, EpisodeSpread> {
    let at = |t: usize| -> Vec<f64> {
        match task {
            Task::Graph => report
                .edges
                .iter()
                .filter_map(|e| e.get(t))
                .map(|&v| v as f64)
                .collect(),
            Task::Localization => report
                .localized_fraction
                .iter()
                .filter_map(|l| l.get(t))
                .map(|&v| v as f64)
                .collect(),
        }
    };
    REPORT_STEPS
        .iter()
        .filter_map(|&t| EpisodeSpread::of(&mut at(t)).map(|s| (t.to_string(), s)))
        .collect()
}

/// Whether the swarm has gathered at one step: the share of episodes whose agents form one
/// sensing group (each within the comm radius of another, so none is out of the others'
/// reach), and the mean edges of those episodes and of the rest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gathered {
    /// Share of episodes in one sensing group.
    pub share: f64,
    /// Mean edges of the episodes in one group (`None`: there are none).
    pub edges_gathered: Option<f64>,
    /// Mean edges of the episodes still split into several groups (`None`: none is).
    pub edges_split: Option<f64>,
}

/// [`Gathered`] at each of [`REPORT_STEPS`] within the episodes.
pub fn gathered_at(report: &EvalReport) -> BTreeMap<String, Gathered> {
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    REPORT_STEPS
        .iter()
        .filter_map(|&t| {
            let (mut gathered, mut split) = (Vec::new(), Vec::new());
            for (groups, edges) in report.groups.iter().zip(&report.edges) {
                let (Some(&g), Some(&e)) = (groups.get(t), edges.get(t)) else {
                    continue;
                };
                match g {
                    1 => gathered.push(e as f64),
                    _ => split.push(e as f64),
                }
            }
            let n = gathered.len() + split.len();
            (n > 0).then(|| {
                let g = Gathered {
                    share: gathered.len() as f64 / n as f64,
                    edges_gathered: mean(&gathered),
                    edges_split: mean(&split),
                };
                (t.to_string(), g)
            })
        })
        .collect()
}

/// One line of `metrics.jsonl`: an evaluation during training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Episodes trained so far.
    pub episode: u64,
    /// Learner updates so far.
    pub updates: u64,
    /// Transitions collected so far.
    pub transitions: u64,
    /// Wall-clock seconds of training so far (summed over resumed sessions).
    pub wall_s: f64,
    /// The evaluation.
    #[serde(flatten)]
    pub eval: EvalSummary,
    /// Mean critic loss over the updates since the previous evaluation.
    pub critic_loss: f64,
    /// Mean `Q(s, a)` of the sampled transitions over the same updates.
    pub mean_q: f64,
    /// Exploration noise (fraction of each action range) in use.
    pub noise: f64,
}

/// The records of a `metrics.jsonl` file (lines that do not parse are an error naming the line).
pub fn read_jsonl(path: &Path) -> anyhow::Result<Vec<EvalRecord>> {
    let text = std::fs::read_to_string(path)?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| anyhow::anyhow!("{}: line {}: {e}", path.display(), i + 1))
        })
        .collect()
}

/// Rewrites `path` with `records`, one JSON object per line, all or nothing.
pub fn write_jsonl(path: &Path, records: &[EvalRecord]) -> anyhow::Result<()> {
    let mut text = String::new();
    for r in records {
        text.push_str(&serde_json::to_string(r)?);
        text.push('\n');
    }
    Ok(policy_files::io::write_atomic(path, text.as_bytes())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_takes_nearest_rank_quantiles_of_the_episodes() {
        let mut ten: Vec<f64> = (1..=10).rev().map(f64::from).collect();
        let s = EpisodeSpread::of(&mut ten).unwrap();
        assert_eq!((s.p10, s.median, s.p90, s.max), (1.0, 5.0, 9.0, 10.0));
        let s = EpisodeSpread::of(&mut [7.0]).unwrap();
        assert_eq!((s.p10, s.median, s.p90, s.max), (7.0, 7.0, 7.0, 7.0));
        assert_eq!(EpisodeSpread::of(&mut []), None);
    }

    #[test]
    fn spread_reads_each_episode_at_the_report_steps() {
        // Episode k has k edges from step 100 on and none before.
        let episodes: Vec<Vec<u32>> = (0..20)
            .map(|k| (0..=500).map(|t| if t >= 100 { k } else { 0 }).collect())
            .collect();
        let report = EvalReport {
            returns: vec![0.0; 20],
            edges: episodes,
            localized_fraction: vec![vec![0.0; 501]; 20],
            groups: Vec::new(),
        };
        let at = spread_at(Task::Graph, &report);
        assert_eq!(at["50"].max, 0.0);
        let s = at["150"];
        assert_eq!((s.p10, s.median, s.p90, s.max), (1.0, 9.0, 17.0, 19.0));
        assert_eq!(at.len(), REPORT_STEPS.len());
        // Localization reads the fraction instead.
        assert_eq!(spread_at(Task::Localization, &report)["500"].max, 0.0);
    }

    #[test]
    fn gathered_splits_the_episodes_by_their_sensing_groups() {
        // Episode k is one group from step 100 on when k is even, two groups otherwise.
        let groups: Vec<Vec<u32>> = (0..4)
            .map(|k| {
                (0..=500)
                    .map(|t| if t >= 100 && k % 2 == 0 { 1 } else { 2 })
                    .collect()
            })
            .collect();
        let edges: Vec<Vec<u32>> = (0..4).map(|k| vec![k; 501]).collect();
        let report = EvalReport {
            returns: vec![0.0; 4],
            edges,
            localized_fraction: vec![vec![0.0; 501]; 4],
            groups,
        };
        let at = gathered_at(&report);
        assert_eq!(at.len(), REPORT_STEPS.len());
        assert_eq!(
            at["50"],
            Gathered {
                share: 0.0,
                edges_gathered: None,
                edges_split: Some(1.5)
            }
        );
        assert_eq!(
            at["150"],
            Gathered {
                share: 0.5,
                edges_gathered: Some(1.0),
                edges_split: Some(2.0)
            }
        );
        // Without group counts (the Kilobot world) there is nothing to report.
        let none = EvalReport {
            groups: Vec::new(),
            ..report
        };
        assert!(gathered_at(&none).is_empty());
    }

    /// Checkpoints and `metrics.jsonl` keep evaluations as JSON: what is read back must be the
    /// figure that was written, bit for bit (the default parser read each of these one ulp low).
    #[test]
    fn an_evaluation_reads_back_from_json_bit_for_bit() {
        for x in [11.945541734807193, 11.994882096623769, 3.9969452490089075] {
            let summary = EvalSummary {
                episodes: 3,
                mean_return: x,
                std_return: x / 3.0,
                edges_per_step_at: Some(BTreeMap::from([("50".to_string(), x)])),
                mean_edges_last_100: Some(x),
                localized_fraction_at: None,
                localized_fraction_at_end: None,
            };
            let json = serde_json::to_string(&summary).unwrap();
            let back: EvalSummary = serde_json::from_str(&json).unwrap();
            assert_eq!(back.mean_return.to_bits(), x.to_bits(), "{json}");
            assert_eq!(back, summary);
        }
    }

    #[test]
    fn graph_summary_reads_the_right_steps() {
        let edges: Vec<u32> = (0..=500).map(|t| (t / 100) as u32).collect();
        let report = EvalReport {
            returns: vec![1.0, 3.0],
            edges: vec![edges.clone(), edges],
            localized_fraction: vec![vec![0.0; 501]; 2],
            groups: Vec::new(),
        };
        let s = EvalSummary::from_report(Task::Graph, &report);
        assert_eq!((s.mean_return, s.std_return), (2.0, 1.0));
        let at = s.edges_per_step_at.unwrap();
        assert_eq!(
            (at["50"], at["150"], at["350"], at["500"]),
            (0.0, 1.0, 3.0, 5.0)
        );
        // Steps 401..=500: 99 fours and one five.
        assert!((s.mean_edges_last_100.unwrap() - 4.01).abs() < 1e-9);
    }
}
