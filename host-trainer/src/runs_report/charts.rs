//! Which figures the report draws, from its summary: learning curves per task and preset
//! (Figs. 6, 7), guided vs non-guided per agent count (Fig. 8), the cross-evaluation heat map
//! per task (Figs. 5, 9) and the 8-agent progressions (Fig. 3). The drawing is in [`super::plot`].

use super::cross::PROGRESSION_AGENTS;
use super::plot::{Chart, Dash, HeatMap, Line, Mark, PALETTE};
use super::{Figure, GroupSummary, RunsReportSummary};
use crate::train::config::{CriticInput, Observation, Preset, Task};
use plotters::chart::SeriesLabelPosition;
use plotters::style::RGBColor;
use policy_format::ActorLayout;
use std::path::Path;

/// The paper's Fig. 3 numbers (stated in its text): (trained agents, step, edges of 8 agents).
pub const PAPER_PROGRESSION: [(usize, usize, f64); 2] = [(3, 150, 6.0), (6, 350, 20.0)];

const GREY: RGBColor = RGBColor(110, 110, 110);

/// The headline figure's axis label.
pub fn headline_label(task: Task) -> &'static str {
    match task {
        Task::Graph => "edges per step, last 100 steps",
        Task::Localization => "fraction localized at t = T",
    }
}

fn preset_name(p: Preset) -> &'static str {
    match p {
        Preset::Firmware => "firmware",
        Preset::Paper => "paper",
    }
}

fn curve_line(g: &GroupSummary, label: String, color: RGBColor, dash: Dash) -> Line {
    Line {
        label,
        color,
        dash,
        points: g
            .curve
            .iter()
            .map(|p| (p.episode as f64, p.mean, p.two_sigma))
            .collect(),
    }
}

fn flat_line(label: String, color: RGBColor, y: f64, x_max: f64) -> Line {
    Line {
        label,
        color,
        dash: Dash::Dotted,
        points: vec![(0.0, y, 0.0), (x_max, y, 0.0)],
    }
}

fn x_max(groups: &[&GroupSummary]) -> f64 {
    groups
        .iter()
        .flat_map(|g| g.curve.iter().map(|p| p.episode as f64))
        .fold(1.0, f64::max)
}

fn trials(g: &GroupSummary) -> String {
    match g.seeds.len() {
        1 => "1 trial".into(),
        n => format!("{n} trials"),
    }
}

/// What a critic sees, for legends and titles.
pub fn critic_name(c: CriticInput) -> &'static str {
    match c {
        CriticInput::State => "guided Q(s, a), poses",
        CriticInput::StateAndDistances => "guided Q(s, a), poses + distances",
        CriticInput::Histories => "non-guided Q(h, a)",
    }
}

/// File-name part for a guided critic.
fn critic_slug(c: CriticInput) -> &'static str {
    match c {
        CriticInput::State => "poses",
        CriticInput::StateAndDistances => "distances",
        CriticInput::Histories => "nonguided",
    }
}

/// Learning curves of one task, preset and guided critic: a line per agent count,
/// no-communication dashed, random dotted (`None` when there are no such groups).
fn learning_curves(
    s: &RunsReportSummary,
    task: Task,
    preset: Preset,
    critic: CriticInput,
) -> Option<Chart> {
    let gs: Vec<&GroupSummary> = s
        .groups
        .iter()
        .filter(|g| g.key.task == task && g.key.preset == preset)
        .filter(|g| g.key.critic_input == critic && g.key.is_plain())
        .collect();
    if gs.is_empty() {
        return None;
    }
    let mut agents: Vec<usize> = gs.iter().map(|g| g.key.agents).collect();
    agents.sort_unstable();
    agents.dedup();
    let color = |a: usize| PALETTE[agents.iter().position(|&x| x == a).unwrap_or(0) % 10];
    let xm = x_max(&gs);
    let mut lines = Vec::new();
    for g in &gs {
        let (label, dash) = match (g.key.observation, g.key.actor_layout) {
            (Observation::Full, ActorLayout::Dense) => (
                format!("{} agents ({})", g.key.agents, trials(g)),
                Dash::Solid,
            ),
            (Observation::Full, ActorLayout::Streaming) => (
                format!(
                    "{} agents, streaming actor, {} codes per frame ({})",
                    g.key.agents,
                    g.key.actor_code_width,
                    trials(g)
                ),
                Dash::Dashed,
            ),
            (Observation::NoCommunication, _) => (
                format!("{} agents, no communication ({})", g.key.agents, trials(g)),
                Dash::Dashed,
            ),
        };
        lines.push(curve_line(g, label, color(g.key.agents), dash));
    }
    for &a in &agents {
        let rb = gs
            .iter()
            .find(|g| g.key.agents == a)
            .and_then(|g| g.random_baseline);
        if let Some(y) = rb {
            lines.push(flat_line(format!("random, {a} agents"), color(a), y, xm));
        }
    }
    Some(Chart {
        title: format!(
            "Learning curves, {} task, {} preset, {}: mean ± 2σ over trials",
            task.name(),
            preset_name(preset),
            critic_name(critic)
        ),
        x_label: "episodes".into(),
        y_label: headline_label(task).into(),
        lines,
        marks: Vec::new(),
        legend: SeriesLabelPosition::UpperLeft,
    })
}

