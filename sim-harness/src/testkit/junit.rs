//! JUnit XML for `sim-harness check --junit FILE`: one `<testsuite>` per check, one
//! `<testcase>` per threshold, a `<failure>` with the threshold's message where it failed.
//!
//! This module owns only the XML text (and its escaping); the figures are the
//! [`GateReport`]'s. The layout is the common one CI systems read (Jenkins, GitLab, GitHub
//! test reporters): `testsuites > testsuite[name tests failures errors time] > properties,
//! testcase[classname name time] > failure[message type]`.

use super::gate::GateReport;
use std::fmt::Write as _;

/// Escapes text for an XML attribute or element; drops characters XML 1.0 does not allow.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' | '\t' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
    out
}

/// The JUnit XML of a check that took `seconds` of wall time, with the run's settings as
/// `<property>`s.
pub fn junit_xml(gate: &GateReport, seconds: f64) -> String {
    let r = &gate.report;
    let task = format!("{:?}", r.task).to_lowercase();
    let suite = format!("sim-harness check {task}");
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n");
    let _ = writeln!(
        x,
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\" time=\"{seconds:.3}\">",
        escape(&suite),
        gate.thresholds.len(),
        gate.failed
    );
    x.push_str("    <properties>\n");
    let trace = gate
        .trace
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    let props = [
        ("task", task.clone()),
        ("agents", r.agents.to_string()),
        ("episodes", r.episodes.to_string()),
        ("episode_steps", r.episode_steps.to_string()),
        ("seed", r.seed.to_string()),
        ("mean_return", format!("{:.6}", r.mean_return)),
        ("trace", trace),
    ];
    for (name, value) in props {
        let _ = writeln!(
            x,
            "      <property name=\"{}\" value=\"{}\"/>",
            escape(name),
            escape(&value)
        );
    }
    x.push_str("    </properties>\n");
    let classname = format!("sim_harness.check.{task}");
    for o in &gate.thresholds {
        let _ = write!(
            x,
            "    <testcase classname=\"{}\" name=\"{}\" time=\"0\"",
            escape(&classname),
            escape(&o.threshold)
        );
        if o.passed {
            x.push_str("/>\n");
            continue;
        }
        let mut body = format!("{}\n{}\n", o.message(), gate.describe());
        if let Some(t) = &gate.trace {
            let _ = writeln!(body, "trace: {}", t.display());
            if let Some(e) = o.worst_episode {
                let _ = writeln!(
                    body,
                    "worst episode {e}: sim-harness render --trace {} --episode {e}",
                    t.display()
                );
            }
        }
        let _ = writeln!(
            x,
            ">\n      <failure message=\"{}\" type=\"threshold\">{}</failure>\n    </testcase>",
            escape(&o.message()),
            escape(&body)
        );
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}
