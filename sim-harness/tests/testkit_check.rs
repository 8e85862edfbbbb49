//! `sim-harness check` as a CI gate, run as the built binary: exit 0 when every threshold
//! holds, 1 with the failure table (and the trace's whereabouts), 2 with one line for bad
//! input; `--junit` writes well-formed JUnit XML (parsed back with roxmltree), `--json` one
//! object, `--trace` a decodable trace (also on `run`).

use policy_format::TaskKind;
use sim_harness::kilobot::random_policy_image;
use sim_harness::testkit::{Record, Trace};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn image(dir: &Path, task: TaskKind) -> PathBuf {
    let path = dir.join(format!("{task:?}.kbp"));
    std::fs::write(&path, random_policy_image(task, &[8], 2).unwrap()).unwrap();
    path
}

fn check(policy: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["check", "--policy", policy.to_str().unwrap()];
    args.extend_from_slice(&[
        "--task",
        "graph",
        "--agents",
        "4",
        "--episodes",
        "2",
        "--episode-steps",
        "12",
        "--seed",
        "5",
    ]);
    args.extend_from_slice(extra);
    Command::new(env!("CARGO_BIN_EXE_sim-harness"))
        .args(&args)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn holding_thresholds_exit_0_with_a_passing_junit_report() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let junit = dir.path().join("junit.xml");
    let out = check(
        &policy,
        &[
            "--min-edges-at",
            "6=0",
            "--min-return",
            "-1000000",
            "--max-collisions-per-step",
            "100",
            "--junit",
            junit.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("min-edges-at 6=0"), "{stdout}");
    assert!(!stdout.contains("FAIL"), "{stdout}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let suite = doc
        .descendants()
        .find(|n| n.has_tag_name("testsuite"))
        .unwrap();
    assert_eq!(suite.attribute("tests"), Some("3"));
    assert_eq!(suite.attribute("failures"), Some("0"));
    let cases: Vec<_> = suite
        .children()
        .filter(|n| n.has_tag_name("testcase"))
        .collect();
    assert_eq!(cases.len(), 3);
    assert!(cases
        .iter()
        .all(|c| c.children().all(|f| !f.has_tag_name("failure"))));
    let seed = doc
        .descendants()
        .find(|n| n.has_tag_name("property") && n.attribute("name") == Some("seed"))
        .unwrap();
    assert_eq!(seed.attribute("value"), Some("5"));
}

#[test]
fn failing_thresholds_exit_1_with_the_table_junit_failures_and_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let junit = dir.path().join("junit.xml");
    let trace = dir.path().join("run.kbt");
    let out = check(
        &policy,
        &[
            "--min-edges-at",
            "6=0",
            "--min-edges-at",
            "12=40",
            "--min-return",
            "1e9",
            "--junit",
            junit.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("check failed: 2 of 3 thresholds"),
        "{stderr}"
    );
    assert!(stderr.contains("margin"), "{stderr}");
    assert!(stderr.contains("min-edges-at 12=40"), "{stderr}");
    assert!(
        !stderr.contains("min-edges-at 6=0 "),
        "only failures: {stderr}"
    );
    assert!(
        stderr.contains(&format!("trace of the run: {}", trace.display())),
        "{stderr}"
    );
    // Each failed threshold names its worst episode and the command that replays it.
    let replay = format!("sim-harness render --trace {} --episode ", trace.display());
    assert_eq!(stderr.matches(&replay).count(), 2, "{stderr}");
    assert!(
        stderr.contains("min-edges-at 12=40: worst episode"),
        "{stderr}"
    );
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let failures: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("failure"))
        .collect();
    assert_eq!(failures.len(), 2);
    let msg = failures[0].attribute("message").unwrap();
    assert!(msg.contains("min-edges-at 12=40: measured"), "{msg}");
    assert!(msg.contains("needed >= 40"), "{msg}");
    assert!(failures[1].text().unwrap().contains("seed 5"));
    // The trace holds both episodes, every tick, and counts the messages.
    let t = Trace::read(&trace).unwrap();
    assert_eq!((t.header.agents, t.header.episode_steps), (4, 12));
    let episodes = t
        .records
        .iter()
        .filter(|r| matches!(r, Record::Episode { .. }))
        .count();
    assert_eq!(episodes, 2);
    assert!(t.ticks().count() > 24);
}

#[test]
fn json_is_one_object_with_each_threshold() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let out = check(&policy, &["--min-edges-at", "3=1000", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["passed"], false);
    assert_eq!(v["failed"], 1);
    let t = &v["thresholds"][0];
    assert_eq!(t["threshold"], "min-edges-at 3=1000");
    assert!(t["margin"].as_f64().unwrap() < 0.0);
    assert_eq!(v["report"]["seed"], 5);
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let garbage = dir.path().join("garbage.kbp");
    std::fs::write(&garbage, b"nope").unwrap();
    let missing = dir.path().join("missing.kbp");
    let cases: Vec<(&Path, Vec<&str>, &str)> = vec![
        (&missing, vec!["--min-return", "0"], "cannot read"),
        (&garbage, vec!["--min-return", "0"], "bad policy image"),
        (&policy, vec![], "at least one threshold"),
        (&policy, vec!["--min-edges-at", "13=1"], "outside 1..=12"),
        (&policy, vec!["--min-edges-at", "150x15"], "STEP=VALUE"),
        (
            &policy,
            vec!["--min-localized-at-end", "0.5"],
            "localization task",
        ),
        (
            &policy,
            vec!["--max-collisions-per-step=-1"],
            "non-negative",
        ),
    ];
    for (file, flags, expect) in cases {
        let out = check(file, &flags);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{flags:?}: {stderr}");
        assert!(stderr.contains(expect), "{flags:?}: {stderr}");
    }
    let loc = image(dir.path(), TaskKind::Localization);
    let out = check(&loc, &["--min-return", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("Localization policy"));
}

#[test]
fn run_records_a_trace_too() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Localization);
    let trace = dir.path().join("loc.kbt");
    let out = Command::new(env!("CARGO_BIN_EXE_sim-harness"))
        .args(["run", "--policy", policy.to_str().unwrap()])
        .args(["--task", "localization", "--agents", "3", "--episodes", "1"])
        .args(["--episode-steps", "6", "--seed", "9", "--json"])
        .args(["--trace", trace.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let t = Trace::read(&trace).unwrap();
    assert_eq!(t.header.task, TaskKind::Localization);
    let Record::Episode { beacon, robots, .. } = &t.records[0] else {
        panic!("the first record is the episode's");
    };
    assert!(beacon.is_some());
    assert_eq!(robots.len(), 3);
    let Some(Record::EpisodeEnd { ticks, ret, .. }) = t.records.last() else {
        panic!("the last record ends the episode");
    };
    assert_eq!(*ticks as usize, t.ticks().count());
    assert_eq!(*ret, v["returns"][0].as_f64().unwrap());
}
