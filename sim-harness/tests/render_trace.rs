//! Trace replay rendering: record a short run (a scenario, and an evaluation through the
//! `TraceWriter` observer), then draw it from the trace alone. The frames must follow the tick
//! schedule, the GIF must decode with one frame each, the figures drawn must be the run's, and
//! a missing, foreign, old or corrupt trace must be one clear error (exit code 2 on the CLI)
//! that writes nothing.

use policy_format::TaskKind;
use sim_harness::kilobot::{self, random_policy_image, KilobotConfig};
use sim_harness::render::{
    frame_steps, render_trace, render_trace_file, trace_frames, RenderError, TraceRenderOptions,
};
use sim_harness::testkit::{Record, Scenario, Trace, TraceWriter};
use std::fs::File;
use std::path::Path;
use std::process::Command;

/// Decodes a GIF: (width, height, frames).
fn gif_info(path: &Path) -> (u16, u16, usize) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(File::open(path).expect("gif exists"))
        .expect("gif header");
    let (w, h) = (decoder.width(), decoder.height());
    let mut frames = 0;
    while let Some(frame) = decoder.read_next_frame().expect("gif frame") {
        assert_eq!((frame.width, frame.height), (w, h), "full-size frames");
        frames += 1;
    }
    (w, h, frames)
}

fn options(dir: &Path, every: u32) -> TraceRenderOptions {
    TraceRenderOptions {
        every,
        size: 96,
        frames_dir: Some(dir.join("frames")),
        gif: Some(dir.join("trace.gif")),
        ..TraceRenderOptions::default()
    }
}

#[test]
fn a_scenario_trace_replays_its_ticks_edges_and_messages() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scenario.kbt");
    let report = Scenario::graph()
        .random_policy(&[8], 6)
        .in_box(150.0)
        .robots(4)
        .seed(3)
        .trace_file(&path)
        .run_steps(3)
        .unwrap();
    let trace = Trace::read(&path).unwrap();
    assert_eq!(trace.header.comm_radius_mm, 70.0);
    assert_eq!(trace.header.edge_band_units, [1.5, 3.0]);
    let ticks = report.episode.ticks;

    let out = render_trace(&trace, &options(dir.path(), 40), &mut |_, _| {}).unwrap();
    let expected = frame_steps(ticks as usize, 40).len();
    assert_eq!((out.ticks, out.episode, out.episodes), (ticks, 0, 1));
    assert_eq!(out.frames.len(), expected);
    assert_eq!(out.frame_stats.len(), expected);
    assert!(out.frames.iter().all(|f| f.exists()));
    assert_eq!(out.frames[0].file_name().unwrap(), "frame-000.png");
    let gif = out.gif.as_ref().unwrap();
    assert_eq!(gif_info(gif), (96, 96, expected));
    assert_eq!(out.gif_frames, expected);
    let last = out.frame_stats.last().unwrap();
    assert_eq!((last.tick, last.control_step), (ticks, 3));

    // Every tick: the edges drawn at a step's tick are the report's, and the messages of all
    // frames add up to the run's.
    let every_tick = trace_frames(&trace, 0, 1).unwrap();
    assert_eq!(every_tick.len(), ticks as usize + 1);
    for row in &report.rows {
        let f = &every_tick[row.tick as usize];
        assert_eq!(f.tick, row.tick);
        assert_eq!(f.edges, row.edges, "step {}", row.step);
        assert!(f.control_step + 1 >= row.step, "step {}", row.step);
    }
    let sum = |g: fn(&sim_harness::render::trace::MessageCounts) -> u32| {
        every_tick
            .iter()
            .map(|f| g(&f.messages) as u64)
            .sum::<u64>()
    };
    let m = report.messages();
    assert_eq!(sum(|c| c.sent), m.sent);
    assert_eq!(sum(|c| c.delivered), m.delivered);
    assert_eq!(sum(|c| c.lost), m.lost);
    assert_eq!(sum(|c| c.corrupted), m.corrupted);
    assert!(m.delivered > 0, "the robots talked");
}

