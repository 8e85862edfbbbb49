//! Bad input, bad files and failed writes through the built binary: every case ends in one
//! line `error: ...` that names the file or flag, with exit status 2 (status 1 is only for a
//! gate not met, `tests/cli.rs`), starts no work and leaves no half-written output.

use safetensors::tensor::SafeTensors;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the binary; a command still running after 120 s (blocked on a FIFO, or working on a
/// size it should have refused) is killed and fails the test.
fn run(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_host-trainer"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("still running after 120 s: {args:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Exit 2 with exactly one `error:` line holding every needle.
fn assert_bad(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    for n in needles {
        assert!(lines[0].contains(n), "{n:?} not in {}", lines[0]);
    }
}

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../policies")
        .join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A copy of the checkpoint `from` with its trainer metadata edited by `edit` and the
/// tensors' bytes by `tensors` (same layout).
fn edited_checkpoint(
    from: &Path,
    to: &Path,
    edit: impl Fn(&mut serde_json::Value),
    tensors: impl Fn(&str, &mut [u8]),
) {
    let bytes = std::fs::read(from).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let meta = header["__metadata__"]["host_trainer"].as_str().unwrap();
    let mut state: serde_json::Value = serde_json::from_str(meta).unwrap();
    edit(&mut state);
    header["__metadata__"]["host_trainer"] = serde_json::Value::String(state.to_string());
    let mut data = bytes[8 + n..].to_vec();
    for (name, info) in header.as_object().unwrap() {
        if let Some(off) = info.get("data_offsets") {
            let (a, b) = (off[0].as_u64().unwrap(), off[1].as_u64().unwrap());
            tensors(name, &mut data[a as usize..b as usize]);
        }
    }
    let mut text = header.to_string().into_bytes();
    while !text.len().is_multiple_of(8) {
        text.push(b' ');
    }
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&text);
    out.extend_from_slice(&data);
    SafeTensors::deserialize(&out).expect("still a safetensors file");
    std::fs::write(to, out).unwrap();
}

/// The shipped graph-4 checkpoint with `agents = 0` in its metadata (tensors unchanged), and
/// one whose actor weights are all NaN.
fn bad_checkpoints(dir: &Path) -> (PathBuf, PathBuf) {
    let zero = dir.join("agents0.safetensors");
    edited_checkpoint(
        &shipped("graph-4.safetensors"),
        &zero,
        |st| st["config"]["agents"] = 0.into(),
        |_, _| {},
    );
    let nan = dir.join("nan.safetensors");
    edited_checkpoint(
        &shipped("graph-4.safetensors"),
        &nan,
        |_| {},
        |name, bytes| {
            if name.starts_with("actor.") {
                for c in bytes.chunks_exact_mut(4) {
                    c.copy_from_slice(&f32::NAN.to_le_bytes());
                }
            }
        },
    );
    (zero, nan)
}

const QUICK_EXPORT: [&str; 8] = [
    "--calibration-episodes",
    "1",
    "--eval-episodes",
    "1",
    "--kilobot-episodes",
    "0",
    "--validation-episodes",
    "1",
];

fn export(checkpoint: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["export", "--checkpoint", s(checkpoint), "--out", s(out)];
    args.extend_from_slice(&QUICK_EXPORT);
    args.extend_from_slice(extra);
    run(&args)
}

/// Metadata with `agents = 0` panicked in the paper world (eval, export); NaN actors exported
/// into valid images with exit 0 and evaluated to return 0. Both are refused at load, naming
/// the file, by eval, export, firmware-vs-float, `train --init-from` and blend.
#[test]
fn checkpoints_with_impossible_metadata_or_nan_weights_are_refused_at_load() {
    let dir = tempfile::tempdir().unwrap();
    let (zero, nan) = bad_checkpoints(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let image = out.join("p.kpol");
    for (ckpt, why) in [(&zero, "agents (--agents) = 0"), (&nan, "NaN or infinite")] {
        assert_bad(
            &run(&["eval", "--checkpoint", s(ckpt), "--episodes", "1"]),
            &[s(ckpt), why],
        );
        assert_bad(&export(ckpt, &image, &[]), &[s(ckpt), why]);
        assert_bad(
            &run(&[
                "fitl",
                "--policy",
                s(&shipped("graph-4.kpol")),
                "--checkpoint",
                s(ckpt),
                "--allow-foreign-checkpoint",
                "--episodes",
                "1",
            ]),
            &[s(ckpt), why],
        );
        let run_dir = dir.path().join("run");
        let train = run(&[
            "train",
            "--init-from",
            s(ckpt),
            "--out",
            s(&run_dir),
            "--episodes",
            "2",
        ]);
        assert_bad(&train, &["init_from", s(ckpt), why]);
        assert!(!String::from_utf8_lossy(&train.stderr).contains("last good"));
        assert!(!run_dir.exists(), "a refused run left {run_dir:?}");
        let graph4 = shipped("graph-4.safetensors");
        for (from, to) in [(ckpt, &graph4), (&graph4, ckpt)] {
            let blended = out.join("blend.safetensors");
            let args = ["blend", "--from", s(from), "--to", s(to), "--weight", "0.5"];
            assert_bad(
                &run(&[&args[..], &["--out", s(&blended)]].concat()),
                &[s(ckpt), why],
            );
        }
    }
    assert!(listing(&out).is_empty(), "{:?}", listing(&out));
}

/// Sizes with no sane use are refused before any work, with the limit in the message.
#[test]
fn sizes_with_no_use_are_refused_before_work_starts() {
    let dir = tempfile::tempdir().unwrap();
    let g4 = shipped("graph-4.safetensors");
    let kpol = shipped("graph-4.kpol");
    for args in [
        vec!["eval", "--policy", s(&kpol), "--agents", "2000"],
        vec!["eval", "--checkpoint", s(&g4), "--agents", "2000"],
        vec!["eval", "--baseline", "random", "--agents", "100000"],
        vec!["fitl", "--policy", s(&kpol), "--agents", "2000"],
    ] {
        assert_bad(&run(&args), &["--agents = ", "128"]);
    }
    assert_bad(
        &export(&g4, &dir.path().join("p.kpol"), &["--agents", "2000"]),
        &["--agents = 2000", "128"],
    );
    let cfg = dir.path().join("big.toml");
    for (text, needles) in [
        ("actor_hidden = [100000]", ["actor_hidden", "4096"]),
        ("agents = 100000", ["agents (--agents) = 100000", "128"]),
        ("gamma = 1.5", ["gamma = 1.5", "[0, 1)"]),
        ("episodes = 0", ["episodes (--episodes) = 0", "at least 1"]),
        ("updates_per_step = 0", ["updates_per_step = 0", "1..="]),
        ("horizon = 1", ["horizon = 1", "2..="]),
        (
            "batch = 100000\nreplay_capacity = 1000",
            ["batch = 100000", "65536"],
        ),
        ("reward_scale = 0.0", ["reward_scale = 0", "other than 0"]),
    ] {
        std::fs::write(&cfg, text).unwrap();
        let out_dir = dir.path().join("run");
        let out = run(&["train", "--config", s(&cfg), "--out", s(&out_dir)]);
        assert_bad(&out, &needles);
        assert!(!out_dir.exists());
    }
    let out = run(&[
        "train",
        "--agents",
        "100000",
        "--out",
        s(&dir.path().join("r")),
    ]);
    assert_bad(&out, &["agents (--agents) = 100000", "128"]);
}

/// `train --out` refuses a folder that holds something other than a run, and leaves it as
/// it was (it wrote into any folder, `/` included, and replaced an unrelated `policy.kpol`).
#[test]
fn train_refuses_to_write_into_a_folder_that_is_not_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let foreign = dir.path().join("mine");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("policy.kpol"), b"my own file").unwrap();
    let out = run(&["train", "--out", s(&foreign), "--episodes", "2"]);
    assert_bad(
        &out,
        &["--out", s(&foreign), "not empty", "no training run"],
    );
    assert_eq!(listing(&foreign), ["policy.kpol"]);
    assert_eq!(
        std::fs::read(foreign.join("policy.kpol")).unwrap(),
        b"my own file"
    );
    assert_bad(
        &run(&["train", "--out", "/", "--episodes", "2"]),
        &["--out /", "not empty"],
    );
    // A folder that cannot be made is an I/O failure: exit 2, naming it (it was exit 1).
    assert_bad(
        &run(&["train", "--out", "/dev/full/run", "--episodes", "2"]),
        &["/dev/full/run"],
    );
}

/// The checkpoint compared with must be the image's source: a broken manifest, one whose
/// source is missing (even with a `<stem>.safetensors` beside the image), or one with
/// `agents = 0` is an error, not a fallback.
#[test]
fn firmware_vs_float_refuses_a_wrong_reference() {
    let dir = tempfile::tempdir().unwrap();
    let image = dir.path().join("graph-4.kpol");
    std::fs::copy(shipped("graph-4.kpol"), &image).unwrap();
    let manifest = dir.path().join("graph-4.manifest.json");
    let shipped_manifest = std::fs::read_to_string(shipped("graph-4.manifest.json")).unwrap();
    // Another network under the image's checkpoint name, beside it.
    std::fs::copy(
        shipped("graph-6.safetensors"),
        dir.path().join("graph-4.safetensors"),
    )
    .unwrap();
    let fitl = || {
        run(&[
            "fitl",
            "--policy",
            s(&image),
            "--episodes",
            "1",
            "--max-loss",
            "100",
        ])
    };
    let moved =
        shipped_manifest.replace("policies/graph-4.safetensors", "gone/graph-4.safetensors");
    std::fs::write(&manifest, &moved).unwrap();
    assert_bad(&fitl(), &["graph-4.safetensors", "not the image's source"]);
    let absent =
        shipped_manifest.replace("policies/graph-4.safetensors", "gone/absent.safetensors");
    std::fs::write(&manifest, &absent).unwrap();
    assert_bad(
        &fitl(),
        &[s(&manifest), "gone/absent.safetensors", "does not exist"],
    );
    std::fs::write(&manifest, "{ not json").unwrap();
    assert_bad(&fitl(), &[s(&manifest)]);
    let v: serde_json::Value = serde_json::from_str(&shipped_manifest).unwrap();
    let mut zero = v.clone();
    zero["export"]["agents"] = 0.into();
    std::fs::write(&manifest, zero.to_string()).unwrap();
    assert_bad(&fitl(), &[s(&manifest), "export.agents = 0"]);
    let mut no_source = v;
    no_source.as_object_mut().unwrap().remove("source");
    std::fs::write(&manifest, no_source.to_string()).unwrap();
    assert_bad(&fitl(), &[s(&manifest), "source.path"]);
    std::fs::remove_file(&manifest).unwrap();
    assert_bad(&fitl(), &[s(&image), "no manifest"]);
}

/// Every command that takes an image takes `.kpol` or `.hex` alike, and refuses a FIFO at
/// once instead of blocking on it.
#[test]
fn images_are_read_as_kpol_or_hex_and_fifos_are_refused() {
    let eval = |p: &Path| {
        let out = run(&["eval", "--policy", s(p), "--episodes", "1", "--json"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["mean_return"].as_f64().unwrap()
    };
    assert_eq!(
        eval(&shipped("graph-4.hex")),
        eval(&shipped("graph-4.kpol"))
    );
    let fitl = run(&[
        "fitl",
        "--policy",
        s(&shipped("graph-4.hex")),
        "--episodes",
        "1",
        "--max-loss",
        "100",
        "--json",
    ]);
    assert!(
        fitl.status.success(),
        "{}",
        String::from_utf8_lossy(&fitl.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&fitl.stdout).unwrap();
    assert_eq!(v["checkpoint_is_source"], true);

    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.kpol");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let why = "not a regular file";
    assert_bad(&run(&["inspect", s(&fifo)]), &[s(&fifo), why]);
    assert_bad(&run(&["eval", "--policy", s(&fifo)]), &[s(&fifo), why]);
    assert_bad(&run(&["fitl", "--policy", s(&fifo)]), &[s(&fifo), why]);
    assert_bad(&run(&["eval", "--checkpoint", s(&fifo)]), &[s(&fifo), why]);
}

/// A failing export leaves none of its outputs and no temporaries: an output path that is a
/// folder, a folder that cannot be made (`/dev/full/...`), a firmware HEX with no data.
#[test]
fn a_failing_export_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let g4 = shipped("graph-4.safetensors");
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::create_dir(out.join("p.h")).unwrap();
    let image = out.join("p.kpol");
    assert_bad(
        &export(&g4, &image, &["--hex", "--c-header"]),
        &[s(&out.join("p.h")), "not a regular file"],
    );
    assert_eq!(listing(&out), ["p.h"]);
    assert_bad(
        &export(&g4, Path::new("/dev/full/p.kpol"), &[]),
        &["/dev/full"],
    );
    let empty = dir.path().join("firmware.hex");
    std::fs::write(&empty, "").unwrap();
    assert_bad(
        &export(&g4, &image, &["--firmware-hex", s(&empty)]),
        &[s(&empty), "no end-of-file record"],
    );
    std::fs::write(&empty, ":00000001FF\n").unwrap();
    assert_bad(
        &export(&g4, &image, &["--firmware-hex", s(&empty)]),
        &[s(&empty), "no data records"],
    );
    assert_eq!(listing(&out), ["p.h"]);
}

const TINY: &str = "episodes = 4\nenvs = 2\nhorizon = 10\nactor_hidden = [8]\n\
    critic_hidden = [16]\nbatch = 8\nreplay_capacity = 200\nwarmup_transitions = 10\n\
    eval_every = 2\ncheckpoint_every = 2\neval_episodes = 2\nrobot_finetune_episodes = 0\n";

fn resume(run_dir: &Path, episodes: &str) -> Output {
    run(&[
        "train",
        "--resume",
        "--no-export",
        "--out",
        s(run_dir),
        "--episodes",
        episodes,
    ])
}

/// Resume says what it restores and from which file, takes the generation before a corrupt
/// file, says when the replay memory starts empty, names the file in every error, and a
/// failed resume leaves the run's files as they were.
#[test]
fn resume_names_its_sources_and_falls_back_to_the_previous_generation() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let run_dir = dir.path().join("run");
    let first = run(&[
        "train",
        "--config",
        s(&cfg),
        "--agents",
        "3",
        "--no-export",
        "--out",
        s(&run_dir),
    ]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    for f in [
        "checkpoint.safetensors",
        "checkpoint.prev.safetensors",
        "replay.safetensors",
        "replay.prev.safetensors",
    ] {
        assert!(run_dir.join(f).is_file(), "{f}: {:?}", listing(&run_dir));
    }
    assert!(!listing(&run_dir).iter().any(|n| n.ends_with(".tmp")));
    let p = |f: &str| run_dir.join(f);

    // A corrupt current replay file: named, skipped, and the previous generation (the
    // checkpoint at the end saved it for the same episode) restores the memory.
    std::fs::copy(p("replay.prev.safetensors"), dir.path().join("old-replay")).unwrap();
    std::fs::write(p("replay.safetensors"), b"abc").unwrap();
    let out = resume(&run_dir, "6");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let restored = format!(
        "networks, optimisers and counters from {} (episode 4",
        s(&p("checkpoint.safetensors"))
    );
    assert!(err.contains(&restored), "{err}");
    let skipped = format!(
        "replay file skipped: {}: not a safetensors file: header too small",
        s(&p("replay.safetensors"))
    );
    assert!(err.contains(&skipped), "{err}");
    let from_prev = format!("transitions) from {}", s(&p("replay.prev.safetensors")));
    assert!(err.contains(&from_prev), "{err}");

    // A corrupt checkpoint: the previous generation is taken. Both generations were saved
    // at episode 6, so the current replay file belongs to it.
    std::fs::write(p("checkpoint.safetensors"), b"abc").unwrap();
    let out = resume(&run_dir, "8");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let skipped = format!("checkpoint skipped: {}", s(&p("checkpoint.safetensors")));
    assert!(err.contains(&skipped), "{err}");
    let prev = format!("from {} (episode 6", s(&p("checkpoint.prev.safetensors")));
    assert!(err.contains(&prev), "{err}");
    let replay = format!("transitions) from {}", s(&p("replay.safetensors")));
    assert!(err.contains(&replay), "{err}");

    // Replay files of another checkpoint (episode 4, now at 8): skipped with the reason.
    std::fs::copy(dir.path().join("old-replay"), p("replay.safetensors")).unwrap();
    std::fs::copy(dir.path().join("old-replay"), p("replay.prev.safetensors")).unwrap();
    let out = resume(&run_dir, "10");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("belongs to the checkpoint of episode 4, not 8"),
        "{err}"
    );
    assert!(err.contains("replay memory starts empty"), "{err}");

    // Both replay files gone: said, not silent.
    std::fs::remove_file(p("replay.safetensors")).unwrap();
    std::fs::remove_file(p("replay.prev.safetensors")).unwrap();
    let out = resume(&run_dir, "12");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let missing = format!(
        "replay file skipped: {}: missing",
        s(&p("replay.safetensors"))
    );
    assert!(err.contains(&missing), "{err}");
    assert!(err.contains("replay memory starts empty"), "{err}");

    // Neither checkpoint loads: an error naming both files, and nothing on disk changed
    // (config.toml would have said episodes = 14).
    std::fs::write(p("checkpoint.safetensors"), b"abc").unwrap();
    std::fs::write(p("checkpoint.prev.safetensors"), b"").unwrap();
    let files = || -> Vec<(String, Vec<u8>)> {
        listing(&run_dir)
            .into_iter()
            .filter(|n| p(n).is_file())
            .map(|n| (n.clone(), std::fs::read(p(&n)).unwrap()))
            .collect()
    };
    let before = files();
    assert_bad(
        &resume(&run_dir, "14"),
        &[
            s(&p("checkpoint.safetensors")),
            s(&p("checkpoint.prev.safetensors")),
        ],
    );
    assert!(before == files(), "a failed resume changed the run's files");
}

/// `blend` refuses a weight outside [0, 1] and actors of other shapes, naming the flag or the
/// file, and writes nothing.
#[test]
fn blend_refuses_a_weight_outside_0_1_and_actors_of_other_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("blend.safetensors");
    let (graph, localization) = (
        shipped("graph-4.safetensors"),
        shipped("localization.safetensors"),
    );
    for (from, weight, needles) in [
        (&graph, "1.01", vec!["--weight", "1.01"]),
        (&graph, "-0.5", vec!["--weight", "-0.5"]),
        (&localization, "0.5", vec![s(&localization), "same shapes"]),
    ] {
        let to = s(&shipped("graph-4-robot.safetensors")).to_string();
        let weight = format!("--weight={weight}");
        let args = [
            "blend",
            "--from",
            s(from),
            "--to",
            &to,
            &weight,
            "--out",
            s(&out),
        ];
        assert_bad(&run(&args), &needles);
        assert!(listing(dir.path()).is_empty(), "{:?}", listing(dir.path()));
    }
}
