//! The command line end to end: a tiny `train` (which exports its best checkpoint), `eval` of
//! its checkpoint, of a quantized image of its actor (int8 path) and of the random baseline,
//! `export` and `inspect`, `bench-env`, `firmware-vs-float` on a shipped image, progress lines
//! off a terminal, and bad input (exit 2).

use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_host-trainer"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(text.lines().count(), 1, "one JSON object: {text}");
    serde_json::from_str(&text).expect("valid JSON")
}

fn assert_bad_input(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains(needle), "{err}");
}

const TINY: &str = "episodes = 4\nenvs = 2\nhorizon = 10\nactor_hidden = [8]\n\
    critic_hidden = [16]\nbatch = 8\nreplay_capacity = 200\nwarmup_transitions = 10\n\
    eval_every = 2\neval_episodes = 3\nrobot_finetune_episodes = 2\n";

/// `train` on the tiny config with 3 agents into `dir/run`, with `extra` flags.
fn train_tiny(dir: &Path, extra: &[&str]) -> Output {
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let out = dir.join("run");
    let mut args = vec![
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--agents",
        "3",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

fn tiny_run(dir: &Path) -> serde_json::Value {
    json(&train_tiny(dir, &["--json"]))
}

/// With stderr not a terminal (here a pipe, as in a CI log), progress bars are hidden, so
/// `train` says one plain line per evaluation and `eval` plain progress lines instead.
#[test]
fn long_commands_speak_in_plain_lines_off_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let train = train_tiny(dir.path(), &["--no-export"]);
    let err = String::from_utf8_lossy(&train.stderr);
    assert!(train.status.success(), "{err}");
    let evaluations: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("episode ") && l.contains("/4  eval ") && l.contains("(best "))
        .collect();
    // Evaluations at episodes 0, 2 and 4 of the paper stage.
    assert_eq!(evaluations.len(), 3, "{err}");
    for (line, episode) in evaluations
        .iter()
        .zip(["episode 0/4", "episode 2/4", "episode 4/4"])
    {
        assert!(line.starts_with(episode), "{line}");
    }
    let robot: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("robot stage: episode ") && l.contains("/2  eval "))
        .collect();
    assert!(!robot.is_empty(), "{err}");
    assert!(!err.contains("time cap"), "it ran all its episodes: {err}");
    let checkpoint = out.join("checkpoint.safetensors");
    let eval = run(&[
        "eval",
        "--checkpoint",
        checkpoint.to_str().unwrap(),
        "--episodes",
        "2",
    ]);
    let err = String::from_utf8_lossy(&eval.stderr);
    assert!(eval.status.success(), "{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with("eval ") && l.contains(" steps [")),
        "{err}"
    );
    assert!(!err.contains('\r') && !err.contains('\u{1b}'), "{err:?}");
}

/// A run the time cap stopped says so at the end: on a busier machine the same command
/// trains fewer episodes.
#[test]
fn a_run_cut_by_the_time_cap_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let train = train_tiny(
        dir.path(),
        &["--episodes", "400", "--minutes", "0.0001", "--no-export"],
    );
    let err = String::from_utf8_lossy(&train.stderr);
    assert!(train.status.success(), "{err}");
    let notes: Vec<&str> = err.lines().filter(|l| l.contains("time cap")).collect();
    assert_eq!(notes.len(), 1, "{err}");
    assert!(
        notes[0].starts_with("note: the time cap (--minutes 0.0001) stopped training at episode")
            && notes[0].contains(" of 400;"),
        "{}",
        notes[0]
    );
}

