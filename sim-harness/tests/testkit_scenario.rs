//! The testkit's builder and assertion helpers: a scenario on a random image round-trips
//! through the same episode loop as evaluation, reports one row per step and a trace per
//! robot; failed checks say what, how much, the seed and the per-step table; placed robots,
//! tick-limited runs and trace files work.

use policy_format::TaskKind;
use sim_harness::kilobot::eval::{check_image, run_episode};
use sim_harness::kilobot::{random_policy_image, ChannelEventKind, KilobotConfig, SharedImage};
use sim_harness::testkit::{Record, Scenario, ScenarioError, Stop, Trace};

#[test]
fn a_scenario_matches_the_evaluation_episode_of_its_seed() {
    let image = random_policy_image(TaskKind::Graph, &[16], 4).unwrap();
    let report = Scenario::graph()
        .policy(image.clone())
        .robots(5)
        .seed(11)
        .run_steps(30)
        .unwrap();
    assert_eq!(report.rows.len(), 30);
    assert_eq!(report.robots.len(), 5);
    assert_eq!(report.summary.stop, Stop::Steps(30));
    assert!(report.rows.windows(2).all(|w| w[0].tick <= w[1].tick));
    let edges: Vec<f64> = report.rows.iter().map(|r| r.edges as f64).collect();
    assert_eq!(edges, report.episode.state_at);
    // The same episode through kilobot::eval.
    let config = KilobotConfig {
        episode_steps: 30,
        ..KilobotConfig::default()
    };
    let bounds = check_image(&image, TaskKind::Graph).unwrap();
    let shared = SharedImage::new(&image);
    let direct = run_episode(
        &shared,
        &bounds,
        &config,
        TaskKind::Graph,
        5,
        11,
        &mut || {},
    )
    .unwrap();
    assert_eq!(direct, report.episode);
    // Traces: tick 0 and every tick after it.
    for (i, t) in report.robots.iter().enumerate() {
        assert_eq!(t.id as usize, i + 1);
        assert_eq!(t.points.len() as u32, report.episode.ticks + 1);
        assert_eq!(t.points[0].tick, 0);
    }
    report.assert_all_running().assert_edges_at_least(30, 0);
}

#[test]
fn failed_checks_print_the_assertion_the_seed_and_the_table() {
    let report = Scenario::graph()
        .random_policy(&[8], 2)
        .in_box(140.0)
        .robots(4)
        .seed(1234)
        .run_steps(25)
        .unwrap();
    let f = report.check_edges_at_least(20, 50).unwrap_err();
    let text = f.to_string();
    assert!(text.contains("edges at step 20 >= 50"), "{text}");
    assert!(text.contains("short by"), "{text}");
    assert!(text.contains("seed 1234"), "{text}");
    assert!(text.contains("step   tick  edges"), "{text}");
    assert!(
        text.lines()
            .any(|l| l.trim_start().starts_with('>') && l.split_whitespace().nth(1) == Some("20")),
        "{text}"
    );
    let f = report.check_edges_at_least(99, 0).unwrap_err();
    assert!(
        f.measured.contains("never reached (25 steps completed)"),
        "{f}"
    );
    assert!(report.check_collisions_at_most(u64::MAX).is_ok());
    assert!(report.check_return_at_least(1e9).is_err());
    assert!(report.check_lost_fraction_at_most(1.0).is_ok());
    // The assert_ form panics with the same text.
    let caught = std::panic::catch_unwind(|| {
        report.assert_delivered_at_least(u64::MAX);
    })
    .unwrap_err();
    let msg = caught.downcast_ref::<String>().unwrap();
    assert!(
        msg.contains("messages delivered >= 18446744073709551615"),
        "{msg}"
    );
    assert!(msg.contains("seed 1234"), "{msg}");
}

