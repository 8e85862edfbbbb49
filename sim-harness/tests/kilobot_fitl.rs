//! Firmware in the loop: a small built-in image runs on six robots (all Running, motors
//! commanded, messages exchanged, frames built from them); a corrupted or missing image
//! leaves every robot stopped with the fault LED; evaluation refuses bad images.

use firmware::controller::fault_led;
use firmware::{Fault, Led, Status};
use policy_format::{FormatError, TaskKind};
use sim_harness::kilobot::{
    evaluate, random_policy_image, EvalError, KilobotConfig, SharedImage, World,
};

fn small_world_config() -> KilobotConfig {
    let mut config = KilobotConfig::default();
    // A 160 mm box keeps six robots within IR range of each other most of the time.
    config.arena.side_mm = Some(160.0);
    config
}

#[test]
fn six_robots_run_a_builtin_policy() {
    let bytes = random_policy_image(TaskKind::Graph, &[24, 16], 8).unwrap();
    let image = SharedImage::new(&bytes);
    let mut world = World::new(&image, &small_world_config(), TaskKind::Graph, 6, 42).unwrap();
    let n = world.robots().len();
    let mut moved = vec![false; n];
    let mut heard = vec![false; n];
    let mut nonzero_histogram = vec![false; n];
    let start: Vec<_> = world.robots().iter().map(|r| r.pose.pos).collect();
    for _ in 0..400 {
        world.tick();
        for (i, r) in world.robots().iter().enumerate() {
            let c = &r.firmware.controller;
            assert_eq!(c.status(), Status::Running);
            moved[i] |= r.command.left > 0 || r.command.right > 0;
            heard[i] |= !c.neighbours().is_empty();
            if let Some(h) = c.history() {
                nonzero_histogram[i] |= h.newest()[..21].iter().any(|&b| b != 0);
            }
        }
    }
    for (i, r) in world.robots().iter().enumerate() {
        assert!(moved[i], "robot {i} never drove its motors");
        assert!(heard[i], "robot {i} never heard a neighbour");
        assert!(
            nonzero_histogram[i],
            "robot {i} never saw a neighbour in its histogram"
        );
        assert!(r.firmware.controller.control_steps() > 0);
        assert_ne!(r.pose.pos, start[i], "robot {i} did not move");
        // The HAL carries the firmware's message: its own id.
        let p = r.firmware.hal.outgoing.decode().unwrap();
        assert_eq!(p.sender, i as u16 + 1);
    }
    let s = world.channel_stats();
    assert!(s.sent > 100 && s.delivered > 100, "{s:?}");
}

fn corrupted() -> Vec<u8> {
    let mut bytes = random_policy_image(TaskKind::Graph, &[16], 9).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    bytes
}

#[test]
fn a_corrupted_image_leaves_robots_stopped_with_the_fault_led() {
    let bytes = corrupted();
    let image = SharedImage::new(&bytes);
    let mut world = World::new(&image, &KilobotConfig::default(), TaskKind::Graph, 4, 1).unwrap();
    let start: Vec<_> = world.robots().iter().map(|r| r.pose).collect();
    let mut saw_red = false;
    for _ in 0..300 {
        world.tick();
        for (i, r) in world.robots().iter().enumerate() {
            let status = r.firmware.controller.status();
            assert!(
                matches!(
                    status,
                    Status::Fault(Fault::BadImage(FormatError::CrcMismatch { .. }))
                ),
                "{status:?}"
            );
            assert_eq!((r.firmware.hal.left, r.firmware.hal.right), (0, 0));
            let code = Fault::BadImage(FormatError::CrcMismatch {
                stored: 0,
                computed: 0,
            })
            .code();
            assert_eq!(r.firmware.hal.led, fault_led(code, world.now() - 1));
            saw_red |= r.firmware.hal.led == Led::RED;
            assert_eq!(r.pose, start[i], "a faulted robot moved");
        }
    }
    assert!(saw_red, "the fault LED should blink red");
}

