//! The real AVR firmware in the loop: robots 0 and 2 of a four-robot Kilobot world run the
//! `fitl` ELF in libsimavr, the others the host firmware. Every output of the simulated
//! chips must equal their host shadows' bit for bit, so the world must evolve exactly as an
//! all-host world from the same seed.
//!
//! Needs feature `avr` (libsimavr) and `cargo xtask avr-build` first:
//! `cargo xtask avr-build && cargo test -p sim-harness --features avr --test avr_in_the_loop`.
#![cfg(feature = "avr")]

use policy_format::TaskKind;
use sim_harness::kilobot::avr::{AvrFiles, AvrFirmware};
use sim_harness::kilobot::image::random_policy_image;
use sim_harness::kilobot::{KilobotConfig, Layout, Point, Pose, SharedImage, World};

const TICKS: u32 = 900;

fn close_layout() -> Layout {
    // Within IR range of each other, so messages flow from the first tick.
    let at = |x: f64, y: f64, heading: f64| Pose {
        pos: Point::new(x, y),
        heading,
    };
    Layout {
        robots: vec![
            at(150.0, 150.0, 0.3),
            at(195.0, 150.0, 2.0),
            at(150.0, 195.0, -1.0),
            at(195.0, 200.0, 3.0),
        ],
        beacon: None,
    }
}

fn files() -> AvrFiles {
    let files = AvrFiles::default_build();
    assert!(
        files.hex.exists() && files.elf.exists(),
        "{} missing: run `cargo xtask avr-build` first",
        files.hex.display()
    );
    files
}

#[test]
fn avr_robots_match_host_robots_bit_for_bit() {
    let policy = random_policy_image(TaskKind::Graph, &policy_format::FIRMWARE_ACTOR_HIDDEN, 11)
        .expect("image");
    avr_and_host_agree(&policy);
}

/// The same with a streaming image (format version 2): the chips keep the frames' codes in
/// their rings exactly as the host firmware does.
#[test]
fn avr_robots_run_a_streaming_image_bit_for_bit() {
    let policy = policy_format::quant::builtin_streaming_image(
        TaskKind::Graph,
        policy_format::FIRMWARE_STREAMING_CODE_WIDTH,
        &policy_format::FIRMWARE_ACTOR_HIDDEN,
        12,
    )
    .expect("image");
    let view = policy_format::PolicyView::parse(policy.as_slice()).unwrap();
    assert_eq!(view.meta().layout, policy_format::ActorLayout::Streaming);
    avr_and_host_agree(&policy);
}

fn avr_and_host_agree(policy: &[u8]) {
    let image = SharedImage::new(policy);
    let config = KilobotConfig::default();
    let layout = close_layout();
    let seed = 5;
    let mut mixed = World::with_layout(&image, &config, TaskKind::Graph, &layout, seed).unwrap();
    let mut host = World::with_layout(&image, &config, TaskKind::Graph, &layout, seed).unwrap();
    let files = files();
    for robot in [0, 2] {
        let cfg = mixed.robot_config(robot).unwrap();
        let avr = AvrFirmware::boot(&files, policy, &cfg).expect("boot in simavr");
        assert_eq!(avr.status(), 0, "the AVR refused the policy");
        mixed.attach_external(robot, Box::new(avr)).expect("attach");
    }
    for _ in 0..TICKS {
        mixed.tick();
        host.tick();
    }
    let stats = mixed.external_stats();
    assert_eq!(stats.error, None);
    assert_eq!(
        stats.mismatch_count, 0,
        "AVR and host firmware differ: {:#?}",
        stats.mismatches
    );
    assert_eq!(stats.robots, vec![0, 2]);
    assert_eq!(stats.passes, 2 * TICKS as u64);
    assert!(
        stats.receptions > 50,
        "only {} receptions",
        stats.receptions
    );
    for r in [0, 2] {
        let steps = mixed.robots()[r].firmware.controller.control_steps();
        assert!(steps >= 5, "robot {r} made only {steps} control steps");
    }
    // Same outputs, so the same world: poses, messages and contacts agree exactly.
    for (a, b) in mixed.robots().iter().zip(host.robots()) {
        assert_eq!(a.pose, b.pose);
        assert_eq!(a.command, b.command);
    }
    assert_eq!(mixed.channel_stats(), host.channel_stats());
    assert_eq!(mixed.collisions(), host.collisions());
}

#[test]
fn avr_reports_a_bad_policy_like_the_host() {
    let mut policy =
        random_policy_image(TaskKind::Graph, &policy_format::FIRMWARE_ACTOR_HIDDEN, 3).unwrap();
    let mid = policy.len() / 2;
    policy[mid] ^= 1;
    let cfg = firmware::ControllerConfig::default();
    let avr = AvrFirmware::boot(&files(), &policy, &cfg).expect("boot in simavr");
    assert_eq!(
        avr.status(),
        4,
        "a flipped bit is a CRC fault (blink code 4)"
    );
}

#[test]
fn a_differently_configured_avr_is_caught() {
    // The comparison is live: an AVR whose start delay differs from its shadow's (another
    // seed) must show up as mismatches.
    let policy = random_policy_image(TaskKind::Graph, &policy_format::FIRMWARE_ACTOR_HIDDEN, 11)
        .expect("image");
    let image = SharedImage::new(&policy);
    let mut world = World::with_layout(
        &image,
        &KilobotConfig::default(),
        TaskKind::Graph,
        &close_layout(),
        5,
    )
    .unwrap();
    let mut cfg = world.robot_config(1).unwrap();
    cfg.seed ^= 0x5555;
    cfg.start_jitter = cfg.start_jitter.wrapping_add(7);
    let avr = AvrFirmware::boot(&files(), &policy, &cfg).expect("boot in simavr");
    world.attach_external(1, Box::new(avr)).expect("attach");
    for _ in 0..300 {
        world.tick();
    }
    assert!(world.external_stats().mismatch_count > 0);
}