#[test]
fn a_bad_image_is_refused_and_a_wrong_task_too() {
    let err = Scenario::graph().run_steps(5).unwrap_err();
    assert!(matches!(err, ScenarioError::NoPolicy));
    let err = Scenario::graph()
        .policy(b"nope".to_vec())
        .run_steps(5)
        .unwrap_err();
    assert!(err.to_string().contains("bad policy image"), "{err}");
    let loc = random_policy_image(TaskKind::Localization, &[8], 1).unwrap();
    let err = Scenario::graph().policy(loc).run_steps(5).unwrap_err();
    assert!(err.to_string().contains("Localization policy"), "{err}");
}

#[test]
fn placed_robots_on_a_torus_run_for_ticks_in_an_ideal_world() {
    // Three robots 40 mm apart (2.3 u: inside the edge band) hear each other at once.
    let report = Scenario::graph()
        .random_policy(&[8], 5)
        .on_torus(300.0)
        .robot_at(100.0, 100.0, 0.0)
        .robot_at(140.0, 100.0, 1.0)
        .robot_at(120.0, 135.0, 2.0)
        .ideal()
        .sample_every(10)
        .run_ticks(200)
        .unwrap();
    assert_eq!(report.summary.robots, 3);
    assert_eq!(report.episode.ticks, 200);
    assert_eq!(report.robots[0].points.len(), 21);
    let p = report.robots[1].points[0].pose;
    assert_eq!((p.pos.x, p.pos.y, p.heading), (140.0, 100.0, 1.0));
    assert!(!report.rows.is_empty());
    let m = report.messages();
    assert_eq!(m.lost, 0);
    assert!(m.delivered > 0);
    report.assert_lost_fraction_at_most(0.0);
}

#[test]
fn a_localization_scenario_with_a_placed_beacon_localizes() {
    let report = Scenario::localization()
        .random_policy(&[8], 3)
        .in_box(200.0)
        .robot_at(60.0, 100.0, 0.0)
        .robot_at(150.0, 100.0, 0.0)
        .beacon_at(100.0, 100.0)
        .ideal()
        .run_steps(10)
        .unwrap();
    // Both start 40 and 50 mm from the beacon: within the 70 mm radius at the first step.
    report.assert_localized_at_least(1, 2);
    assert_eq!(report.episode.localized_fraction, 1.0);
}

#[test]
fn a_trace_file_decodes_and_matches_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scenario.kbt");
    let report = Scenario::graph()
        .random_policy(&[8], 6)
        .in_box(150.0)
        .robots(4)
        .seed(3)
        .trace_file(&path)
        .run_steps(8)
        .unwrap();
    assert_eq!(report.trace_file.as_deref(), Some(path.as_path()));
    let trace = Trace::read(&path).unwrap();
    assert_eq!(trace.header.task, TaskKind::Graph);
    assert_eq!(trace.header.agents, 4);
    assert_eq!(trace.header.seed, 3);
    assert!(matches!(trace.records[0], Record::Episode { seed: 3, .. }));
    assert!(matches!(
        trace.records.last(),
        Some(Record::EpisodeEnd { .. })
    ));
    assert_eq!(trace.ticks().count() as u32, report.episode.ticks);
    let m = report.messages();
    assert_eq!(trace.count_messages(ChannelEventKind::Sent) as u64, m.sent);
    assert_eq!(trace.count_messages(ChannelEventKind::Lost) as u64, m.lost);
    assert_eq!(
        trace.count_messages(ChannelEventKind::Delivered) as u64,
        m.delivered
    );
    let corrupted = trace
        .ticks()
        .flat_map(|(_, _, msgs)| msgs)
        .filter(|m| m.corrupted)
        .count() as u64;
    assert_eq!(corrupted, m.corrupted);
    // The last tick's poses and motors are the report's.
    let (tick, robots, _) = trace.ticks().last().unwrap();
    let last = report.robots[0].points.last().unwrap();
    assert_eq!(tick + 1, last.tick);
    assert_eq!(robots[0].x_mm, last.pose.pos.x as f32);
    assert_eq!((robots[0].left, robots[0].right), last.motors);
    // A truncated or foreign file is refused.
    let bytes = std::fs::read(&path).unwrap();
    assert!(Trace::decode(&bytes[..bytes.len() - 3]).is_err());
    assert!(Trace::decode(b"not a trace").is_err());
}