#[test]
fn a_missing_image_is_fault_code_one() {
    let image = SharedImage::new(&[]);
    let mut world = World::new(&image, &KilobotConfig::default(), TaskKind::Graph, 2, 1).unwrap();
    world.tick();
    for r in world.robots() {
        assert_eq!(
            r.firmware.controller.status(),
            Status::Fault(Fault::MissingImage)
        );
        assert_eq!((r.command.left, r.command.right), (0, 0));
    }
}

#[test]
fn evaluation_refuses_bad_images_and_wrong_tasks() {
    let config = KilobotConfig::default();
    let err = evaluate(&corrupted(), &config, TaskKind::Graph, 3, 1, 0).unwrap_err();
    assert!(matches!(
        err,
        EvalError::Image(FormatError::CrcMismatch { .. })
    ));
    assert!(err.to_string().contains("CRC mismatch"));
    let err = evaluate(b"nope", &config, TaskKind::Graph, 3, 1, 0).unwrap_err();
    assert!(matches!(err, EvalError::Image(_)), "{err:?}");
    let graph = random_policy_image(TaskKind::Graph, &[8], 1).unwrap();
    let err = evaluate(&graph, &config, TaskKind::Localization, 3, 1, 0).unwrap_err();
    assert!(matches!(err, EvalError::TaskMismatch { .. }));
}

/// A float network standing in for the int8 one (`World::use_float_actor`): every robot's
/// action is then the float network's on the history its firmware built, and the episode is
/// reproducible; without it, the int8 network's. Both act on the same firmware history.
#[test]
fn a_float_actor_acts_on_the_firmware_history_in_place_of_the_int8_network() {
    use firmware::inference::{forward, Scratch};
    use policy_format::quant::{dequantize_input, float_action, random_mlp};
    use policy_format::{ObservationSpec, PolicyView};
    use sim_harness::kilobot::image::image_from_mlp;

    let obs = ObservationSpec::paper(TaskKind::Graph);
    let mlp = random_mlp(&obs, &[24, 16], 5);
    let bytes = image_from_mlp(&mlp, TaskKind::Graph, 5).unwrap();
    let image = SharedImage::new(&bytes);
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let meta = view.meta().clone();
    let config = small_world_config();
    let mut differs = false;
    for float in [false, true] {
        let mut world = World::new(&image, &config, TaskKind::Graph, 6, 9).unwrap();
        if float {
            world.use_float_actor(mlp.clone()).unwrap();
        }
        assert_eq!(world.runs_float_actor(), float);
        let mut scratch = Scratch::<64>::new();
        for _ in 0..600 {
            world.tick();
            for r in world.robots() {
                let c = &r.firmware.controller;
                let history = c.history().unwrap();
                let (older, newer) = history.as_slices();
                let q: Vec<i8> = older.iter().chain(newer).copied().collect();
                let x = dequantize_input(&meta.obs, &meta.action, &q);
                let [a_r, a_phi] = float_action(&mlp, &meta.action, &x);
                let float_q = firmware::ActionQ::from_real(a_r, a_phi, &meta.action);
                let int8_q = forward(&view, (older, newer), &mut scratch);
                if c.control_steps() == 0 {
                    continue;
                }
                let expected = if float { float_q } else { int8_q };
                assert_eq!(c.action(), expected, "float actor: {float}");
                differs |= float_q != int8_q;
            }
        }
    }
    assert!(differs, "the float and int8 networks never disagreed");
}

