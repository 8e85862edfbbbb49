//! Same seed, same bits: two evaluations (and two worlds tick by tick) with one seed are
//! identical; another seed differs. Also sanity of the episode bookkeeping.

use policy_format::TaskKind;
use sim_harness::kilobot::eval::REPORT_STEPS;
use sim_harness::kilobot::{evaluate, random_policy_image, KilobotConfig, SharedImage, World};

fn short() -> KilobotConfig {
    KilobotConfig {
        episode_steps: 60,
        ..KilobotConfig::default()
    }
}

#[test]
fn evaluations_with_one_seed_are_bit_identical() {
    for task in [TaskKind::Graph, TaskKind::Localization] {
        let image = random_policy_image(task, &[24], 5).unwrap();
        let a = evaluate(&image, &short(), task, 5, 2, 77).unwrap();
        let b = evaluate(&image, &short(), task, 5, 2, 77).unwrap();
        let bits = |r: &sim_harness::kilobot::EvalReport| -> Vec<u64> {
            r.returns.iter().map(|x| x.to_bits()).collect()
        };
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        let c = evaluate(&image, &short(), task, 5, 2, 78).unwrap();
        assert_ne!(bits(&a), bits(&c), "another seed should give another run");
    }
}

#[test]
fn worlds_with_one_seed_agree_tick_by_tick() {
    let image = SharedImage::new(&random_policy_image(TaskKind::Graph, &[24], 6).unwrap());
    let config = KilobotConfig::default();
    let mut a = World::new(&image, &config, TaskKind::Graph, 6, 9).unwrap();
    let mut b = World::new(&image, &config, TaskKind::Graph, 6, 9).unwrap();
    for _ in 0..500 {
        a.tick();
        b.tick();
        for (ra, rb) in a.robots().iter().zip(b.robots()) {
            assert_eq!(ra.pose.pos.x.to_bits(), rb.pose.pos.x.to_bits());
            assert_eq!(ra.pose.pos.y.to_bits(), rb.pose.pos.y.to_bits());
            assert_eq!(ra.pose.heading.to_bits(), rb.pose.heading.to_bits());
            assert_eq!(ra.command, rb.command);
        }
    }
    assert_eq!(a.channel_stats(), b.channel_stats());
}

#[test]
fn reports_carry_the_paper_figures() {
    let graph = random_policy_image(TaskKind::Graph, &[24], 7).unwrap();
    let config = KilobotConfig {
        episode_steps: 150,
        ..KilobotConfig::default()
    };
    let r = evaluate(&graph, &config, TaskKind::Graph, 4, 2, 1).unwrap();
    assert_eq!(r.returns.len(), 2);
    let edges = r.edges_per_step_at.as_ref().unwrap();
    let keys: Vec<&str> = edges.keys().map(|k| k.as_str()).collect();
    assert_eq!(keys, ["150", "50"]);
    assert!(REPORT_STEPS.contains(&150));
    // Seconds beside control steps: step 50 ends before step 150, both within the episode,
    // and the state at 50 s is reported since every episode lasted longer.
    let (s50, s150) = (r.seconds_at_step["50"], r.seconds_at_step["150"]);
    assert!(0.0 < s50 && s50 < s150 && s150 <= r.mean_episode_seconds + 1e-9);
    let by_time = r.edges_at_seconds.as_ref().unwrap();
    assert!(r.mean_episode_seconds > 50.0 && by_time.contains_key("50"));
    assert!(
        by_time
            .keys()
            .all(|k| k.parse::<f64>().unwrap() <= r.mean_episode_seconds),
        "{by_time:?}"
    );
    assert_eq!(r.truncated_episodes, 0);
    assert!(r.localized_fraction_at_end.is_none());
    let mean = r.returns.iter().sum::<f64>() / 2.0;
    assert!((r.mean_return - mean).abs() < 1e-9);
    assert!(r.messages.sent > 0);

    let loc = random_policy_image(TaskKind::Localization, &[24], 7).unwrap();
    let r = evaluate(&loc, &config, TaskKind::Localization, 4, 1, 1).unwrap();
    let f = r.localized_fraction_at_end.unwrap();
    assert!((0.0..=1.0).contains(&f));
    assert!(r.edges_per_step_at.is_none());
    assert!(r.edges_at_seconds.is_none() && r.localized_at_seconds.is_some());
}
