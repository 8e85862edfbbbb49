//! `REPORT.md` from a [`RunsReportSummary`].

use super::charts::{critic_name, headline_label};
use super::RunsReportSummary;
use crate::train::config::{Observation, Task};
use std::fmt::Write;

/// A Markdown table: `header` then `rows` (cells are escaped for `|`).
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let esc = |c: &str| c.replace('|', "\\|").replace('\n', " ");
    let mut s = format!(
        "| {} |\n",
        header
            .iter()
            .map(|h| esc(h))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    s.push_str(&format!("|{}\n", "---|".repeat(header.len())));
    for r in rows {
        let mut cells: Vec<String> = r.iter().map(|c| esc(c)).collect();
        cells.resize(header.len(), String::new());
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s
}

/// `mean ± spread` with `digits` decimals (`—` for a NaN mean).
pub fn pm(mean: f64, spread: f64, digits: usize) -> String {
    if mean.is_nan() {
        "—".into()
    } else {
        format!("{mean:.digits$} ± {spread:.digits$}")
    }
}

/// A headline figure: edges with two decimals, or a localized percentage.
pub fn headline(task: Task, v: f64) -> String {
    match (task, v.is_nan()) {
        (_, true) => "—".into(),
        (Task::Graph, _) => format!("{v:.2}"),
        (Task::Localization, _) => format!("{:.1} %", 100.0 * v),
    }
}

fn image(s: &mut String, kind: &str, summary: &RunsReportSummary) {
    for f in summary.figures.iter().filter(|f| f.kind == kind) {
        let _ = writeln!(s, "![{}]({})\n", f.caption, f.file);
    }
}

/// The whole `REPORT.md`.
pub fn render(s: &RunsReportSummary) -> String {
    let mut o = String::new();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let _ = writeln!(o, "# Guided DDPG for swarms: evaluation report\n");
    let _ = writeln!(
        o,
        "`host-trainer report --runs {} --out {} --cross-episodes {} --robustness-episodes {} \
         --seed {}`, {} ({:.0} s). {} runs in {} groups. Headline figure: edges per step over the \
         last 100 steps (graph), fraction of agents localized at the end (localization). ±2σ is \
         twice the standard deviation over trials (learning curves) or over episodes \
         (evaluations); all evaluations are noise-free.\n",
        s.runs_root.display(),
        s.report
            .parent()
            .map_or(String::new(), |p| p.display().to_string()),
        s.cross_episodes,
        s.robustness_episodes,
        s.seed,
        crate::export::manifest::rfc3339_utc(now),
        s.timings.total_s,
        s.runs.len(),
        s.groups.len(),
    );
    let _ = writeln!(o, "## Experiments\n");
    let rows: Vec<Vec<String>> = s
        .groups
        .iter()
        .map(|g| {
            let t = g.key.task;
            vec![
                g.name.clone(),
                critic_name(g.key.critic_input).into(),
                {
                    let mut what: String = match g.key.observation {
                        Observation::Full => "full".into(),
                        Observation::NoCommunication => "no communication".into(),
                    };
                    if g.key.curriculum {
                        what.push_str("; from another run's actor (curriculum)");
                    }
                    if g.key.eval_agents != g.key.agents {
                        what.push_str(&format!("; evaluated on {} agents", g.key.eval_agents));
                    }
                    what
                },
                format!("{} ({:?})", g.seeds.len(), g.seeds),
                g.episodes.to_string(),
                match t {
                    Task::Graph => pm(g.final_mean, g.final_two_sigma, 2),
                    Task::Localization => pm(100.0 * g.final_mean, 100.0 * g.final_two_sigma, 1),
                },
                headline(t, g.best_headline),
                g.random_baseline.map_or("—".into(), |r| headline(t, r)),
                g.best_checkpoint.display().to_string(),
            ]
        })
        .collect();
    o.push_str(&table(
        &[
            "group",
            "critic",
            "observation",
            "trials (seeds)",
            "episodes",
            "final eval (mean ± 2σ)",
            "best eval",
            "random",
            "policy evaluated",
        ],
        &rows,
    ));
    let _ = writeln!(o, "\n## Learning curves (paper Figs. 6, 7)\n");
    image(&mut o, "learning-curves", s);
    if s.figures.iter().any(|f| f.kind == "guided") {
        let _ = writeln!(o, "## Guided vs non-guided critic (paper Fig. 8)\n");
        image(&mut o, "guided", s);
    }
    for m in &s.cross {
        let _ = writeln!(
            o,
            "## Cross-evaluation, {} task (paper Fig. {})\n\nEach group's policy on every swarm \
             size, {} episodes from seed {} (the same episodes for every policy). Cells: mean \
             return ± 2σ over episodes, then the headline figure ({}).\n",
            m.task.name(),
            if m.task == Task::Graph { 5 } else { 9 },
            m.episodes,
            m.seed,
            headline_label(m.task)
        );
        let file = format!("cross-eval-{}.png", m.task.name());
        for f in s.figures.iter().filter(|f| f.file == file) {
            let _ = writeln!(o, "![{}]({})\n", f.caption, f.file);
        }
        let mut header = vec!["policy".to_string()];
        header.extend(m.sizes.iter().map(|a| format!("{a} agents")));
        let rows: Vec<Vec<String>> = m
            .rows
            .iter()
            .map(|r| {
                let mut v = vec![r.policy.clone()];
                v.extend(r.cells.iter().map(|c| {
                    format!(
                        "{} ({})",
                        pm(c.summary.mean_return, 2.0 * c.summary.std_return, 0),
                        headline(m.task, c.summary.headline())
                    )
                }));
                v
            })
            .collect();
        let h: Vec<&str> = header.iter().map(String::as_str).collect();
        o.push_str(&table(&h, &rows));
        o.push('\n');
    }
    if !s.progressions.is_empty() {
        let _ = writeln!(o, "## Episode progressions, 8 agents (paper Fig. 3)\n");
        image(&mut o, "progression", s);
        let steps = [10usize, 50, 100, 150, 350, 500];
        let mut header = vec!["policy".to_string(), "return".to_string()];
        header.extend(steps.iter().map(|t| format!("edges at t = {t}")));
        let rows: Vec<Vec<String>> = s
            .progressions
            .iter()
            .map(|p| {
                let mut v = vec![p.policy.clone(), format!("{:.0}", p.mean_return)];
                v.extend(
                    steps
                        .iter()
                        .map(|&t| p.at(t).map_or("—".into(), |e| format!("{e:.2}"))),
                );
                v
            })
            .collect();
        let h: Vec<&str> = header.iter().map(String::as_str).collect();
        o.push_str(&table(&h, &rows));
        o.push('\n');
    }
    let _ = writeln!(
        o,
        "## The paper's numbers next to ours\n\nThe paper values are the ones its text states \
         (nothing is read off its figures). Ours use the firmware-sized actor unless \
         the group says `paper`.\n"
    );
    let rows: Vec<Vec<String>> = s
        .paper
        .iter()
        .map(|r| {
            vec![
                r.what.clone(),
                r.paper.clone(),
                r.ours.clone(),
                r.source.clone(),
            ]
        })
        .collect();
    o.push_str(&table(
        &["what", "paper (as stated)", "ours", "where in the paper"],
        &rows,
    ));
    robustness(&mut o, s);
    let _ = writeln!(o, "\n## Wall-clock and machine per run\n");
    let rows: Vec<Vec<String>> = s
        .runs
        .iter()
        .map(|r| {
            vec![
                r.dir.display().to_string(),
                r.group.clone(),
                r.seed.to_string(),
                r.episodes.to_string(),
                r.evaluations.to_string(),
                format!("{:.1}", r.wall_s / 60.0),
                format!("{:.0}", r.episodes as f64 / (r.wall_s / 60.0).max(1e-9)),
                r.machine.clone(),
                r.source.into(),
            ]
        })
        .collect();
    o.push_str(&table(
        &[
            "run",
            "group",
            "seed",
            "episodes",
            "evals",
            "wall (min)",
            "episodes/min",
            "machine",
            "from",
        ],
        &rows,
    ));
    if !s.notes.is_empty() {
        let _ = writeln!(o, "\n## Notes\n");
        for n in &s.notes {
            let _ = writeln!(o, "- {n}");
        }
    }
    let t = &s.timings;
    let _ = writeln!(
        o,
        "\n## This report's own time\n\ndiscovery {:.1} s, random baselines {:.1} s, \
         cross-evaluation {:.1} s, progressions {:.1} s, export {:.1} s, robustness {:.1} s, \
         figures {:.1} s; total {:.1} s.",
        t.discover_s,
        t.baselines_s,
        t.cross_s,
        t.progressions_s,
        t.export_s,
        t.robustness_s,
        t.write_s,
        t.total_s
    );
    o
}

fn robustness(o: &mut String, s: &RunsReportSummary) {
    if s.robustness.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "\n## Robustness in the Kilobot world (int8 firmware vs float)\n\nEach image runs as firmware on \
         every robot of the Kilobot world; one factor at a time is changed from the default \
         (IR loss 5 %, distance σ 3 mm at the edge of the range, motor noise low = the \
         default model, walled box). \"float here\" is the float checkpoint in the int8 \
         network's place on the same episodes, the rest of the firmware unchanged, so \"int8 of \
         float here\" is what int8 inference alone costs; \"of float (paper)\" compares with \
         the checkpoint in the paper world (torus, exact distances) on the same number of \
         control steps.\n"
    );
    for r in &s.robustness {
        let t = r.task;
        let paper = |e: &Option<crate::train::metrics::EvalSummary>| {
            e.as_ref().map_or("— (checkpoint unknown)".into(), |e| {
                format!(
                    "{} ({})",
                    pm(e.mean_return, e.std_return, 0),
                    headline(t, e.headline())
                )
            })
        };
        let _ = writeln!(
            o,
            "### {} ({} task, {} agents)\n\n`{}`{}; {} Kilobot episodes of {} control steps per \
             condition from seed {}. Paper world, {} episodes: float {}, int8 {}.\n",
            r.policy.name,
            t.name(),
            r.agents,
            r.policy.image.display(),
            r.policy
                .checkpoint
                .as_ref()
                .map_or(String::new(), |c| format!(" from `{}`", c.display())),
            r.episodes,
            r.episode_steps,
            r.seed,
            r.paper_episodes,
            paper(&r.float_paper),
            paper(&r.int8_paper),
        );
        let default = r.rows.first().map_or(f64::NAN, |d| d.mean_return);
        let float = r.float_paper.as_ref().map(|f| f.mean_return);
        let rows: Vec<Vec<String>> = r
            .rows
            .iter()
            .map(|row| {
                vec![
                    row.factor.into(),
                    row.level.clone(),
                    pm(row.mean_return, row.std_return, 0),
                    row.float_return.map_or("—".into(), |(m, sd)| pm(m, sd, 0)),
                    row.float_return.map_or("—".into(), |(m, _)| {
                        format!("{:.0} %", 100.0 * row.mean_return / m)
                    }),
                    headline(t, row.headline),
                    {
                        let d = (100.0 * (row.mean_return / default - 1.0)).round();
                        if d == 0.0 {
                            "±0 %".to_string()
                        } else {
                            format!("{d:+.0} %")
                        }
                    },
                    float.map_or("—".into(), |f| {
                        format!("{:.0} %", 100.0 * row.mean_return / f)
                    }),
                    format!("{:.0}", row.collisions_per_episode),
                    row.truncated_episodes.to_string(),
                ]
            })
            .collect();
        o.push_str(&table(
            &[
                "factor",
                "level",
                "return ± σ",
                "float here",
                "int8 of float here",
                headline_label(t),
                "vs default",
                "of float (paper)",
                "collisions/episode",
                "truncated",
            ],
            &rows,
        ));
        o.push('\n');
        if !r.grid.is_empty() {
            let _ = writeln!(
                o,
                "Off its training world: {} at t = {} in the walled box, the torus and the open \
                 table (no walls, no wrap; the swarm starts at the paper's density), for robots \
                 turning and driving at other rates than the 45 °/s and 10 mm/s the firmware's \
                 schedule assumes (\"stored\": each robot's EEPROM holds its rates, and the \
                 schedule uses them). Baselines on the same episodes: robots that stand still, \
                 robots that act at random.\n",
                match t {
                    Task::Graph => "edges",
                    Task::Localization => "the fraction localized",
                },
                super::off_world::REPORT_STEP
            );
            o.push_str(&super::off_world::markdown(t, &r.grid));
            o.push('\n');
        }
    }
}
