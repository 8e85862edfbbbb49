//! The streaming actor on the robot: the ring keeps int8 codes, one frame is encoded per
//! step, the empty history is the zero frame's code, and every step's action is the one the
//! full recomputation over the frame history gives. Bad streaming images stop the robot.

use firmware::inference::{forward, Scratch};
use firmware::message::{KiloMessage, Payload};
use firmware::streaming::{code_len, encode, forward_history};
use firmware::{Controller, ControllerConfig, Fault, Status};
use policy_format::quant::{dequantize_input, quantize, random_streaming_mlp, Calibration};
use policy_format::{ActionSpec, ActorLayout, FormatError, ObservationSpec, PolicyView, TaskKind};

type Bot<'a> = Controller<&'a [u8], 8, 260, 64>;

fn streaming_image(task: TaskKind, code: usize, hidden: &[usize], seed: u64) -> Vec<u8> {
    let obs = ObservationSpec::paper(task);
    let mlp = random_streaming_mlp(&obs, code, hidden, seed);
    let inputs: Vec<Vec<f32>> = (0..16u32)
        .map(|k| {
            let q: Vec<i8> = (0..obs.input_len())
                .map(|j| ((j as u32 * 29 + k * 53) % 128) as i8)
                .collect();
            dequantize_input(&obs, &ActionSpec::PAPER, &q)
        })
        .collect();
    let calib = Calibration::record(&mlp, inputs.iter().map(|v| v.as_slice()));
    quantize(&mlp, task, obs, ActionSpec::PAPER, &calib)
        .unwrap()
        .to_bytes()
        .unwrap()
}

#[test]
fn the_empty_ring_holds_the_zero_frames_code() {
    let bytes = streaming_image(TaskKind::Graph, 8, &[32, 16], 3);
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    assert_eq!(view.meta().layout, ActorLayout::Streaming);
    assert_eq!(code_len(&view), 8);
    let mut bot = Bot::new(&bytes, ControllerConfig::default());
    assert_eq!(bot.status(), Status::Running);
    let mut zero_code = [0i8; 8];
    encode(&view, &[0; 23], &mut zero_code);
    assert_ne!(
        zero_code, [0; 8],
        "a random encoder's zero code is not all zeros"
    );
    // The first control step: the older slots hold the zero frame's code, the newest the
    // code of the frame just built.
    let mut t = 0;
    while bot.control_steps() == 0 {
        bot.step(t);
        t += 1;
    }
    let mut newest_code = [0i8; 8];
    encode(&view, bot.newest_frame().unwrap(), &mut newest_code);
    let history = bot.history().unwrap();
    assert_eq!((history.frame_len(), history.frames()), (8, 10));
    let (a, b) = history.as_slices();
    let codes: Vec<&[i8]> = a.chunks(8).chain(b.chunks(8)).collect();
    assert_eq!(codes.len(), 10);
    for code in &codes[..9] {
        assert_eq!(*code, zero_code);
    }
    assert_eq!(codes[9], newest_code);
    // A reload starts over: the next first step writes the zero code again.
    let mut again = Bot::new(&bytes, ControllerConfig::default());
    let mut t = 0;
    while again.control_steps() < 12 {
        again.step(t);
        t += 1;
    }
    again.load(&bytes);
    let mut t = 0;
    while again.control_steps() == 0 {
        again.step(t);
        t += 1;
    }
    let (a, b) = again.history().unwrap().as_slices();
    let zero_slots = a
        .chunks(8)
        .chain(b.chunks(8))
        .filter(|c| *c == zero_code)
        .count();
    assert!(zero_slots >= 9, "{zero_slots} zero codes after a reload");
}

/// Every control step of a robot hearing neighbours come and go: the incremental codes give
/// exactly the action of the full recomputation over the frames it built (zeros before).
#[test]
fn incremental_steps_match_the_full_recomputation() {
    for (task, seed) in [(TaskKind::Graph, 5), (TaskKind::Localization, 6)] {
        let bytes = streaming_image(task, 8, &[32, 16], seed);
        let view = PolicyView::parse(bytes.as_slice()).unwrap();
        let obs = view.meta().obs;
        let mut bot = Bot::new(&bytes, ControllerConfig::default());
        let mut frames = vec![0i8; obs.input_len()];
        let mut scratch = Scratch::<64>::new();
        let (mut steps, mut distinct) = (0, std::collections::HashSet::new());
        for t in 0..6000u32 {
            if t % 7 == 0 {
                let sender = 1 + (t / 7 % 5) as u16;
                let msg = KiloMessage::encode(Payload { sender, flags: 0 });
                bot.on_raw_message(&msg, 35 + (t * 13 % 60) as u16);
            }
            bot.step(t);
            if bot.control_steps() == steps {
                continue;
            }
            steps = bot.control_steps();
            let frame = bot.newest_frame().unwrap();
            frames.rotate_left(frame.len());
            let n = frames.len();
            frames[n - frame.len()..].copy_from_slice(frame);
            let full = forward_history(&view, (&frames, &[]), &mut scratch);
            assert_eq!(bot.action(), full, "{task:?} step {steps}");
            assert_eq!(forward(&view, (&frames, &[]), &mut scratch), full);
            distinct.insert((full.r, full.phi));
        }
        assert!(steps > 20, "only {steps} steps");
        assert!(
            distinct.len() > 3,
            "the actions never changed: {distinct:?}"
        );
    }
}

