//! `--legs` on the built `sim-harness`: the default is the Kilobot's inside rear leg, the
//! other rules change where robots go, and a name it does not know is refused (exit 2).

use policy_format::TaskKind;
use sim_harness::kilobot::random_policy_image;
mod cli_common;

use cli_common::sim_within_a_minute;

/// The run's JSON for a random graph image on 4 robots, 20 control steps, with `extra`.
fn run(policy: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run", "--policy", policy, "--task", "graph", "--agents", "4",
    ];
    args.extend([
        "--episodes",
        "2",
        "--episode-steps",
        "20",
        "--seed",
        "3",
        "--json",
    ]);
    args.extend_from_slice(extra);
    let out = sim_within_a_minute(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

#[test]
fn legs_default_to_the_kilobots_and_the_other_rules_move_robots_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.kpol");
    std::fs::write(
        &path,
        random_policy_image(TaskKind::Graph, &[8], 5).unwrap(),
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let ret = |v: &serde_json::Value| v["mean_return"].as_f64().unwrap();
    let default = run(p, &[]);
    assert_eq!(ret(&default), ret(&run(p, &["--legs", "kilobot"])));
    let lateral = run(p, &["--legs", "lateral-outside"]);
    let mixed = run(p, &["--legs", "mixed"]);
    assert_ne!(ret(&default), ret(&lateral));
    assert_ne!(ret(&mixed), ret(&default));
    assert_ne!(ret(&mixed), ret(&lateral));
    // Seconds beside control steps in the JSON.
    assert!(default["seconds_at_step"].is_object(), "{default}");

    let out = sim_within_a_minute(&["run", "--policy", p, "--task", "graph", "--legs", "middle"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--legs"), "{err}");
}
