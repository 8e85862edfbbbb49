//! The controller's defined outcomes: bad images stop the robot with an LED code, good ones
//! drive it, corrupted messages are ignored.

use firmware::hal::{Hal, Led};
use firmware::message::{KiloMessage, Payload, FLAG_SEES_TARGET, FLAG_TARGET_BEACON};
use firmware::Robot;
use firmware::{Controller, ControllerConfig, Fault, Status};
use policy_format::quant::{dequantize_input, quantize, random_mlp, Calibration};
use policy_format::{ActionSpec, FormatError, ObservationSpec, TaskKind};

type Bot<'a> = Controller<&'a [u8], 8, 260, 64>;

fn image(task: TaskKind, hidden: &[usize]) -> Vec<u8> {
    let obs = ObservationSpec::paper(task);
    let mlp = random_mlp(&obs, hidden, 11);
    let zero = vec![0i8; obs.input_len()];
    let x = dequantize_input(&obs, &ActionSpec::PAPER, &zero);
    let calib = Calibration::record(&mlp, [x.as_slice()]);
    quantize(&mlp, task, obs, ActionSpec::PAPER, &calib)
        .unwrap()
        .to_bytes()
        .unwrap()
}

fn run_faulted(bytes: &[u8]) -> Fault {
    let mut bot = Bot::new(bytes, ControllerConfig::default());
    let Status::Fault(fault) = bot.status() else {
        panic!("image accepted");
    };
    let mut leds = Vec::new();
    for t in 0..400 {
        let cmd = bot.step(t);
        assert_eq!((cmd.left, cmd.right), (0, 0), "motors on at tick {t}");
        leds.push(cmd.led);
    }
    assert!(
        leds.contains(&Led::RED) && leds.contains(&Led::OFF),
        "LED does not blink"
    );
    assert!(leds.iter().all(|l| *l == Led::RED || *l == Led::OFF));
    fault
}

#[test]
fn missing_image_stops_the_robot_and_blinks() {
    assert_eq!(run_faulted(&[]), Fault::MissingImage);
    assert_eq!(run_faulted(&[0xFF; 64]), Fault::MissingImage);
}

#[test]
fn corrupt_images_stop_the_robot_with_their_code() {
    let good = image(TaskKind::Graph, &[16]);
    let mut bad_crc = good.clone();
    bad_crc[40] ^= 4;
    let f = run_faulted(&bad_crc);
    assert!(matches!(
        f,
        Fault::BadImage(FormatError::CrcMismatch { .. })
    ));
    assert_eq!(f.code(), 4);
    let mut bad_version = good.clone();
    bad_version[4] = 3;
    assert_eq!(run_faulted(&bad_version).code(), 3);
    assert_eq!(run_faulted(&good[..good.len() - 1]).code(), 5);
    assert_eq!(run_faulted(b"not a policy image at all").code(), 2);
}

#[test]
fn an_image_too_large_for_the_build_is_refused() {
    let wide = image(TaskKind::Graph, &[80]);
    let f = run_faulted(&wide);
    assert!(matches!(
        f,
        Fault::BadImage(FormatError::CapacityExceeded {
            what: policy_format::Limit::LayerWidth,
            ..
        })
    ));
    assert_eq!(f.code(), 6);
}

#[test]
fn a_good_image_drives_the_motors() {
    let bytes = image(TaskKind::Graph, &[16]);
    let mut bot = Bot::new(&bytes, ControllerConfig::default());
    assert_eq!(bot.status(), Status::Running);
    let mut moving = 0;
    for t in 0..2000 {
        if t % 16 == 0 {
            let msg = KiloMessage::encode(Payload {
                sender: 5,
                flags: 0,
            });
            assert!(bot.on_raw_message(&msg, 40));
        }
        let cmd = bot.step(t);
        moving += (cmd.left > 0 || cmd.right > 0) as u32;
    }
    assert!(
        bot.control_steps() > 5,
        "only {} steps",
        bot.control_steps()
    );
    assert!(moving > 100, "motors on for {moving} ticks");
    assert_eq!(bot.step(2000).led, Led::GREEN); // someone in range
}

#[test]
fn corrupted_and_own_messages_are_ignored() {
    let bytes = image(TaskKind::Graph, &[16]);
    let config = ControllerConfig {
        robot_id: 9,
        ..Default::default()
    };
    let mut bot = Bot::new(&bytes, config);
    let mut msg = KiloMessage::encode(Payload {
        sender: 5,
        flags: 0,
    });
    msg.0[3] ^= 0x10;
    assert!(!bot.on_raw_message(&msg, 40));
    let own = KiloMessage::encode(Payload {
        sender: 9,
        flags: 0,
    });
    assert!(
        !bot.on_raw_message(&own, 40),
        "our own echo is not a neighbour"
    );
    assert!(bot.neighbours().is_empty());
    let neighbour = KiloMessage::encode(Payload {
        sender: 5,
        flags: 0,
    });
    assert!(bot.on_raw_message(&neighbour, 40));
    assert_eq!(bot.neighbours().len(), 1);
}