#[test]
fn train_then_eval_float_int8_and_baselines() {
    let dir = tempfile::tempdir().unwrap();
    let report = tiny_run(dir.path());
    assert_eq!(report["episodes"], 4);
    let run_dir = dir.path().join("run");
    for f in [
        "config.toml",
        "metrics.jsonl",
        "learning_curve.png",
        "checkpoint.safetensors",
        "checkpoint.json",
        "best.safetensors",
    ] {
        assert!(run_dir.join(f).exists(), "{f}");
    }
    // `train` exported the best checkpoint into the run directory.
    for f in [
        "policy.kpol",
        "policy.hex",
        "policy.h",
        "policy.manifest.json",
        "policy.report.json",
    ] {
        assert!(run_dir.join(f).exists(), "{f}");
    }
    // The robot stage fine-tuned the best checkpoint in the robot model, in its own folder,
    // and the exported image is its policy.
    let stage = &report["robot_stage"];
    assert_eq!(stage["episodes"], 2, "{stage}");
    let robot_dir = run_dir.join("robot");
    assert_eq!(stage["run_dir"], robot_dir.to_str().unwrap());
    let robot_cfg = std::fs::read_to_string(robot_dir.join("config.toml")).unwrap();
    assert!(
        robot_cfg.contains("world = \"robot-model\"") && robot_cfg.contains("init_from"),
        "{robot_cfg}"
    );
    // It kept candidate checkpoints and exported the one that did best as firmware in the
    // Kilobot world (here, with 2 episodes of training, any of them may).
    let selection = &stage["selection"];
    let trials = selection["trials"]
        .as_array()
        .expect("the stage's selection");
    let chosen = &trials[selection["chosen"].as_u64().unwrap() as usize];
    let best = trials
        .iter()
        .map(|t| t["kilobot_return"].as_f64().unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(chosen["kilobot_return"].as_f64(), Some(best));
    // The stage's starting point competes as episode 0 (the paper run's best checkpoint, or
    // the stage's own snapshot of it), then the stage's own candidates.
    assert_eq!(trials[0]["episode"], 0);
    let start = trials[0]["checkpoint"].as_str().unwrap();
    assert!(
        start.ends_with("run/best.safetensors") || start.ends_with("episode-0000000.safetensors"),
        "{start}"
    );
    assert!(trials.len() >= 2, "{trials:?}");
    for t in &trials[1..] {
        let file = t["checkpoint"].as_str().unwrap();
        assert!(file.contains("robot/candidates/episode-"), "{file}");
        assert_ne!(t["episode"], 0, "the start is measured once");
    }
    let chosen_file = chosen["checkpoint"].as_str().unwrap();
    let manifest = std::fs::read_to_string(run_dir.join("policy.manifest.json")).unwrap();
    assert!(manifest.contains(chosen_file), "{manifest}");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(robot_dir.join("selection.json")).unwrap())
            .unwrap();
    assert_eq!(&saved, selection);
    let kpol_bytes = std::fs::read(run_dir.join("policy.kpol")).unwrap();
    assert_eq!(report["export"]["image"]["bytes"], kpol_bytes.len());
    // ...and wrote its report: the run's curve, cross-evaluation and the image's robustness.
    let md = run_dir.join("report/REPORT.md");
    assert_eq!(report["run_report"], md.to_str().unwrap());
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(text.contains("Robustness in the Kilobot world"), "{text}");
    assert_eq!(report["export"]["figures"]["agents"], 3);
    let inspected = json(&run(&[
        "inspect",
        run_dir.join("policy.kpol").to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(inspected, report["export"]["image"]);
    let from_hex = json(&run(&[
        "inspect",
        run_dir.join("policy.hex").to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(from_hex, inspected);
    let saved = std::fs::read_to_string(run_dir.join("config.toml")).unwrap();
    assert!(
        saved.contains("horizon = 10") && saved.contains("agents = 3"),
        "{saved}"
    );

    // Float, on another swarm size.
    let ckpt = run_dir.join("checkpoint.safetensors");
    let e = json(&run(&[
        "eval",
        "--checkpoint",
        ckpt.to_str().unwrap(),
        "--agents",
        "5",
        "--episodes",
        "2",
        "--json",
    ]));
    assert_eq!(
        (e["agents"].as_u64(), e["inference"].as_str()),
        (Some(5), Some("float"))
    );
    for k in ["50", "150", "350", "500"] {
        let mean = e["edges_per_step_at"][k].as_f64().unwrap();
        // Two episodes: the 10th percentile is the worse one, the best the better one, and
        // both are edge counts of 5 agents.
        let spread = &e["spread_at"][k];
        let (low, best) = (
            spread["p10"].as_f64().unwrap(),
            spread["max"].as_f64().unwrap(),
        );
        assert!(low <= mean && mean <= best && best <= 10.0, "{e}");
        assert_eq!((low.fract(), best.fract()), (0.0, 0.0), "{e}");
        // Of two episodes, none, one or both are one sensing group.
        let share = e["gathered_at"][k]["share"].as_f64().unwrap();
        assert!([0.0, 0.5, 1.0].contains(&share), "{e}");
    }
    assert!(e["mean_edges_last_100"].is_number() && e["std_return"].is_number());

    // int8: quantize the trained actor and run the image through the firmware inference.
    let (cfg, actor) = host_trainer::train::checkpoint::load_checkpoint_actor(&ckpt).unwrap();
    let float = actor.to_float_mlp();
    let obs = policy_format::ObservationSpec::paper(cfg.task.kind());
    let inputs: Vec<Vec<f32>> = (0..32)
        .map(|k| {
            (0..obs.input_len())
                .map(|j| ((k * 7 + j) % 13) as f32 / 13.0)
                .collect()
        })
        .collect();
    let cal = policy_format::quant::Calibration::record(&float, inputs.iter().map(|v| &v[..]));
    let image = policy_format::quant::quantize(
        &float,
        cfg.task.kind(),
        obs,
        policy_format::ActionSpec::PAPER,
        &cal,
    )
    .unwrap();
    let kpol = dir.path().join("actor.kpol");
    std::fs::write(&kpol, image.to_bytes().unwrap()).unwrap();
    let e = json(&run(&[
        "eval",
        "--policy",
        kpol.to_str().unwrap(),
        "--agents",
        "4",
        "--episodes",
        "2",
        "--json",
    ]));
    assert_eq!(e["inference"], "int8");
    assert!(e["mean_return"].is_number());
    let returns = e["episode_returns"].as_array().unwrap();
    assert_eq!(returns.len(), 2);

    // The float checkpoint against that image on the same episodes: the paired figures are
    // the per-episode returns' differences.
    let paired = |first: [&str; 2], against: &std::path::Path| {
        let mut args = vec!["eval", first[0], first[1], "--against"];
        args.extend([
            against.to_str().unwrap(),
            "--agents",
            "4",
            "--episodes",
            "2",
        ]);
        args.push("--json");
        json(&run(&args))
    };
    let c = paired(["--checkpoint", ckpt.to_str().unwrap()], &kpol);
    assert_eq!(
        (c["a"]["inference"].as_str(), c["b"]["inference"].as_str()),
        (Some("float"), Some("int8"))
    );
    assert_eq!(&c["b"]["episode_returns"], &e["episode_returns"]);
    let per_episode = |k: &str| -> Vec<f64> {
        c[k]["episode_returns"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (a, b) = (per_episode("a"), per_episode("b"));
    let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
    let mean = (d[0] + d[1]) / 2.0;
    let se = ((d[0] - mean).powi(2) + (d[1] - mean).powi(2)).sqrt() / 2f64.sqrt();
    assert!(
        (c["mean_difference"].as_f64().unwrap() - mean).abs() < 1e-9,
        "{c}"
    );
    assert!(
        (c["paired_standard_error"].as_f64().unwrap() - se).abs() < 1e-9,
        "{c}"
    );
    // The same file against itself differs by nothing.
    let same = paired(["--policy", kpol.to_str().unwrap()], &kpol);
    assert_eq!(
        (
            same["mean_difference"].as_f64(),
            same["paired_standard_error"].as_f64()
        ),
        (Some(0.0), Some(0.0))
    );

    // `export` of the final checkpoint, every file.
    let out = dir.path().join("exported").join("p.kpol");
    let x = json(&run(&[
        "export",
        "--checkpoint",
        ckpt.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--hex",
        "--c-header",
        "--calibration-episodes",
        "1",
        "--eval-episodes",
        "2",
        "--kilobot-episodes",
        "1",
        "--json",
    ]));
    for f in ["p.kpol", "p.hex", "p.h", "p.manifest.json", "p.report.json"] {
        assert!(dir.path().join("exported").join(f).exists(), "{f}");
    }
    assert_eq!(x["figures"]["paper_world"]["episodes"], 2);
    assert_eq!(x["figures"]["kilobot_world"]["episodes"], 1);
    assert_eq!(x["figures"]["goals"].as_array().map(Vec::len), Some(2));
    let human = run(&["inspect", out.to_str().unwrap()]);
    assert!(human.status.success());
    assert!(String::from_utf8_lossy(&human.stdout).contains("valid policy image"));

    let e = json(&run(&[
        "eval",
        "--baseline",
        "random",
        "--task",
        "localization",
        "--agents",
        "6",
        "--episodes",
        "2",
        "--json",
    ]));
    assert!(e["localized_fraction_at_end"].is_number(), "{e}");

    // Resume to more episodes continues the same directory.
    let r = json(&run(&[
        "train",
        "--resume",
        "--out",
        run_dir.to_str().unwrap(),
        "--episodes",
        "6",
        "--json",
    ]));
    assert_eq!(r["episodes"], 6);
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    std::fs::write(p("bad.toml"), "batch = [").unwrap();
    assert_bad_input(&run(&["train", "--config", &p("bad.toml")]), "config");
    std::fs::write(p("typo.toml"), "bacth = 3").unwrap();
    assert_bad_input(&run(&["train", "--config", &p("typo.toml")]), "bacth");
    assert_bad_input(
        &run(&["train", "--config", &p("missing.toml")]),
        "missing.toml",
    );
    assert_bad_input(
        &run(&["eval", "--checkpoint", &p("missing.safetensors")]),
        "missing",
    );
    std::fs::write(p("junk.safetensors"), b"not a checkpoint").unwrap();
    assert_bad_input(
        &run(&["eval", "--checkpoint", &p("junk.safetensors")]),
        "junk",
    );
    std::fs::write(p("junk.kpol"), b"KPOL\x01\x00garbage").unwrap();
    assert_bad_input(&run(&["eval", "--policy", &p("junk.kpol")]), "junk.kpol");
    // The ablation masks a float actor's inputs; an image runs as it is.
    let shipped_image = concat!(env!("CARGO_MANIFEST_DIR"), "/../policies/localization.kpol");
    assert_bad_input(
        &run(&[
            "eval",
            "--policy",
            shipped_image,
            "--observation",
            "no-communication",
        ]),
        "--observation",
    );
    // A start square must fit the task's torus (20 u for the graph task).
    for side in ["0", "-1", "21", "nan"] {
        let flag = format!("--start-square={side}");
        assert_bad_input(
            &run(&["eval", "--baseline", "random", "--episodes", "1", &flag]),
            "--start-square",
        );
    }
    // A broken `--against` file is named, whichever file comes first.
    assert_bad_input(
        &run(&[
            "eval",
            "--baseline",
            "random",
            "--episodes",
            "1",
            "--against",
            &p("junk.kpol"),
        ]),
        "junk.kpol",
    );
    assert_bad_input(
        &run(&["eval", "--baseline", "no-communication"]),
        "no-communication",
    );
    assert_bad_input(
        &run(&["train", "--resume", "--out", &p("nothing")]),
        "nothing",
    );
    assert_eq!(run(&["train", "--agents", "many"]).status.code(), Some(2));

    // `inspect`: one line `error: FILE: reason`, exit 2.
    let image =
        sim_harness::kilobot::random_policy_image(policy_format::TaskKind::Graph, &[8], 2).unwrap();
    let mut crc = image.clone();
    crc[30] ^= 1;
    let mut magic = image.clone();
    magic[1] = 0;
    std::fs::write(p("crc.kpol"), &crc).unwrap();
    std::fs::write(p("short.kpol"), &image[..100]).unwrap();
    std::fs::write(p("magic.kpol"), &magic).unwrap();
    for (file, reason) in [
        ("crc.kpol", "CRC mismatch"),
        ("short.kpol", "truncated"),
        ("magic.kpol", "bad magic"),
        ("absent.kpol", "No such file"),
    ] {
        let out = run(&["inspect", &p(file)]);
        assert_bad_input(&out, &format!("error: {}: {reason}", p(file)));
        assert!(out.stdout.is_empty());
    }
    assert_bad_input(
        &run(&["export", "--checkpoint", &p("missing.safetensors")]),
        "missing.safetensors",
    );
}

#[test]
fn bench_env_prints_its_figure() {
    let e = json(&run(&[
        "bench-env",
        "--task",
        "graph",
        "--agents",
        "4",
        "--envs",
        "2",
        "--steps",
        "20",
        "--json",
    ]));
    assert!(e["agent_steps_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(e["envs"], 2);
}

fn shipped(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../policies")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

/// `firmware-vs-float` on a shipped image: the manifest leads to its float checkpoint, the JSON
/// holds both Kilobot-world returns, their ratio and the verdict, and the exit status follows the verdict.
#[test]
fn firmware_vs_float_gates_the_firmware_against_its_float_checkpoint() {
    let policy = shipped("graph-4.kpol");
    // The command's old name still works.
    let old = json(&run(&[
        "fitl",
        "--policy",
        &policy,
        "--episodes",
        "1",
        "--max-loss",
        "100",
        "--json",
    ]));
    assert_eq!(old["pass"], true, "{old}");
    let fitl = |extra: &[&str]| {
        let mut args = vec!["firmware-vs-float", "--policy", policy.as_str()];
        args.extend_from_slice(extra);
        if !extra.contains(&"--episodes") {
            args.extend(["--episodes", "3"]);
        }
        run(&args)
    };
    let parse = |out: &Output| -> serde_json::Value {
        serde_json::from_str(&String::from_utf8_lossy(&out.stdout)).expect("JSON")
    };
    // Seed 3: the firmware scores 124 % of float on these 3 episodes; seed 7: 84 %.
    let x = json(&fitl(&["--seed", "3", "--json"]));
    let (firmware, float) = (
        x["firmware"]["mean_return"].as_f64().unwrap(),
        x["float"]["mean_return"].as_f64().unwrap(),
    );
    let ratio = x["firmware_to_float"].as_f64().unwrap();
    assert!((ratio - firmware / float).abs() < 1e-12);
    assert!(ratio >= 0.95 && x["pass"] == true, "{x}");
    assert_eq!(x["checkpoint_is_source"], true);
    assert!(x["checkpoint"]
        .as_str()
        .unwrap()
        .ends_with("graph-4.safetensors"));
    assert_eq!(
        (x["agents"].as_u64(), x["firmware"]["episodes"].as_u64()),
        (Some(4), Some(3))
    );

    let fail = fitl(&["--seed", "7", "--json"]);
    assert_eq!(fail.status.code(), Some(1));
    let y = parse(&fail);
    assert!(
        y["firmware_to_float"].as_f64().unwrap() < 0.95 && y["pass"] == false,
        "{y}"
    );
    assert!(String::from_utf8_lossy(&fail.stderr).contains("more than 5 % below"));
    // The same episodes pass when the loss is allowed.
    let allowed = fitl(&["--seed", "7", "--max-loss", "50"]);
    assert!(allowed.status.success());
    assert!(String::from_utf8_lossy(&allowed.stdout).contains("PASS"));

    // A checkpoint that is not the image's source is refused (exit 2) unless the user says
    // so: then one of another task is still bad input, and one of the same shape runs, with
    // a warning.
    let g6 = shipped("graph-6.safetensors");
    assert_bad_input(
        &fitl(&["--checkpoint", &g6, "--episodes", "1", "--max-loss", "100"]),
        "not the image's source",
    );
    let foreign = "--allow-foreign-checkpoint";
    let loc = shipped("localization.safetensors");
    assert_bad_input(
        &fitl(&["--checkpoint", &loc, foreign]),
        "Localization checkpoint",
    );
    let other = fitl(&[
        "--checkpoint",
        &g6,
        foreign,
        "--episodes",
        "1",
        "--max-loss",
        "100",
    ]);
    assert!(other.status.success());
    assert!(String::from_utf8_lossy(&other.stderr).contains("not the checkpoint"));
    assert_bad_input(&fitl(&["--max-loss", "120"]), "not a percentage");
}