#[test]
fn an_evaluation_trace_replays_any_episode_on_a_torus() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("eval.kbt");
    let policy = random_policy_image(TaskKind::Localization, &[8], 4).unwrap();
    let mut config = KilobotConfig::default();
    config.arena.boundary = kilobot::Boundary::Torus;
    config.episode_steps = 3;
    let mut writer = TraceWriter::create(&path, 11, config.episode_steps).unwrap();
    let (_, episodes) = kilobot::evaluate_observed(
        &policy,
        &config,
        TaskKind::Localization,
        (3, 2, 11),
        &mut writer,
    )
    .unwrap();
    writer.finish().unwrap();
    let trace = Trace::read(&path).unwrap();
    assert!(trace.header.torus);
    let seed = match trace.episodes()[1][0] {
        Record::Episode { seed, .. } => seed,
        _ => unreachable!(),
    };

    let mut opts = options(dir.path(), 1000);
    opts.episode = 1;
    opts.frames_dir = None;
    let mut calls = 0;
    let out = render_trace(&trace, &opts, &mut |done, total| {
        calls += 1;
        assert!(done <= total);
    })
    .unwrap();
    assert_eq!((out.episode, out.episodes, out.episode_seed), (1, 2, seed));
    assert_eq!(out.ticks, episodes[1].ticks);
    assert!(out.frames.is_empty());
    let frames = frame_steps(out.ticks as usize, 1000).len();
    assert_eq!(calls, frames);
    assert_eq!(gif_info(out.gif.as_ref().unwrap()).2, frames);
    assert_eq!(out.task, "localization");
    // The paper's localization bit, recomputed from the recorded poses, is the run's.
    let localized = out.frame_stats.last().unwrap().localized.unwrap();
    assert_eq!(localized as f64 / 3.0, episodes[1].localized_fraction);

    opts.episode = 5;
    match render_trace(&trace, &opts, &mut |_, _| {}) {
        Err(RenderError::Input(m)) => assert!(m.contains("episodes 0..=1"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_foreign_old_and_corrupt_traces_are_one_line_errors_that_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.kbt");
    Scenario::graph()
        .random_policy(&[8], 6)
        .robots(3)
        .trace_file(&path)
        .run_steps(1)
        .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let write = |name: &str, b: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, b).unwrap();
        p
    };
    let mut old = bytes.clone();
    old[7] = 1;
    let cases = [
        (dir.path().join("missing.kbt"), "cannot read"),
        (
            write("foreign.kbt", b"GIF89a not a trace"),
            "not a Kilobot trace",
        ),
        (
            write("old.kbt", &old),
            "trace format version 1 is not supported",
        ),
        (
            write("cut.kbt", &bytes[..bytes.len() / 2]),
            "corrupt trace record at byte",
        ),
    ];
    let out = dir.path().join("out");
    for (p, expected) in &cases {
        let opts = options(&out, 31);
        match render_trace_file(p, &opts, &mut |_, _| {}) {
            Err(RenderError::Input(m)) => {
                assert!(m.contains(expected), "{}: {m}", p.display());
                assert!(m.contains(&*p.to_string_lossy()), "names the file: {m}");
                assert!(!m.contains('\n'), "one line: {m}");
            }
            other => panic!("{}: {other:?}", p.display()),
        }
        assert!(!out.exists(), "nothing written for {}", p.display());
    }
}

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sim-harness"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn cli_renders_a_trace_with_json_and_refuses_bad_input_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("run.kbt");
    let policy = dir.path().join("graph.kbp");
    std::fs::write(
        &policy,
        random_policy_image(TaskKind::Graph, &[8], 2).unwrap(),
    )
    .unwrap();
    let (trace_s, policy_s) = (trace.to_str().unwrap(), policy.to_str().unwrap());
    let run = cli(&[
        "run",
        "--policy",
        policy_s,
        "--task",
        "graph",
        "--agents",
        "3",
        "--episodes",
        "2",
        "--episode-steps",
        "2",
        "--seed",
        "4",
        "--trace",
        trace_s,
    ]);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let out_dir = dir.path().join("frames");
    let out = cli(&[
        "render",
        "--trace",
        trace_s,
        "--episode",
        "1",
        "--every",
        "100",
        "--size",
        "64",
        "--out",
        out_dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["episode"], 1);
    assert_eq!(v["episodes"], 2);
    let ticks = v["ticks"].as_u64().unwrap() as usize;
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), frame_steps(ticks, 100).len());
    assert_eq!(v["gif_frames"].as_u64().unwrap() as usize, frames.len());
    let gif = out_dir.join("episode.gif");
    assert_eq!(gif_info(&gif).2, frames.len());

    let garbage = dir.path().join("garbage.kbt");
    std::fs::write(&garbage, b"KBTRACE\x02\xff\xff\xff").unwrap();
    for args in [
        vec!["render", "--trace", garbage.to_str().unwrap()],
        vec!["render", "--trace", "/nonexistent/trace.kbt"],
        vec!["render", "--trace", trace_s, "--policy", policy_s],
        vec!["render", "--trace", trace_s, "--episode", "9"],
        // Refused before anything is rendered (into --out, not the default ./render).
        vec![
            "render",
            "--episode",
            "1",
            "--policy",
            policy_s,
            "--task",
            "graph",
            "--out",
            out_dir.to_str().unwrap(),
        ],
    ] {
        let out = cli(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
    }
}
