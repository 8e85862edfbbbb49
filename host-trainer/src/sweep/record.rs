//! What a sweep knows about a run's folder ([`Status`]) and what it writes there when the run
//! finishes (`run.json`: the `train --json` report plus the machine and the command).

use super::grid::PlannedRun;
use crate::train::checkpoint::CHECKPOINT;
use crate::train::metrics::EvalRecord;
use crate::train::TrainConfig;
use serde::Serialize;
use std::path::Path;

/// The file a finished run gets.
pub const RUN_JSON: &str = "run.json";
/// The resolved config a fresh run is started from (the run then writes `config.toml`).
pub const SWEEP_CONFIG: &str = "sweep-config.toml";
/// The children's standard error.
pub const TRAIN_LOG: &str = "train.log";

/// Where a run of the grid stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// `run.json` present: skipped.
    Done,
    /// A checkpoint without `run.json`: continued with `train --resume`.
    Partial,
    /// A checkpoint whose `config.toml` differs from the grid's run (other than `episodes`,
    /// `minutes` and `threads`): not touched, reported as failed.
    Stale,
    /// Nothing yet (or only files written before the first checkpoint): started afresh.
    New,
}

impl Status {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Status::Done => "done",
            Status::Partial => "partial",
            Status::Stale => "stale",
            Status::New => "new",
        }
    }
}

/// `a` and `b` agree on everything a resumed run cannot change.
pub fn same_run(a: &TrainConfig, b: &TrainConfig) -> bool {
    let strip = |c: &TrainConfig| TrainConfig {
        episodes: 0,
        minutes: 0.0,
        threads: 1,
        ..c.clone()
    };
    strip(a) == strip(b)
}

/// The status of `run` from the files in its folder.
pub fn status(run: &PlannedRun) -> Status {
    if run.dir.join(RUN_JSON).is_file() {
        return Status::Done;
    }
    if !run.dir.join(CHECKPOINT).is_file() {
        return Status::New;
    }
    match TrainConfig::load(&run.dir.join("config.toml")) {
        Ok(saved) if same_run(&saved, &run.config) => Status::Partial,
        _ => Status::Stale,
    }
}

/// The newest evaluation in `dir/metrics.jsonl`, if any.
pub fn latest_eval(dir: &Path) -> Option<EvalRecord> {
    let text = std::fs::read_to_string(dir.join("metrics.jsonl")).ok()?;
    let line = text.lines().rev().find(|l| !l.trim().is_empty())?;
    serde_json::from_str(line).ok()
}

/// The last `n` lines of `path` (empty when unreadable).
pub fn tail(path: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..]
        .iter()
        .map(|l| l.to_string())
        .collect()
}

/// The machine a run ran on.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// Host name.
    pub hostname: String,
    /// Logical CPUs available to the process.
    pub cpus: usize,
    /// `model name` from `/proc/cpuinfo` (`unknown` elsewhere).
    pub cpu_model: String,
    /// Operating system (`/etc/os-release`'s `PRETTY_NAME`, kernel release).
    pub os: String,
}

fn read_trim(path: &str) -> Option<String> {
    let s = std::fs::read_to_string(path).ok()?;
    let s = s.trim();
    (!s.is_empty()).then(|| s.to_string())
}

impl Machine {
    /// This machine.
    pub fn this() -> Self {
        let hostname = read_trim("/proc/sys/kernel/hostname")
            .or_else(|| read_trim("/etc/hostname"))
            .or_else(|| std::env::var("HOSTNAME").ok())
            .unwrap_or_else(|| "unknown".into());
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name") || l.starts_with("Model"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let pretty = std::fs::read_to_string("/etc/os-release")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find_map(|l| l.strip_prefix("PRETTY_NAME="))
                    .map(|v| v.trim_matches('"').to_string())
            });
        let kernel = read_trim("/proc/sys/kernel/osrelease");
        let os = match (pretty, kernel) {
            (Some(p), Some(k)) => format!("{p} ({} {k})", std::env::consts::OS),
            (Some(p), None) => p,
            (None, Some(k)) => format!("{} {k}", std::env::consts::OS),
            (None, None) => std::env::consts::OS.to_string(),
        };
        Machine {
            hostname,
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            cpu_model,
            os,
        }
    }
}

/// Writes `dir/run.json`: the child's `train --json` object (`report`) with `machine`,
/// `command` (the child's argv) and `process_wall_s` (seconds this child process ran) added.
/// The report's own `wall_s` (training time over all sessions) is kept.
pub fn write_run_json(
    dir: &Path,
    report: &str,
    machine: &Machine,
    command: &[String],
    process_wall_s: f64,
) -> anyhow::Result<()> {
    let line = report
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('{'))
        .ok_or_else(|| anyhow::anyhow!("train printed no JSON report"))?;
    let mut v: serde_json::Value = serde_json::from_str(line)
        .map_err(|e| anyhow::anyhow!("train's JSON report does not parse: {e}"))?;
    let obj = v
        .as_object_mut()
        .ok_or_else(|| anyhow::anyhow!("train's JSON report is not an object"))?;
    obj.insert("machine".into(), serde_json::to_value(machine)?);
    obj.insert("command".into(), serde_json::to_value(command)?);
    obj.insert("process_wall_s".into(), process_wall_s.into());
    crate::train::checkpoint::write_atomic(
        &dir.join(RUN_JSON),
        serde_json::to_string_pretty(&v)?.as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_json_adds_the_machine_and_keeps_the_report() {
        let dir = tempfile::tempdir().unwrap();
        let m = Machine::this();
        assert!(m.cpus >= 1 && !m.hostname.is_empty() && !m.os.is_empty());
        let cmd = vec!["host-trainer".to_string(), "train".into()];
        let report = "noise\n{\"episodes\": 4, \"wall_s\": 1.5}\n";
        write_run_json(dir.path(), report, &m, &cmd, 2.0).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(RUN_JSON)).unwrap())
                .unwrap();
        assert_eq!(
            (v["episodes"].as_u64(), v["wall_s"].as_f64()),
            (Some(4), Some(1.5))
        );
        assert_eq!(v["machine"]["cpus"].as_u64(), Some(m.cpus as u64));
        assert_eq!(v["command"][1], "train");
        assert_eq!(v["process_wall_s"].as_f64(), Some(2.0));
        assert!(write_run_json(dir.path(), "oops", &m, &cmd, 0.0).is_err());
    }

    #[test]
    fn resumable_changes_are_the_budget_and_threads() {
        use crate::train::{Preset, Task};
        let a = TrainConfig::preset(Preset::Firmware, Task::Graph, 4);
        let b = TrainConfig {
            episodes: 9,
            minutes: 1.0,
            threads: 2,
            ..a.clone()
        };
        assert!(same_run(&a, &b));
        assert!(!same_run(
            &a,
            &TrainConfig {
                batch: 3,
                ..a.clone()
            }
        ));
    }
}