/// A streaming image the view cannot trust: the robot stops with the shape fault's code.
#[test]
fn inconsistent_streaming_images_stop_the_robot() {
    let good = streaming_image(TaskKind::Graph, 8, &[16], 7);
    let run_faulted = |bytes: &[u8]| {
        let mut bot = Bot::new(bytes, ControllerConfig::default());
        let Status::Fault(fault) = bot.status() else {
            panic!("image accepted");
        };
        for t in 0..300 {
            let cmd = bot.step(t);
            assert_eq!((cmd.left, cmd.right), (0, 0), "motors on at tick {t}");
        }
        fault
    };
    let reseal = |bytes: &mut Vec<u8>| {
        let n = bytes.len() - 4;
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes[..n]);
        bytes[n..].copy_from_slice(&crc.to_le_bytes());
    };
    let meta_len = u16::from_le_bytes([good[6], good[7]]) as usize;
    // The layout byte sits right before the three layers' scales.
    let layout_at = 12 + meta_len - 3 * 12 - 1;
    assert_eq!(good[layout_at], 1);
    // Marked dense, the layer shapes no longer chain (layer 0 reads one frame, not η).
    let mut as_dense = good.clone();
    as_dense[layout_at] = 0;
    reseal(&mut as_dense);
    let f = run_faulted(&as_dense);
    assert!(
        matches!(f, Fault::BadImage(FormatError::ShapeMismatch { .. })),
        "{f:?}"
    );
    assert_eq!(f.code(), 7);
    // An unknown layout.
    let mut unknown = good.clone();
    unknown[layout_at] = 2;
    reseal(&mut unknown);
    assert_eq!(
        run_faulted(&unknown),
        Fault::BadImage(FormatError::MalformedMeta)
    );
    // Read as version 1 (no layout byte): the metadata length no longer matches.
    let mut as_v1 = good.clone();
    as_v1[4] = 1;
    reseal(&mut as_v1);
    assert_eq!(run_faulted(&as_v1).code(), 7);
    // Layer 1 reading one code fewer than the η codes: its input count is the encoder's
    // outputs times η, checked (the first layer record after the observation and action).
    let mut short = good.clone();
    let layer1_inputs = (12..layout_at)
        .find(|&i| short[i] == 80 && short[i + 1] == 16)
        .expect("layer 1's inputs (80) and outputs (16)");
    short[layer1_inputs] = 79;
    reseal(&mut short);
    assert_eq!(run_faulted(&short).code(), 7);
    // A streaming image with too many codes for this build's ring (η × 24 + 23 > 260).
    let wide = streaming_image(TaskKind::Graph, 24, &[16], 8);
    let f = run_faulted(&wide);
    assert!(
        matches!(f, Fault::BadImage(FormatError::CapacityExceeded { .. })),
        "{f:?}"
    );
}

/// The robot's int8 network asked for a streaming image's action over a frame history (the
/// call the controller makes for dense images only) gives the zero action, not layer 0 run
/// over the whole history; `forward` still runs the full recomputation.
#[test]
fn the_dense_entry_point_stops_a_streaming_image() {
    use firmware::inference::{ActionQ, Actor, Int8Network};
    let bytes = streaming_image(TaskKind::Graph, 7, &[32, 16], 9);
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let frames: Vec<i8> = (0..230).map(|j| ((j * 37) % 200 - 100) as i8).collect();
    let mut scratch = Scratch::<64>::new();
    let act = Int8Network.act(&view, (&frames[..], &[]), &mut scratch);
    assert_eq!(act, ActionQ::default());
    let full = forward(&view, (&frames[..], &[]), &mut scratch);
    assert_eq!(
        full,
        forward_history(&view, (&frames[..], &[]), &mut scratch)
    );
    assert_ne!(
        full,
        ActionQ::default(),
        "a random policy's action is not zero"
    );
}
