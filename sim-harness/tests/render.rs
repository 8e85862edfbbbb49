//! Episode rendering end to end: short episodes of a random image in both worlds, into a
//! temporary folder; the PNGs and the GIF must exist, decode, have the requested size, show more
//! than one colour, and the GIF must hold one frame per scheduled step. The counts drawn must
//! be the world's own.

use sim_harness::kilobot::random_policy_image;
use sim_harness::paper::{run_episodes_i8, TaskKind, WorldSpec};
use sim_harness::render::{
    frame_steps, render_episode, RenderError, RenderOptions, RenderOutput, RenderWorld,
};
use std::collections::HashSet;
use std::fs::File;
use std::path::Path;
use std::process::Command;

fn image(task: TaskKind) -> Vec<u8> {
    random_policy_image(task, &[8], 3).expect("random image")
}

/// Decodes a PNG: (width, height, distinct colours).
fn png_info(path: &Path) -> (u32, u32, usize) {
    let decoder = png::Decoder::new(File::open(path).expect("png exists"));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png data");
    let px = info.color_type.samples();
    let colours: HashSet<&[u8]> = buf[..info.buffer_size()].chunks_exact(px).collect();
    (info.width, info.height, colours.len())
}

/// Decodes a GIF: (width, height, frames, most distinct colours in a frame).
fn gif_info(path: &Path) -> (u16, u16, usize, usize) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(File::open(path).expect("gif exists"))
        .expect("gif header");
    let (w, h) = (decoder.width(), decoder.height());
    let (mut frames, mut colours) = (0, 0);
    while let Some(frame) = decoder.read_next_frame().expect("gif frame") {
        assert_eq!((frame.width, frame.height), (w, h), "full-size frames");
        let c: HashSet<&[u8]> = frame.buffer.chunks_exact(4).collect();
        colours = colours.max(c.len());
        frames += 1;
    }
    (w, h, frames, colours)
}

fn check_files(out: &RenderOutput, size: u32, expected_frames: usize) {
    assert_eq!(out.frames.len(), expected_frames);
    assert_eq!(out.frame_stats.len(), expected_frames);
    for f in &out.frames {
        let (w, h, colours) = png_info(f);
        assert_eq!((w, h), (size, size), "{}", f.display());
        assert!(colours > 1, "{} is one colour", f.display());
    }
    let gif = out.gif.as_ref().expect("gif written");
    let (w, h, frames, colours) = gif_info(gif);
    assert_eq!((w as u32, h as u32), (size, size));
    assert_eq!(frames, expected_frames);
    assert_eq!(out.gif_frames, expected_frames);
    assert!(colours > 1, "the GIF is one colour");
}

fn options(dir: &Path, task: TaskKind, world: RenderWorld) -> RenderOptions {
    let mut o = RenderOptions::new(task, 6);
    o.world = world;
    o.seed = 5;
    o.size = 96;
    o.frames_dir = Some(dir.join("frames"));
    o.gif = Some(dir.join("episode.gif"));
    o
}

#[test]
fn frame_schedule_includes_both_ends() {
    assert_eq!(frame_steps(12, 4), vec![0, 4, 8, 12]);
    assert_eq!(frame_steps(10, 4), vec![0, 4, 8, 10]);
    assert_eq!(frame_steps(3, 1), vec![0, 1, 2, 3]);
    assert_eq!(frame_steps(5, 100), vec![0, 5]);
}

#[test]
fn paper_graph_episode_renders_and_counts_the_worlds_edges() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = image(TaskKind::Graph);
    let mut opts = options(dir.path(), TaskKind::Graph, RenderWorld::Paper);
    opts.agents = 16;
    opts.steps = Some(12);
    opts.every = 4;
    let mut calls = 0;
    let out = render_episode(&bytes, &opts, &mut || calls += 1).unwrap();
    assert_eq!(calls, 12, "one progress tick per step");
    assert_eq!(out.steps, 12);
    check_files(&out, 96, 4);
    let steps: Vec<usize> = out.frame_stats.iter().map(|s| s.step).collect();
    assert_eq!(steps, frame_steps(12, 4));
    // The evaluator on the same seed (stream 0) sees the same edge counts.
    let view = policy_format::PolicyView::parse(&bytes[..]).unwrap();
    let meta = view.meta().clone();
    let spec = WorldSpec {
        obs: meta.obs,
        action: meta.action,
        horizon: 12,
        ..WorldSpec::paper(TaskKind::Graph, 16)
    };
    let len = spec.input_len();
    let mut scratch = firmware::inference::Scratch::<1024>::new();
    let report = run_episodes_i8(spec, 1, 5, &mut |x, rows, a| {
        for r in 0..rows {
            let q = firmware::inference::forward(
                &view,
                (&x[r * len..(r + 1) * len], &[]),
                &mut scratch,
            );
            a[2 * r..2 * r + 2].copy_from_slice(&q.to_real(&meta.action));
        }
    })
    .unwrap();
    assert!(
        out.frame_stats.iter().any(|s| s.edges > 0),
        "no edges to compare"
    );
    for s in &out.frame_stats {
        assert_eq!(s.edges as u32, report.edges[0][s.step], "step {}", s.step);
    }
}