/// Learning curves of the runs that start from another run's actor or evaluate on another
/// swarm size, one line per group: their figures are not those of the per-agent charts.
fn transfer_curves(s: &RunsReportSummary, task: Task, preset: Preset) -> Option<Chart> {
    let gs: Vec<&GroupSummary> = s
        .groups
        .iter()
        .filter(|g| g.key.task == task && g.key.preset == preset && !g.key.is_plain())
        .collect();
    if gs.is_empty() {
        return None;
    }
    let mut lines = Vec::new();
    for (i, g) in gs.iter().enumerate() {
        let label = format!(
            "{}: trained on {}, evaluated on {} agents ({})",
            g.name,
            g.key.agents,
            g.key.eval_agents,
            trials(g)
        );
        lines.push(curve_line(g, label, PALETTE[i % 10], Dash::Solid));
    }
    Some(Chart {
        title: format!(
            "Curriculum and transfer runs, {} task, {} preset: mean ± 2σ over trials",
            task.name(),
            preset_name(preset)
        ),
        x_label: "episodes".into(),
        y_label: headline_label(task).into(),
        lines,
        marks: Vec::new(),
        legend: SeriesLabelPosition::UpperLeft,
    })
}

/// Guided vs non-guided (and guided with distances) for one task, agent count and preset
/// (`None` unless a non-default critic was trained there).
fn guided_vs_nonguided(
    s: &RunsReportSummary,
    task: Task,
    agents: usize,
    preset: Preset,
) -> Option<Chart> {
    let gs: Vec<&GroupSummary> = s
        .groups
        .iter()
        .filter(|g| g.key.task == task && g.key.agents == agents && g.key.preset == preset)
        .filter(|g| g.key.observation == Observation::Full && g.key.is_plain())
        .collect();
    let mut critics: Vec<u8> = gs.iter().map(|g| g.key.critic_input as u8).collect();
    critics.sort_unstable();
    critics.dedup();
    if critics.len() < 2 {
        return None;
    }
    let xm = x_max(&gs);
    let mut lines: Vec<Line> = gs
        .iter()
        .map(|g| {
            let color = match g.key.critic_input {
                CriticInput::State => PALETTE[0],
                CriticInput::Histories => PALETTE[3],
                CriticInput::StateAndDistances => PALETTE[2],
            };
            let what = critic_name(g.key.critic_input);
            curve_line(g, format!("{what} ({})", trials(g)), color, Dash::Solid)
        })
        .collect();
    if let Some(y) = gs.iter().find_map(|g| g.random_baseline) {
        lines.push(flat_line("random policy".into(), GREY, y, xm));
    }
    Some(Chart {
        title: format!(
            "Critics compared, {} task, {agents} agents, {} preset",
            task.name(),
            preset_name(preset)
        ),
        x_label: "episodes".into(),
        y_label: headline_label(task).into(),
        lines,
        marks: Vec::new(),
        legend: SeriesLabelPosition::UpperLeft,
    })
}

