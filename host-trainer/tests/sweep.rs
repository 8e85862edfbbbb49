//! `sweep` end to end on a tiny grid: runs as child processes two at a time, every run folder
//! complete with `run.json`, a second invocation skips the done runs, a partial run is resumed
//! to the new budget while a broken one fails (exit 1) without stopping the others, `--dry-run`
//! and `--emit-slurm` agree with the grid, and bad input exits 2 on one line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

const BIN: &str = env!("CARGO_BIN_EXE_host-trainer");

/// Four tiny runs (graph and localization × 2 and 3 agents), checkpointing every 2 episodes.
fn grid(episodes: u64) -> String {
    format!(
        r#"
tasks = ["graph", "localization"]
agents = [2, 3]
trials = 1
episodes = {episodes}
minutes = 0.0
[train]
envs = 2
horizon = 12
actor_hidden = [8]
critic_hidden = [16]
batch = 8
replay_capacity = 200
warmup_transitions = 20
noise_decay_episodes = 6
eval_every = 2
checkpoint_every = 2
eval_episodes = 2
robot_finetune_episodes = 0
"#
    )
}

fn sweep(config: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(BIN)
        .arg("sweep")
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("the binary runs")
}

fn json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 1, "one JSON object: {text}");
    serde_json::from_str(&text).expect("valid JSON")
}

fn ok_json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    json(out)
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn statuses(v: &serde_json::Value) -> Vec<String> {
    let runs = v["runs"].as_array().unwrap();
    runs.iter()
        .map(|r| r["status"].as_str().unwrap().to_string())
        .collect()
}

fn metric_episodes(dir: &Path) -> Vec<u64> {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["episode"]
                .as_u64()
                .unwrap()
        })
        .collect()
}

fn assert_bad_input(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains(needle), "{err}");
}