#[test]
fn localization_latches_when_the_beacon_is_in_range() {
    let bytes = image(TaskKind::Localization, &[16]);
    let mut bot = Bot::new(&bytes, ControllerConfig::default());
    let beacon = KiloMessage::encode(Payload {
        sender: 1000,
        flags: FLAG_TARGET_BEACON,
    });
    for t in 0..200 {
        bot.step(t);
    }
    assert!(!bot.localized());
    bot.on_raw_message(&beacon, 200); // out of the 70 mm range
    for t in 200..400 {
        bot.step(t);
    }
    assert!(!bot.localized());
    bot.on_raw_message(&beacon, 50);
    for t in 400..800 {
        bot.step(t);
    }
    assert!(bot.localized());
    let flags = bot.outgoing().decode().unwrap().flags;
    assert_ne!(flags & 1, 0, "outgoing message lacks the localized flag");
    // The frame's d_T feature saw the beacon.
    let history = bot.history().unwrap();
    assert!(history.newest()[0] == 127);
    let _ = FLAG_SEES_TARGET;
}

#[derive(Default)]
struct FakeHal {
    now: u32,
    motors: (u8, u8),
    led: Led,
    outgoing: Option<KiloMessage>,
}

impl Hal for FakeHal {
    fn ticks(&mut self) -> u32 {
        self.now
    }
    fn set_motors(&mut self, left: u8, right: u8) {
        self.motors = (left, right);
    }
    fn set_led(&mut self, led: Led) {
        self.led = led;
    }
    fn set_outgoing(&mut self, msg: &KiloMessage) {
        self.outgoing = Some(*msg);
    }
    fn random_u8(&mut self) -> u8 {
        7
    }
}

#[test]
fn robot_drives_its_hal() {
    let bytes = image(TaskKind::Graph, &[16]);
    let mut robot: Robot<FakeHal, &[u8], 8, 260, 64> =
        Robot::new(FakeHal::default(), &bytes[..], ControllerConfig::default());
    assert!(robot.hal.outgoing.is_some());
    let mut seen_motion = false;
    for t in 0..600 {
        robot.hal.now = t;
        let cmd = robot.tick();
        assert_eq!(robot.hal.motors, (cmd.left, cmd.right));
        assert_eq!(robot.hal.led, cmd.led);
        seen_motion |= cmd.left > 0 || cmd.right > 0;
    }
    assert!(seen_motion);
}

#[test]
fn a_standing_policy_still_waits_one_period_between_steps() {
    let task = TaskKind::Graph;
    let obs = ObservationSpec::paper(task);
    let mut mlp = random_mlp(&obs, &[4], 1);
    for layer in &mut mlp.layers {
        layer.weights.iter_mut().for_each(|w| *w = 0.0);
        layer.bias.iter_mut().for_each(|b| *b = 0.0);
    }
    let zero = vec![0i8; obs.input_len()];
    let x = dequantize_input(&obs, &ActionSpec::PAPER, &zero);
    let calib = Calibration::record(&mlp, [x.as_slice()]);
    let bytes = quantize(&mlp, task, obs, ActionSpec::PAPER, &calib)
        .unwrap()
        .to_bytes()
        .unwrap();
    let config = ControllerConfig {
        start_jitter: 0,
        ..Default::default()
    };
    let mut bot = Bot::new(&bytes, config);
    for t in 0..160 {
        let cmd = bot.step(t);
        assert_eq!((cmd.left, cmd.right), (0, 0));
    }
    assert_eq!(bot.action(), firmware::ActionQ { r: 0, phi: 0 });
    assert_eq!(
        bot.control_steps(),
        10,
        "one control step per 16-tick period"
    );
}

/// A HAL whose EEPROM holds `rates` at the rate cells.
struct RatesHal(FakeHal, firmware::motion::StoredRates);

impl Hal for RatesHal {
    fn ticks(&mut self) -> u32 {
        self.0.ticks()
    }
    fn set_motors(&mut self, left: u8, right: u8) {
        self.0.set_motors(left, right)
    }
    fn set_led(&mut self, led: Led) {
        self.0.set_led(led)
    }
    fn set_outgoing(&mut self, msg: &KiloMessage) {
        self.0.set_outgoing(msg)
    }
    fn random_u8(&mut self) -> u8 {
        self.0.random_u8()
    }
    fn stored_rates(&mut self) -> firmware::motion::StoredRates {
        self.1
    }
}

#[test]
fn a_robot_sizes_its_schedule_from_its_stored_rates_and_ignores_bad_ones() {
    use firmware::motion::{MotionConfig, StoredRates};
    let bytes = image(TaskKind::Graph, &[16]);
    let boot = |rates| {
        let robot: Robot<RatesHal, &[u8], 8, 260, 64> = Robot::new(
            RatesHal(FakeHal::default(), rates),
            &bytes[..],
            ControllerConfig::default(),
        );
        robot.controller.config().motion
    };
    let slow = boot(StoredRates {
        turn_deg_s: 15,
        forward_tenth_mm_s: 50,
    });
    assert_eq!(
        (slow.turn_ticks_per_step_q8, slow.forward_ticks_per_step_q8),
        (750, 219)
    );
    for bad in [
        StoredRates::BLANK,
        StoredRates {
            turn_deg_s: 0,
            forward_tenth_mm_s: 0,
        },
        StoredRates {
            turn_deg_s: 250,
            forward_tenth_mm_s: 3,
        },
    ] {
        assert_eq!(boot(bad), MotionConfig::DEFAULT, "{bad:?}");
    }
    // The default HAL method reads blank cells: nominal rates.
    let plain: Robot<FakeHal, &[u8], 8, 260, 64> =
        Robot::new(FakeHal::default(), &bytes[..], ControllerConfig::default());
    assert_eq!(plain.controller.config().motion, MotionConfig::DEFAULT);
}
