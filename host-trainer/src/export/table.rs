//! The export report as a table for people (what `export` and `train` print).

use super::outcome::{ExportOutcome, Goal};
use std::collections::BTreeMap;

fn pct(r: Option<f64>) -> String {
    r.map_or("n/a".into(), |r| format!("{:.1} %", 100.0 * r))
}

/// A map keyed by step or second numbers, in ascending order of the number.
fn by_number(m: &BTreeMap<String, f64>) -> impl Iterator<Item = (u32, f64)> {
    let mut at: Vec<(u32, f64)> = m
        .iter()
        .map(|(t, &v)| (t.parse().unwrap_or(0), v))
        .collect();
    at.sort_by_key(|&(t, _)| t);
    at.into_iter()
}

fn pass(g: &Goal) -> &'static str {
    if g.pass {
        "PASS"
    } else {
        "FAIL"
    }
}

impl ExportOutcome {
    /// The report as a table for people.
    pub fn table(&self) -> String {
        let (i, f) = (&self.image, &self.figures);
        let mut s = format!(
            "exported {} ({} task, {} agents)\n",
            self.files.policy.display(),
            f.task.name(),
            f.agents
        );
        let mut row = |k: &str, v: String| s.push_str(&format!("  {k:<34} {v}\n"));
        row(
            "image",
            format!(
                "{} bytes, {} MACs per control step, CRC-32 {}",
                i.bytes, i.macs_per_step, i.crc32
            ),
        );
        row(
            "Kilobot policy region",
            format!(
                "{} of {} bytes at {}: {}",
                i.bytes,
                i.kilobot_region.capacity,
                i.kilobot_region.address,
                if i.kilobot_region.fits {
                    "fits"
                } else {
                    "TOO LARGE"
                }
            ),
        );
        row(
            "robot firmware capacity",
            match &i.robot_firmware.refused {
                None => format!("fits {}", i.robot_builds()),
                Some(why) => format!("does not fit: {why}"),
            },
        );
        row(
            "calibration",
            format!(
                "{} histories from {} episodes (seed {:#x}){}",
                f.calibration_histories,
                f.calibration_episodes,
                f.calibration_seed,
                if f.bias_correction {
                    ", biases corrected"
                } else {
                    ""
                }
            ),
        );
        if !f.calibration_search.is_empty() {
            let tried: Vec<String> = f
                .calibration_search
                .iter()
                .map(|t| {
                    let plain = if t.bias_correction { "" } else { " plain" };
                    format!(
                        "{}{plain} → {:.1}",
                        t.calibration_episodes, t.validation_int8_return
                    )
                })
                .collect();
            row(
                "calibration search (episodes, plain: no bias correction → int8 validation return)",
                tried.join(", "),
            );
        }
        let e = &f.action_error;
        for (name, c) in [("a_r", &e.a_r), ("a_phi", &e.a_phi)] {
            row(
                &format!("action error {name} (held-out)"),
                format!(
                    "mean {:.4} ({:.2} %), max {:.4} ({:.2} %) of range {:.3}, {} histories",
                    c.mean_abs,
                    c.mean_pct_of_range,
                    c.max_abs,
                    c.max_pct_of_range,
                    c.range,
                    e.histories
                ),
            );
        }
        let p = &f.paper_world;
        row(
            "paper world return",
            format!(
                "float {:.2} ± {:.2}, int8 {:.2} ± {:.2}: {} ({} episodes, seed {})",
                p.float.mean_return,
                p.float.std_return,
                p.int8.mean_return,
                p.int8.std_return,
                pct(p.int8_to_float),
                p.episodes,
                p.seed
            ),
        );
        row(
            "paper world int8 − float",
            format!(
                "{:+.2} ± {:.2} per episode (paired standard error)",
                p.int8_minus_float, p.paired_standard_error
            ),
        );
        if let Some(k) = &f.kilobot_world {
            row(
                "Kilobot world return (firmware)",
                format!(
                    "{:.2} ± {:.2}: {} of float paper world ({} episodes, seed {}, {:.0} s each)",
                    k.mean_return,
                    k.std_return,
                    pct(k.to_float_paper),
                    k.episodes,
                    k.seed,
                    k.mean_episode_seconds
                ),
            );
            if let Some((m, sd)) = k.float_return {
                row(
                    "Kilobot world return (float)",
                    format!(
                        "{m:.2} ± {sd:.2}: the firmware is {} of it (the float checkpoint in \
                         the int8 network's place, same episodes)",
                        pct(k.to_float_kilobot)
                    ),
                );
            }
            if let Some(edges) = &k.edges_per_step_at {
                let at: Vec<String> = by_number(edges)
                    .map(|(t, v)| match k.seconds_at_step.get(&t.to_string()) {
                        Some(s) => format!("{t} ({s:.0} s): {v:.2}"),
                        None => format!("{t}: {v:.2}"),
                    })
                    .collect();
                row("Kilobot world edges at step", at.join(", "));
            }
            if let Some(edges) = &k.edges_at_seconds {
                let at: Vec<String> = by_number(edges)
                    .map(|(t, v)| format!("{t} s: {v:.2}"))
                    .collect();
                row("Kilobot world edges at time", at.join(", "));
            }
        }
        for g in &f.goals {
            row(
                &format!("goal {}", pass(g)),
                format!("{} (measured {})", g.name, pct(g.measured)),
            );
        }
        let files = &self.files;
        let mut names = vec![&files.policy, &files.report, &files.manifest];
        names.extend(
            [&files.hex, &files.combined_hex, &files.header]
                .into_iter()
                .flatten(),
        );
        let names: Vec<String> = names.iter().map(|p| p.display().to_string()).collect();
        row("files", names.join(" "));
        s
    }
}
