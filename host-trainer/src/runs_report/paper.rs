//! The paper's stated numbers and findings next to ours. Only numbers its text states are used
//! (nothing is read off its figures): 8 agents reach 6 edges at t = 150 under the 3-agent graph policy and about 20
//! at t = 350 under the 6-agent one (Fig. 3); the other rows are its qualitative findings about
//! Figs. 5, 6, 8 and 9, each with our corresponding figures.

use super::charts::PAPER_PROGRESSION;
use super::markdown::pm;
use super::{GroupSummary, RunsReportSummary};
use crate::train::config::{CriticInput, Observation, Task};
use serde::Serialize;

/// One of the paper's statements next to our figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperRow {
    /// What is compared.
    pub what: String,
    /// The paper's value or finding.
    pub paper: String,
    /// Ours.
    pub ours: String,
    /// Where in the paper.
    pub source: String,
}

fn group<'a>(s: &'a RunsReportSummary, name: &str) -> Option<&'a GroupSummary> {
    s.groups.iter().find(|g| g.name == name)
}

/// The paper's stated numbers and findings with our corresponding figures.
pub fn paper_rows(s: &RunsReportSummary) -> Vec<PaperRow> {
    let mut rows = Vec::new();
    for (trained, t, edges) in PAPER_PROGRESSION {
        let ours = s
            .progressions
            .iter()
            .filter(|p| p.trained_agents == trained)
            .map(|p| match p.at(t) {
                Some(v) => format!("{v:.2} ({})", p.policy),
                None => format!("horizon < {t} ({})", p.policy),
            })
            .collect::<Vec<_>>();
        rows.push(PaperRow {
            what: format!("8 agents, graph policy trained with {trained}: edges at t = {t}"),
            paper: if trained == 6 {
                format!("≈ {edges:.0}")
            } else {
                format!("{edges:.0}")
            },
            ours: if ours.is_empty() {
                format!("no {trained}-agent graph run")
            } else {
                ours.join("; ")
            },
            source: "text of Sec. 4.5 (Task 1), describing Fig. 3".into(),
        });
    }
    let graph_guided: Vec<&GroupSummary> = s
        .groups
        .iter()
        .filter(|g| g.key.task == Task::Graph && g.key.is_guided_full())
        .collect();
    rows.push(PaperRow {
        what: "graph task learns for every swarm size (final eval vs random)".into(),
        paper: "successful policies for 2–8 agents; noisier with more agents".into(),
        ours: list(graph_guided.iter().map(|g| {
            format!(
                "{}: {} vs random {}",
                g.name,
                pm(g.final_mean, g.final_two_sigma, 2),
                g.random_baseline.map_or("—".into(), |r| format!("{r:.2}"))
            )
        })),
        source: "Sec. 4.5 (Task 1), Fig. 6".into(),
    });
    let mut pairs = Vec::new();
    for ng in s
        .groups
        .iter()
        .filter(|g| g.key.critic_input == CriticInput::Histories)
    {
        let guided: Vec<String> = s
            .groups
            .iter()
            .filter(|g| {
                g.key.is_guided_full()
                    && (g.key.task, g.key.agents, g.key.preset)
                        == (ng.key.task, ng.key.agents, ng.key.preset)
            })
            .map(|g| format!("{} {}", g.name, pm(g.final_mean, g.final_two_sigma, 2)))
            .collect();
        pairs.push(format!(
            "{} {} vs {}",
            ng.name,
            pm(ng.final_mean, ng.final_two_sigma, 2),
            if guided.is_empty() {
                "no guided run".into()
            } else {
                guided.join(", ")
            }
        ));
    }
    rows.push(PaperRow {
        what: "non-guided critic Q(h, a) vs guided Q(s, a) (final eval, mean ± 2σ)".into(),
        paper: "non-guided: no meaningful policy with any architecture tried".into(),
        ours: list(pairs.into_iter()),
        source: "Sec. 4.6, Fig. 8".into(),
    });
    for m in &s.cross {
        let best: Vec<String> = m
            .sizes
            .iter()
            .enumerate()
            .filter_map(|(c, a)| {
                let row = m
                    .rows
                    .iter()
                    .filter(|r| group(s, &r.policy).is_some_and(|g| g.key.is_guided_full()))
                    .max_by(|x, y| {
                        x.cells[c]
                            .summary
                            .mean_return
                            .total_cmp(&y.cells[c].summary.mean_return)
                    })?;
                Some(format!("at {a} agents: {}", row.policy))
            })
            .collect();
        let (what, paper, source) = match m.task {
            Task::Graph => (
                "cross-evaluation, graph: best guided policy per swarm size",
                "few-agent policies best on few agents, many-agent on many; 7, 8 below 6",
                "Sec. 4.5 (Task 1), Fig. 5",
            ),
            Task::Localization => (
                "cross-evaluation, localization: best guided policy per swarm size",
                "policies of < 4 agents fall behind no-communication on larger swarms; \
                 with enough agents communication wins",
                "Sec. 4.5 (Task 2), Fig. 9",
            ),
        };
        let mut ours = list(best.into_iter());
        if m.task == Task::Localization {
            if let Some(nc) = m.rows.iter().find(|r| {
                group(s, &r.policy)
                    .is_some_and(|g| g.key.observation == Observation::NoCommunication)
            }) {
                let cmp: Vec<String> = m
                    .sizes
                    .iter()
                    .zip(&nc.cells)
                    .map(|(a, c)| format!("no-comm at {a}: {:.1}", c.summary.mean_return))
                    .collect();
                ours = format!("{ours}; {}", cmp.join(", "));
            }
        }
        rows.push(PaperRow {
            what: what.into(),
            paper: paper.into(),
            ours,
            source: source.into(),
        });
    }
    rows
}

fn list(items: impl Iterator<Item = String>) -> String {
    let v: Vec<String> = items.collect();
    if v.is_empty() {
        "no such runs".into()
    } else {
        v.join("; ")
    }
}