/// Draws every figure the summary has data for into `out`; returns them in report order.
pub fn draw(s: &RunsReportSummary, out: &Path) -> anyhow::Result<Vec<Figure>> {
    let mut figs = Vec::new();
    for task in [Task::Graph, Task::Localization] {
        for preset in [Preset::Firmware, Preset::Paper] {
            for critic in [CriticInput::State, CriticInput::StateAndDistances] {
                if let Some(chart) = learning_curves(s, task, preset, critic) {
                    let file = format!(
                        "learning-curves-{}-{}-{}.png",
                        task.name(),
                        preset_name(preset),
                        critic_slug(critic)
                    );
                    chart.draw(&out.join(&file), (1100, 620))?;
                    figs.push(Figure {
                        kind: "learning-curves",
                        file,
                        caption: chart.title.clone(),
                    });
                }
            }
            if let Some(chart) = transfer_curves(s, task, preset) {
                let file = format!(
                    "learning-curves-{}-{}-transfer.png",
                    task.name(),
                    preset_name(preset)
                );
                chart.draw(&out.join(&file), (1100, 620))?;
                figs.push(Figure {
                    kind: "learning-curves",
                    file,
                    caption: chart.title.clone(),
                });
            }
            let mut agents: Vec<usize> = s.groups.iter().map(|g| g.key.agents).collect();
            agents.sort_unstable();
            agents.dedup();
            for a in agents {
                if let Some(chart) = guided_vs_nonguided(s, task, a, preset) {
                    let file = format!(
                        "guided-vs-nonguided-{}-{a}-{}.png",
                        task.name(),
                        preset_name(preset)
                    );
                    chart.draw(&out.join(&file), (1100, 620))?;
                    figs.push(Figure {
                        kind: "guided",
                        file,
                        caption: chart.title.clone(),
                    });
                }
            }
        }
    }
    for m in &s.cross {
        let map = HeatMap {
            title: format!(
                "Cross-evaluation, {} task: mean return ± 2σ, {} episodes",
                m.task.name(),
                m.episodes
            ),
            x_label: "agents evaluated with (colour per column, over the policies)".into(),
            rows: m.rows.iter().map(|r| r.policy.clone()).collect(),
            cols: m.sizes.iter().map(|a| format!("{a} agents")).collect(),
            values: m
                .rows
                .iter()
                .map(|r| r.cells.iter().map(|c| c.summary.mean_return).collect())
                .collect(),
            text: m
                .rows
                .iter()
                .map(|r| {
                    r.cells
                        .iter()
                        .map(|c| {
                            format!(
                                "{:.0} ± {:.0}",
                                c.summary.mean_return,
                                2.0 * c.summary.std_return
                            )
                        })
                        .collect()
                })
                .collect(),
            // The random policy (last row) would squash the policies' colours together.
            unscaled_rows: 1,
        };
        let file = format!("cross-eval-{}.png", m.task.name());
        map.draw(&out.join(&file))?;
        figs.push(Figure {
            kind: "cross",
            file,
            caption: map.title.clone(),
        });
    }
    if !s.progressions.is_empty() {
        let lines: Vec<Line> = s
            .progressions
            .iter()
            .enumerate()
            .map(|(i, p)| Line {
                label: format!(
                    "policy {} (trained with {} agents)",
                    p.policy, p.trained_agents
                ),
                color: PALETTE[i % 10],
                dash: Dash::Solid,
                points: p
                    .mean_edges
                    .iter()
                    .enumerate()
                    .map(|(t, &y)| (t as f64, y, 0.0))
                    .collect(),
            })
            .collect();
        let horizon = s
            .progressions
            .iter()
            .map(|p| p.mean_edges.len())
            .max()
            .unwrap_or(0);
        let marks = PAPER_PROGRESSION
            .iter()
            .filter(|&&(_, t, _)| t < horizon)
            .map(|&(trained, t, y)| {
                let color = s
                    .progressions
                    .iter()
                    .position(|p| p.trained_agents == trained)
                    .map_or(GREY, |i| PALETTE[i % 10]);
                Mark {
                    label: format!("paper: {trained}-agent policy, {y:.0} edges at t = {t}"),
                    color,
                    at: (t as f64, y),
                }
            })
            .collect();
        let chart = Chart {
            title: format!(
                "{PROGRESSION_AGENTS} agents under graph policies: edges per step (mean over {} episodes)",
                s.progressions[0].episodes
            ),
            x_label: "step t".into(),
            y_label: "edges".into(),
            lines,
            marks,
            // The curves rise to the upper left and flatten; the lower right stays clear.
            legend: SeriesLabelPosition::LowerRight,
        };
        let file = format!("progression-{PROGRESSION_AGENTS}-agents.png");
        chart.draw(&out.join(&file), (1100, 620))?;
        figs.push(Figure {
            kind: "progression",
            file,
            caption: chart.title.clone(),
        });
    }
    Ok(figs)
}
