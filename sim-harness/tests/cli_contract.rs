//! Every `sim-harness` command held to the exit-code contract, as the built binary: 0 success,
//! 1 a gate not met, 2 bad input or an I/O failure with one line naming the flag or file, the
//! value and the allowed range; a `.hex` image runs as its `.kpol` does.

use policy_format::TaskKind;
use sim_harness::kilobot::random_policy_image;
use std::path::{Path, PathBuf};
use std::process::Output;

fn image(dir: &Path, task: TaskKind) -> PathBuf {
    let path = dir.join(format!("{task:?}.kpol"));
    std::fs::write(&path, random_policy_image(task, &[8], 2).unwrap()).unwrap();
    path
}

fn hex_image(dir: &Path, kpol: &Path) -> PathBuf {
    let path = kpol.with_extension("hex");
    let text = policy_files::hex::image_hex(&std::fs::read(kpol).unwrap()).unwrap();
    std::fs::write(&path, text).unwrap();
    assert!(path.starts_with(dir));
    path
}

mod cli_common;

/// A command that runs past a minute fails the test: a refused value must be refused
/// before the work it would start.
fn sim(args: &[&str]) -> Output {
    cli_common::sim_within_a_minute(args)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exit 2 with one line on stderr that contains every one of `expect`.
fn assert_bad_input(args: &[&str], expect: &[&str]) {
    let out = sim(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: one line: {err}"
    );
    for e in expect {
        assert!(err.contains(e), "{args:?}: {err} lacks {e:?}");
    }
}

/// A small `run` of `policy` with `extra` flags (which may replace the small sizes).
fn run_args<'a>(policy: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["run", "--policy", policy, "--task", "graph"];
    for (flag, value) in [
        ("--agents", "3"),
        ("--episodes", "1"),
        ("--episode-steps", "4"),
    ] {
        if !extra.contains(&flag) {
            a.extend([flag, value]);
        }
    }
    a.extend_from_slice(extra);
    a
}

#[test]
fn run_and_check_values_out_of_range_are_refused_with_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let p = policy.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (&["--arena-mm", "0"], &["--arena-mm", "`0`", "50..=100000"]),
        (&["--arena-mm", "1e300"], &["--arena-mm", "50..=100000"]),
        (&["--arena-mm", "NaN"], &["--arena-mm", "50..=100000"]),
        (
            &["--distance-noise", "1e300"],
            &["--distance-noise", "0..=70"],
        ),
        (&["--distance-noise=-1"], &["--distance-noise", "0..=70"]),
        (&["--ir-loss", "1.5"], &["--ir-loss", "0..=1"]),
        (&["--corruption", "nan"], &["--corruption", "0..=1"]),
        (&["--agents", "0"], &["--agents", "1..=10000"]),
        (&["--agents", "10001"], &["--agents", "1..=10000"]),
        (&["--episodes", "100001"], &["--episodes", "1..=100000"]),
        (
            &["--episode-steps", "0"],
            &["--episode-steps", "1..=100000"],
        ),
        (&["--episode-steps", "100001"], &["--episode-steps"]),
        (
            &[
                "--agents",
                "10000",
                "--episodes",
                "1000",
                "--episode-steps",
                "500",
            ],
            &[
                "--agents 10000 x --episodes 1000 x --episode-steps 500",
                "1000000000",
            ],
        ),
        // The world cannot be built: the flags are named, not the image.
        (
            &["--arena-mm", "60"],
            &["--agents 3 --arena-mm 60", "cannot place 3 robots"],
        ),
        (&["--avr-robots", "3"], &["--avr-robots"]),
    ];
    for (flags, expect) in cases {
        assert_bad_input(&run_args(p, flags), expect);
        let mut check = run_args(p, flags);
        check[0] = "check";
        check.extend(["--min-return", "0"]);
        assert_bad_input(&check, expect);
    }
}

