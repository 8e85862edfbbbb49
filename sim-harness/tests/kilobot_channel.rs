//! The IR channel delivers what it is configured to: the loss rate (binomial tolerance), the
//! ARGoS contention probability 1/(k+1), Kilombo's distance model rounded to mm, range, and
//! corruption that the firmware's CRC rejects.

use firmware::message::{KiloMessage, Payload};
use policy_format::TaskKind;
use sim_harness::kilobot::arena::{Arena, Point};
use sim_harness::kilobot::channel::{Channel, Node};
use sim_harness::kilobot::world::Layout;
use sim_harness::kilobot::{
    random_policy_image, Boundary, ChannelConfig, KilobotConfig, Pose, SharedImage, World,
};
use sim_harness::rng::stream;

fn arena() -> Arena {
    Arena {
        boundary: Boundary::Walls,
        side_mm: 1000.0,
    }
}

fn node(x: f64, y: f64, id: u16) -> Node {
    Node {
        pos: Point::new(x, y),
        message: KiloMessage::encode(Payload {
            sender: id,
            flags: 0,
        }),
        receives: true,
    }
}

/// `n` nodes on a 30 mm circle (all within 70 mm of each other).
fn cluster(n: usize) -> Vec<Node> {
    (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            node(500.0 + 30.0 * a.cos(), 500.0 + 30.0 * a.sin(), i as u16 + 1)
        })
        .collect()
}

/// |observed - p| within 4.5 binomial standard deviations.
fn assert_rate(successes: u64, trials: u64, p: f64, what: &str) {
    assert!(trials > 1000, "{what}: only {trials} trials");
    let observed = successes as f64 / trials as f64;
    let sd = (p * (1.0 - p) / trials as f64).sqrt();
    assert!(
        (observed - p).abs() <= 4.5 * sd,
        "{what}: observed {observed:.4} over {trials} trials, expected {p} ± {:.4}",
        4.5 * sd
    );
}

#[test]
fn the_configured_loss_rate_is_what_the_channel_delivers() {
    for p in [0.1, 0.3, 0.75] {
        let config = ChannelConfig {
            loss_probability: p,
            contention: false,
            ..ChannelConfig::ideal()
        };
        let nodes = cluster(8);
        let mut channel = Channel::new(config, nodes.len(), stream(11, 1));
        let mut handed = 0u64;
        for now in 0..4000 {
            channel.tick(now, &arena(), &nodes, |_| {
                handed += 1;
                true
            });
        }
        let s = *channel.stats();
        assert_eq!(s.receptions, s.lost + s.delivered);
        assert_eq!(handed, s.delivered);
        assert_rate(s.lost, s.receptions, p, &format!("loss {p}"));
        // Every node broadcasts once per period.
        assert_eq!(s.sent, nodes.len() as u64 * 4000 / 16);
    }
}

#[test]
fn contention_lets_a_sender_through_with_probability_one_over_k_plus_one() {
    for n in 2..=5usize {
        let nodes = cluster(n);
        let mut channel = Channel::new(ChannelConfig::default(), n, stream(12, n as u64));
        for now in 0..6000 {
            // Everyone attempts every tick: k = n - 1 for every attempt.
            for i in 0..n {
                channel.set_next_attempt(i, now);
            }
            channel.tick(now, &arena(), &nodes, |_| true);
        }
        let s = channel.stats();
        let k = n - 1;
        assert_eq!(s.attempts_by_contenders[k], s.attempts);
        assert_rate(
            s.sent_by_contenders[k],
            s.attempts_by_contenders[k],
            1.0 / n as f64,
            &format!("k = {k}"),
        );
        assert_eq!(s.collided, s.attempts - s.sent);
    }
}

#[test]
fn contention_only_counts_senders_in_range() {
    // Two pairs 300 mm apart: each sender has exactly one contender.
    let nodes = vec![
        node(100.0, 100.0, 1),
        node(140.0, 100.0, 2),
        node(400.0, 100.0, 3),
        node(440.0, 100.0, 4),
    ];
    let mut channel = Channel::new(ChannelConfig::default(), 4, stream(13, 0));
    for now in 0..3000 {
        (0..4).for_each(|i| channel.set_next_attempt(i, now));
        channel.tick(now, &arena(), &nodes, |_| true);
    }
    let s = channel.stats();
    assert_eq!(s.attempts_by_contenders[1], s.attempts);
    assert_rate(s.sent_by_contenders[1], s.attempts, 0.5, "pairs");
}

#[test]
fn distance_estimates_follow_kilombos_model_rounded_to_millimetres() {
    let mut ideal = Channel::new(ChannelConfig::ideal(), 2, stream(14, 0));
    for d in [33.0, 40.4, 40.6, 52.5, 69.9] {
        assert_eq!(ideal.estimate(1, d), d.round() as u16);
    }
    let mut config = ChannelConfig::default();
    config.distance.alpha = 1.1;
    let mut noisy = Channel::new(config, 2, stream(14, 1));
    let d = 60.0;
    let samples: Vec<f64> = (0..20_000).map(|_| noisy.estimate(1, d) as f64).collect();
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    let sd =
        (samples.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / samples.len() as f64).sqrt();
    let expected = 1.1 * (d - 33.0) + 33.0;
    let t = (d - 33.0) / (70.0 - 33.0);
    let sigma = 3.0 * (0.25 + 0.75 * t);
    assert!(
        (mean - expected).abs() < 0.1,
        "mean {mean}, expected {expected}"
    );
    // Rounding adds 1/12 mm² of variance.
    let expected_sd = (sigma * sigma + 1.0 / 12.0).sqrt();
    assert!(
        (sd - expected_sd).abs() < 0.1,
        "sd {sd}, expected {expected_sd}"
    );
}

#[test]
fn only_receivers_in_range_hear_a_broadcast() {
    let nodes = vec![
        node(100.0, 100.0, 1),
        node(169.0, 100.0, 2),
        node(171.0, 100.0, 3),
    ];
    let mut channel = Channel::new(ChannelConfig::ideal(), 3, stream(15, 0));
    let mut heard = [[0u32; 3]; 3];
    for now in 0..160 {
        channel.tick(now, &arena(), &nodes, |rx| {
            heard[rx.to][rx.from] += 1;
            true
        });
    }
    assert_eq!(heard[1][0], 10, "69 mm is in range");
    assert_eq!(heard[2][0], 0, "71 mm is out of range");
    assert_eq!(heard[2][1], 10);
}

#[test]
fn corrupted_messages_are_rejected_by_the_firmware_crc() {
    let image = SharedImage::new(&random_policy_image(TaskKind::Graph, &[16], 4).unwrap());
    let mut config = KilobotConfig::ideal();
    config.channel.corruption_probability = 1.0;
    let robots = (0..4)
        .map(|i| Pose {
            pos: Point::new(150.0 + 40.0 * (i % 2) as f64, 150.0 + 40.0 * (i / 2) as f64),
            heading: 0.0,
        })
        .collect();
    let layout = Layout {
        robots,
        beacon: None,
    };
    let mut world = World::with_layout(&image, &config, TaskKind::Graph, &layout, 1).unwrap();
    for _ in 0..200 {
        world.tick();
        for r in world.robots() {
            assert!(r.firmware.controller.neighbours().is_empty());
        }
    }
    let s = world.channel_stats();
    assert!(s.receptions > 100);
    assert_eq!(s.corrupted, s.receptions);
    assert_eq!(s.rejected, s.corrupted);
    assert_eq!(s.delivered, 0);
}