#[test]
fn paper_localization_episode_renders_with_a_last_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path(), TaskKind::Localization, RenderWorld::Paper);
    opts.steps = Some(10);
    opts.every = 4;
    let out = render_episode(&image(TaskKind::Localization), &opts, &mut || {}).unwrap();
    check_files(&out, 96, 4);
    assert_eq!(out.frame_stats.last().unwrap().step, 10);
    assert!(out.frame_stats.iter().all(|s| s.localized.is_some()));
}

#[test]
fn kilobot_episode_renders_one_frame_per_control_step() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path(), TaskKind::Graph, RenderWorld::Kilobot);
    opts.steps = Some(3);
    opts.every = 1;
    opts.size = 80;
    let out = render_episode(&image(TaskKind::Graph), &opts, &mut || {}).unwrap();
    check_files(&out, 80, 4);
}

#[test]
fn bad_input_is_an_input_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let graph = image(TaskKind::Graph);
    let base = options(dir.path(), TaskKind::Localization, RenderWorld::Paper);
    let input_error = |o: &RenderOptions, bytes: &[u8]| {
        matches!(
            render_episode(bytes, o, &mut || {}),
            Err(RenderError::Input(_) | RenderError::Option(_))
        )
    };
    assert!(input_error(&base, &graph), "task mismatch");
    assert!(input_error(&base, b"not an image"), "garbage image");
    let kilobot = RenderOptions {
        world: RenderWorld::Kilobot,
        ..base.clone()
    };
    assert!(input_error(&kilobot, &graph), "task mismatch (Kilobot)");
    let graph_opts = RenderOptions {
        task: TaskKind::Graph,
        ..base.clone()
    };
    assert!(input_error(
        &RenderOptions {
            every: 0,
            ..graph_opts.clone()
        },
        &graph
    ));
    assert!(input_error(
        &RenderOptions {
            size: 8,
            ..graph_opts.clone()
        },
        &graph
    ));
    assert!(input_error(
        &RenderOptions {
            agents: 0,
            ..graph_opts.clone()
        },
        &graph
    ));
    let nowhere = RenderOptions {
        frames_dir: None,
        gif: None,
        ..graph_opts
    };
    assert!(input_error(&nowhere, &graph));
    assert!(!dir.path().join("episode.gif").exists());
    assert!(!dir.path().join("frames").exists());
}

#[test]
fn cli_renders_with_json_and_rejects_bad_input_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let policy = dir.path().join("graph.kpol");
    std::fs::write(&policy, image(TaskKind::Graph)).unwrap();
    let exe = env!("CARGO_BIN_EXE_sim-harness");
    let out_dir = dir.path().join("out");
    let run = Command::new(exe)
        .args(["render", "--task", "graph", "--agents", "4", "--steps", "6"])
        .args(["--every", "3", "--size", "72", "--json", "--policy"])
        .arg(&policy)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(json["frames"].as_array().unwrap().len(), 3);
    assert_eq!(json["gif_frames"], 3);
    assert!(out_dir.join("episode.gif").exists());
    assert!(out_dir.join("frame-000.png").exists());

    let bad = Command::new(exe)
        .args(["render", "--task", "localization", "--policy"])
        .arg(&policy)
        .arg("--out")
        .arg(dir.path().join("bad"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    let flag = Command::new(exe)
        .args(["render", "--task", "graph", "--every", "0", "--policy"])
        .arg(&policy)
        .output()
        .unwrap();
    assert_eq!(flag.status.code(), Some(2));
}