#[test]
fn sweep_runs_records_skips_resumes_and_reports_failures() {
    let root = tempfile::tempdir().unwrap();
    let config = root.path().join("tiny.toml");
    std::fs::write(&config, grid(4)).unwrap();
    let out = root.path().join("results");

    // The plan: grid order (task, then agents), every run new.
    let plan = ok_json(&sweep(&config, &out, &["--dry-run", "--json"]));
    let runs = plan["runs"].as_array().unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r["name"].as_str().unwrap()).collect();
    let prefixes = ["graph-2-", "graph-3-", "localization-2-", "localization-3-"];
    assert_eq!(names.len(), 4, "{names:?}");
    for (i, (name, prefix)) in names.iter().zip(prefixes).enumerate() {
        assert!(
            name.starts_with(prefix) && name.ends_with("-seed0"),
            "{names:?}"
        );
        assert_eq!(runs[i]["index"], i);
        assert_eq!(
            PathBuf::from(runs[i]["dir"].as_str().unwrap()),
            out.join(name)
        );
    }
    assert_eq!(statuses(&plan), ["new"; 4]);
    let dirs: Vec<PathBuf> = names.iter().map(|n| out.join(n)).collect();

    // The sweep, two runs at a time.
    let report = ok_json(&sweep(&config, &out, &["--jobs", "2", "--json"]));
    assert_eq!(
        (report["trained"].as_u64(), report["failed"].as_u64()),
        (Some(4), Some(0))
    );
    for dir in &dirs {
        for file in [
            "run.json",
            "config.toml",
            "metrics.jsonl",
            "checkpoint.safetensors",
            "train.log",
        ] {
            assert!(dir.join(file).is_file(), "{} lacks {file}", dir.display());
        }
        assert!(
            !dir.join("policy.kpol").exists(),
            "export is off by default"
        );
        let run = read_json(&dir.join("run.json"));
        assert_eq!(run["episodes"], 4, "{run}");
        assert_eq!(PathBuf::from(run["run_dir"].as_str().unwrap()), *dir);
        assert!(run["wall_s"].as_f64().unwrap() > 0.0);
        assert!(run["machine"]["cpus"].as_u64().unwrap() >= 1);
        for key in ["hostname", "cpu_model", "os"] {
            assert!(!run["machine"][key].as_str().unwrap().is_empty(), "{run}");
        }
        let cmd: Vec<&str> = run["command"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap())
            .collect();
        assert_eq!(cmd[1], "train", "{cmd:?}");
        assert!(
            cmd.contains(&"--no-export") && cmd.contains(&"--json"),
            "{cmd:?}"
        );
        // Two jobs share the cores: one thread each, written into the run's config.
        let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        assert!(cfg.lines().any(|l| l == "threads = 1"), "{cfg}");
        assert_eq!(metric_episodes(dir).last(), Some(&4));
    }

    // Again: everything is skipped, quickly.
    let t0 = Instant::now();
    let again = ok_json(&sweep(&config, &out, &["--jobs", "2", "--json"]));
    assert_eq!(
        (again["skipped"].as_u64(), again["trained"].as_u64()),
        (Some(4), Some(0))
    );
    assert!(t0.elapsed().as_secs_f64() < 5.0, "{:?}", t0.elapsed());
    assert_eq!(
        statuses(&ok_json(&sweep(&config, &out, &["--dry-run", "--json"]))),
        ["done"; 4]
    );

    // A bigger budget; run 0 partial (its run.json lost), run 1 with both checkpoint
    // generations broken (one broken file alone is resumed from the other), run 3 started
    // under other settings (stale). Only run 0 trains; the sweep goes on and exits 1.
    std::fs::write(&config, grid(6)).unwrap();
    for i in [0, 1, 3] {
        std::fs::remove_file(dirs[i].join("run.json")).unwrap();
    }
    for name in ["checkpoint.safetensors", "checkpoint.prev.safetensors"] {
        std::fs::write(dirs[1].join(name), b"not a checkpoint").unwrap();
    }
    let cfg3 = dirs[3].join("config.toml");
    let text = std::fs::read_to_string(&cfg3)
        .unwrap()
        .replace("batch = 8", "batch = 9");
    std::fs::write(&cfg3, text).unwrap();
    let plan = ok_json(&sweep(&config, &out, &["--dry-run", "--json"]));
    assert_eq!(statuses(&plan), ["partial", "partial", "done", "stale"]);

    let failed = sweep(&config, &out, &["--jobs", "2", "--json"]);
    let err = String::from_utf8_lossy(&failed.stderr);
    assert_eq!(failed.status.code(), Some(1), "{err}");
    let report = json(&failed);
    let outcomes: Vec<&str> = report["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["outcome"].as_str().unwrap())
        .collect();
    assert_eq!(
        outcomes,
        ["trained", "failed", "skipped", "failed"],
        "{report}"
    );
    assert_eq!(report["runs"][1]["exit_code"], 2, "{report}");
    assert!(
        err.contains(&format!("#1 {} failed: exit 2; last lines of", names[1])),
        "{err}"
    );
    assert!(
        err.contains("checkpoint.safetensors"),
        "the log's tail is shown: {err}"
    );
    assert!(
        err.contains(&format!("#3 {} failed", names[3])) && err.contains("differs"),
        "{err}"
    );
    assert!(
        err.lines()
            .any(|l| l.starts_with("error: 2 of 4 runs failed")),
        "{err}"
    );
    let run0 = read_json(&dirs[0].join("run.json"));
    assert_eq!(run0["episodes"], 6);
    assert!(
        run0["command"]
            .as_array()
            .unwrap()
            .iter()
            .any(|a| a == "--resume"),
        "{run0}"
    );
    assert_eq!(
        metric_episodes(&dirs[0]),
        [0, 2, 4, 6],
        "continued from episode 4"
    );
    assert!(!dirs[1].join("run.json").exists() && !dirs[3].join("run.json").exists());
    let log1 = std::fs::read_to_string(dirs[1].join("train.log")).unwrap();
    assert_eq!(
        log1.matches("--- sweep:").count(),
        2,
        "the log is appended to: {log1}"
    );

    // --index selects one run of the same order; Slurm arrays cover the grid.
    let one = ok_json(&sweep(
        &config,
        &out,
        &["--dry-run", "--json", "--index", "2"],
    ));
    assert_eq!(one["runs"].as_array().unwrap().len(), 1);
    assert_eq!(one["runs"][0]["name"], names[2]);
    let script = root.path().join("tiny.sbatch");
    ok_json(&sweep(
        &config,
        &out,
        &["--emit-slurm", script.to_str().unwrap(), "--json"],
    ));
    let s = std::fs::read_to_string(&script).unwrap();
    assert!(s.contains("#SBATCH --array=0-3\n"), "{s}");
    let exec = s.lines().last().unwrap();
    assert!(
        exec.contains(" sweep --config ") && exec.ends_with("--index \"$SLURM_ARRAY_TASK_ID\""),
        "{s}"
    );
    assert!(
        exec.contains(std::fs::canonicalize(BIN).unwrap().to_str().unwrap()),
        "{s}"
    );

    // Bad input: exit 2, one line.
    assert_bad_input(
        &sweep(&config, &out, &["--index", "4"]),
        "the grid has 4 runs",
    );
    let bad = root.path().join("bad.toml");
    std::fs::write(&bad, "tasks = [\"graph\"]\nagent = [3]\n").unwrap();
    assert_bad_input(&sweep(&bad, &out, &["--dry-run"]), "unknown field");
    std::fs::write(&bad, "tasks = [\"flocking\"]\n").unwrap();
    assert_bad_input(&sweep(&bad, &out, &[]), "flocking");
}
