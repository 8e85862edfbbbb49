//! What `sim-harness` commands leave behind, as the built binary: outputs all or nothing (a
//! failing run, check or render leaves no trace, report, frame, GIF, folder or temporary),
//! and special files (FIFOs, devices) refused up front instead of blocking.

use policy_format::TaskKind;
use sim_harness::kilobot::random_policy_image;
use std::path::{Path, PathBuf};
mod cli_common;

use cli_common::sim_within_a_minute;
use std::process::{Command, Output};

fn image(dir: &Path, task: TaskKind) -> PathBuf {
    let path = dir.join(format!("{task:?}.kpol"));
    std::fs::write(&path, random_policy_image(task, &[8], 2).unwrap()).unwrap();
    path
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The binary under bash with the file size limit at `kib` KiB and SIGXFSZ ignored, so a
/// write past it fails with EFBIG as a write to a full disk fails with ENOSPC.
fn sim_on_a_small_disk(kib: u32, args: &[&str]) -> Output {
    let script = format!("trap '' XFSZ; ulimit -f {kib}; exec \"$0\" \"$@\"");
    Command::new("bash")
        .args(["-c", &script, env!("CARGO_BIN_EXE_sim-harness")])
        .args(args)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn run_args<'a>(policy: &'a str, steps: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "run", "--policy", policy, "--task", "graph", "--agents", "3",
    ];
    a.extend(["--episodes", "1", "--episode-steps", steps]);
    a.extend_from_slice(extra);
    a
}

#[test]
fn a_run_that_fails_leaves_no_trace_and_one_that_ends_leaves_a_whole_one() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let trace = out_dir.join("run.trace");
    let (p, t) = (policy.to_str().unwrap(), trace.to_str().unwrap());

    // The world cannot be built (an arena too small for the robots): after the trace was
    // opened, before any episode.
    let out = sim_within_a_minute(&run_args(p, "4", &["--arena-mm", "60", "--trace", t]));
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(names(&out_dir).is_empty(), "{:?}", names(&out_dir));

    // The disk fills during the run: exit 2 naming the trace, and nothing left.
    let out = sim_on_a_small_disk(2, &run_args(p, "40", &["--trace", t]));
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(t) && err.contains("File too large"), "{err}");
    assert!(
        !err.contains(".run.trace."),
        "the temporary's name stays out: {err}"
    );
    assert!(names(&out_dir).is_empty(), "{:?}", names(&out_dir));

    // The same for check, with its JUnit report beside the trace.
    let junit = out_dir.join("junit.xml");
    let mut check = run_args(p, "40", &["--trace", t, "--junit", junit.to_str().unwrap()]);
    check[0] = "check";
    check.extend(["--min-return", "-1e9"]);
    let out = sim_on_a_small_disk(2, &check);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(names(&out_dir).is_empty(), "{:?}", names(&out_dir));

    // With room, both are there, whole, and nothing else.
    let out = sim_within_a_minute(&check);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(names(&out_dir), ["junit.xml", "run.trace"]);
    let decoded = sim_harness::testkit::Trace::read(&trace).unwrap();
    assert_eq!(decoded.episodes().len(), 1);
}

#[test]
fn a_render_that_fails_leaves_no_frames_gif_or_folder() {
    let dir = tempfile::tempdir().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let frames = dir.path().join("render/frames");
    let args = [
        "render",
        "--policy",
        policy.to_str().unwrap(),
        "--task",
        "graph",
        "--steps",
        "30",
        "--every",
        "1",
        "--size",
        "128",
        "--out",
        frames.to_str().unwrap(),
    ];
    // Room for a few frames, not for all of them and the GIF.
    let out = sim_on_a_small_disk(64, &args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("File too large"), "{err}");
    assert_eq!(
        names(dir.path()),
        ["Graph.kpol"],
        "no folder, frame or GIF is left"
    );

    let out = sim_within_a_minute(&args);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let written = names(&frames);
    assert_eq!(written.len(), 32, "31 frames and the GIF: {written:?}");
    assert!(written.iter().all(|n| !n.ends_with(".tmp")));
}

#[cfg(unix)]
#[test]
fn fifos_and_devices_are_refused_up_front_by_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("named.pipe");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let f = fifo.to_str().unwrap();
    let policy = image(dir.path(), TaskKind::Graph);
    let p = policy.to_str().unwrap();
    let out_dir = dir.path().join("out");
    let o = out_dir.to_str().unwrap();
    let cases: Vec<Vec<&str>> = vec![
        run_args(f, "4", &[]),
        {
            let mut c = run_args(f, "4", &["--min-return", "0"]);
            c[0] = "check";
            c
        },
        vec!["render", "--policy", f, "--task", "graph", "--out", o],
        vec!["render", "--trace", f, "--out", o],
        vec!["bench", "--policy", f, "--agents", "3", "--seconds", "0.1"],
        vec!["bench", "--policy", p, "--positions", f, "--seconds", "0.1"],
        run_args(p, "4", &["--trace", f]),
        vec!["random-image", "--task", "graph", "--out", f],
        vec!["run", "--policy", "/dev/zero", "--task", "graph"],
    ];
    for args in &cases {
        let out = sim_within_a_minute(args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
    }
    assert!(!out_dir.exists());
    assert_eq!(names(dir.path()), ["Graph.kpol", "named.pipe"]);
}