#[test]
fn float_evaluation_is_reproducible_and_refuses_a_network_that_does_not_fit() {
    use policy_format::quant::random_mlp;
    use policy_format::ObservationSpec;
    use sim_harness::kilobot::image::image_from_mlp;
    use sim_harness::kilobot::{evaluate_acting, Acting};

    let obs = ObservationSpec::paper(TaskKind::Graph);
    let mlp = random_mlp(&obs, &[24, 16], 6);
    let bytes = image_from_mlp(&mlp, TaskKind::Graph, 6).unwrap();
    let mut config = small_world_config();
    config.episode_steps = 40;
    let run = (4, 2, 3);
    let float = |mlp| {
        evaluate_acting(
            &bytes,
            Acting::Float(mlp),
            &config,
            TaskKind::Graph,
            run,
            &mut (),
        )
    };
    let (a, _) = float(&mlp).unwrap();
    let (b, _) = float(&mlp).unwrap();
    assert_eq!(a, b);
    let (int8, _) = evaluate_acting(
        &bytes,
        Acting::Firmware,
        &config,
        TaskKind::Graph,
        run,
        &mut (),
    )
    .unwrap();
    assert_eq!(
        int8,
        evaluate(&bytes, &config, TaskKind::Graph, 4, 2, 3).unwrap()
    );
    let mut other_task = mlp.clone();
    other_task.layers[0].inputs += 30;
    match float(&other_task) {
        Err(EvalError::Actor(e)) => assert!(e.contains("inputs"), "{e}"),
        other => panic!("expected an actor error, got {other:?}"),
    }
}

/// The same for a streaming image, whose firmware ring holds int8 codes: the float actor
/// keeps each robot's frames itself, so its action is the float network's on the frames that
/// robot built (zeros before it had η of them); the int8 action is the full recomputation's.
/// The two agree as closely as the dense image's do.
#[test]
fn a_float_actor_runs_a_streaming_image_on_the_frames_each_robot_built() {
    use firmware::inference::Scratch;
    use firmware::streaming::forward_history;
    use policy_format::quant::{dequantize_input, float_action, random_streaming_mlp};
    use policy_format::{ActorLayout, ObservationSpec, PolicyView};
    use sim_harness::kilobot::image::image_from_mlp;

    let obs = ObservationSpec::paper(TaskKind::Graph);
    let mlp = random_streaming_mlp(&obs, 8, &[24, 16], 5);
    let bytes = image_from_mlp(&mlp, TaskKind::Graph, 5).unwrap();
    let image = SharedImage::new(&bytes);
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let meta = view.meta().clone();
    assert_eq!(meta.layout, ActorLayout::Streaming);
    let config = small_world_config();
    let (mut differs, mut worst, mut checked) = (false, 0i32, 0);
    for float in [false, true] {
        let mut world = World::new(&image, &config, TaskKind::Graph, 6, 9).unwrap();
        if float {
            world.use_float_actor(mlp.clone()).unwrap();
        }
        let mut frames = vec![vec![0i8; obs.input_len()]; 6];
        let mut seen = [0u32; 6];
        let mut scratch = Scratch::<64>::new();
        for _ in 0..600 {
            world.tick();
            for (i, r) in world.robots().iter().enumerate() {
                let c = &r.firmware.controller;
                if c.control_steps() == seen[i] {
                    continue;
                }
                seen[i] = c.control_steps();
                let frame = c.newest_frame().unwrap();
                let h = &mut frames[i];
                h.rotate_left(frame.len());
                let n = h.len();
                h[n - frame.len()..].copy_from_slice(frame);
                let x = dequantize_input(&meta.obs, &meta.action, h);
                let [a_r, a_phi] = float_action(&mlp, &meta.action, &x);
                let float_q = firmware::ActionQ::from_real(a_r, a_phi, &meta.action);
                let int8_q = forward_history(&view, (h, &[]), &mut scratch);
                let expected = if float { float_q } else { int8_q };
                assert_eq!(c.action(), expected, "float actor: {float}, robot {i}");
                differs |= float_q != int8_q;
                worst = worst.max((float_q.phi as i32 - int8_q.phi as i32).abs());
                checked += 1;
            }
        }
    }
    assert!(checked > 50, "only {checked} control steps");
    assert!(differs, "the float and int8 networks never disagreed");
    assert!(worst <= 16, "int8 and float differ by {worst} steps");
}