#[test]
fn render_bench_and_random_image_values_out_of_range_are_refused_with_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let p = policy.to_str().unwrap();
    let out = dir.path().join("render");
    let o = out.to_str().unwrap();
    let render = |extra: &[&'static str]| {
        let mut a = vec!["render", "--policy", p, "--task", "graph", "--out", o];
        a.extend_from_slice(extra);
        a
    };
    assert_bad_input(
        &render(&["--steps", "100000", "--every", "1"]),
        &["--every 1", "100000 frames", "10000"],
    );
    assert_bad_input(&render(&["--agents", "10001"]), &["--agents", "1..=10000"]);
    assert_bad_input(&render(&["--size", "8"]), &["--size", "64..=2048"]);
    assert_bad_input(&render(&["--fps", "0"]), &["--fps", "1..=100"]);
    assert!(!out.exists(), "a refused render makes no folder");

    let bench = |extra: &[&'static str]| {
        let mut a = vec!["bench", "--policy", p];
        for (flag, value) in [("--agents", "3"), ("--seconds", "0.1")] {
            if !extra.contains(&flag) {
                a.extend([flag, value]);
            }
        }
        a.extend_from_slice(extra);
        a
    };
    assert_bad_input(&bench(&["--seconds", "0"]), &["--seconds", "0.1..=3600"]);
    assert_bad_input(&bench(&["--seconds", "1e9"]), &["--seconds", "0.1..=3600"]);
    assert_bad_input(&bench(&["--density", "1e-9"]), &["--density", "0.01..=100"]);
    assert_bad_input(&bench(&["--density", "1000"]), &["--density", "0.01..=100"]);
    assert_bad_input(
        &bench(&["--hex-spacing-mm", "10"]),
        &["--hex-spacing-mm", "33..=1000"],
    );
    assert_bad_input(&bench(&["--agents", "0"]), &["--agents", "1..=100000"]);
    assert_bad_input(&bench(&["--threads", "0"]), &["--threads", "1..=256"]);

    let out = dir.path().join("r.kpol");
    let random = |hidden: &'static str| {
        vec![
            "random-image",
            "--task",
            "graph",
            "--hidden",
            hidden,
            "--out",
            out.to_str().unwrap(),
        ]
    };
    assert_bad_input(&random("0"), &["--hidden", "1..=1024"]);
    assert_bad_input(&random("100000"), &["--hidden", "`100000`", "1..=1024"]);
    assert_bad_input(&random("8,8,8,8,8,8,8,8,8"), &["--hidden"]);
    assert!(!out.exists());
}

#[test]
fn a_hex_image_runs_as_its_kpol_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let kpol = image(dir.path(), TaskKind::Graph);
    let hex = hex_image(dir.path(), &kpol);
    let json = |policy: &Path| {
        let out = sim(&run_args(
            policy.to_str().unwrap(),
            &["--json", "--seed", "3"],
        ));
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    assert_eq!(json(&hex), json(&kpol));

    let h = hex.to_str().unwrap();
    let mut check = run_args(h, &["--min-return", "-1e9"]);
    check[0] = "check";
    let out = sim(&check);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));

    let frames = dir.path().join("frames");
    let f = frames.to_str().unwrap();
    for world in ["paper", "kilobot"] {
        let out = sim(&[
            "render", "--policy", h, "--task", "graph", "--world", world, "--steps", "3", "--size",
            "64", "--out", f,
        ]);
        assert_eq!(out.status.code(), Some(0), "{world}: {}", stderr(&out));
    }
    assert!(frames.join("episode.gif").is_file());

    let out = sim(&[
        "bench",
        "--policy",
        h,
        "--agents",
        "3",
        "--seconds",
        "0.1",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));

    // A HEX that is not a policy HEX (no end-of-file record) is refused by name.
    let text = std::fs::read_to_string(&hex).unwrap();
    std::fs::write(&hex, text.replace(":00000001FF", "")).unwrap();
    assert_bad_input(&run_args(h, &[]), &[h, "end-of-file"]);
}

#[test]
fn a_gate_not_met_is_1_and_everything_else_that_fails_is_2() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let p = policy.to_str().unwrap();
    let mut check = run_args(p, &["--min-return", "1e9"]);
    check[0] = "check";
    let out = sim(&check);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));

    // I/O failures are 2, not 1: a device as the trace or the JUnit report, a folder that
    // does not exist, the same file for both.
    let missing = dir.path().join("no/such/dir/x");
    let m = missing.to_str().unwrap();
    for (flag, path) in [
        ("--trace", "/dev/full"),
        ("--junit", "/dev/full"),
        ("--trace", m),
    ] {
        let mut args = check.clone();
        args.extend([flag, path]);
        assert_bad_input(&args, &[flag.trim_start_matches('-'), path]);
        args[0] = "run";
        args.truncate(args.len() - 4);
        if flag == "--trace" {
            args.extend([flag, path]);
            assert_bad_input(&args, &[path]);
        }
    }
    let same = dir.path().join("same");
    let s = same.to_str().unwrap();
    let mut args = check.clone();
    args.extend(["--trace", s, "--junit", s]);
    assert_bad_input(&args, &["--junit", "--trace"]);

    // render's and random-image's write failures.
    let gif_out = sim(&[
        "render",
        "--policy",
        p,
        "--task",
        "graph",
        "--steps",
        "2",
        "--size",
        "64",
        "--no-frames",
        "--gif",
        "/dev/full",
    ]);
    assert_eq!(gif_out.status.code(), Some(2), "{}", stderr(&gif_out));
    assert!(stderr(&gif_out).contains("/dev/full"));
    let file = dir.path().join("file");
    std::fs::write(&file, b"x").unwrap();
    let under_file = file.join("frames");
    assert_bad_input(
        &[
            "render",
            "--policy",
            p,
            "--task",
            "graph",
            "--steps",
            "2",
            "--size",
            "64",
            "--out",
            under_file.to_str().unwrap(),
        ],
        &[file.to_str().unwrap()],
    );
    assert_bad_input(
        &["random-image", "--task", "graph", "--out", "/dev/full"],
        &["/dev/full"],
    );
}
