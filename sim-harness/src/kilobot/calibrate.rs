//! The firmware's turn-rate self-calibration ([`firmware::calibration`]) run in a scene of
//! its own: one robot facing a reference that stands still and transmits, 40 mm centre to
//! centre, in the world's motor model and IR channel (noise, loss, corruption, receiver gain).
//!
//! This is what a lab does once per robot before a run (the kilolib program
//! `calibrate_bot.c` beside the library's example): the robot spins both ways, times the
//! rise and fall of the reference's distance, and stores its turn rate in EEPROM. With
//! [`MotorModel::self_calibrated`](super::config::MotorModel::self_calibrated) the world runs
//! this scene for each robot and boots its firmware with what the scene measured. The scene
//! has no collisions: on the Kilobot's legs the first spin's pivot keeps the centre 35–69 mm
//! from the reference, clear of contact (33 mm) and inside the IR range (70 mm); the second
//! spin's pivot is placed 55 mm away ([`firmware::calibration::SECOND_PIVOT_MM`]).

use super::arena::{Arena, Point};
use super::channel::{Channel, Node};
use super::config::{Boundary, KilobotConfig};
use super::motion::{effectiveness, MotorState, Pose, RobotTraits};
use crate::rng::{normal_f32, stream};
use firmware::calibration::{CalibrationConfig, CalibrationStatus, Outcome, TurnCalibrator};
use firmware::message::{KiloMessage, Payload};

/// Samples the calibrator keeps per spin (as the kilolib program does).
pub const SAMPLES: usize = 300;
/// Centre-to-centre distance to the reference at the start, mm.
pub const REFERENCE_DISTANCE_MM: f64 = 40.0;
/// The reference's id.
const REFERENCE_ID: u16 = 0xFFF0;

/// What a calibration run produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationRun {
    /// How it ended.
    pub outcome: Outcome,
    /// Ticks it took.
    pub ticks: u32,
    /// The robot's true mean turn rate, °/s (what an ideal measurement would store).
    pub true_deg_s: f64,
}

/// Runs the calibration for a robot with `traits` in `config`'s motor model and channel;
/// everything random comes from `seed`.
pub fn run_calibration(config: &KilobotConfig, traits: &RobotTraits, seed: u64) -> CalibrationRun {
    let mut rng = stream(seed, 1);
    let cal_config = CalibrationConfig {
        calibration: config.controller.motion.calibration,
        ..CalibrationConfig::default()
    };
    let mut calibrator = TurnCalibrator::<SAMPLES>::new(1, cal_config);
    // Facing the reference, give or take 15°: both rear legs then sit at about the same
    // distance from it.
    let heading = 15f64.to_radians() * normal_f32(&mut rng) as f64;
    let mut pose = Pose {
        pos: Point::new(0.0, 0.0),
        heading,
    };
    let reference = Point::new(REFERENCE_DISTANCE_MM, 0.0);
    let arena = Arena {
        boundary: Boundary::Open,
        side_mm: 4.0 * REFERENCE_DISTANCE_MM,
    };
    let silent = KiloMessage([0; firmware::message::MESSAGE_LEN]);
    let mut nodes = [
        Node {
            pos: pose.pos,
            message: silent,
            receives: true,
        },
        Node {
            pos: reference,
            message: KiloMessage::encode(Payload {
                sender: REFERENCE_ID,
                flags: 0,
            }),
            receives: false,
        },
    ];
    let mut channel = Channel::new(config.channel, nodes.len(), stream(seed, 2));
    // The calibrating robot does not transmit (it has nothing to say until it is done).
    channel.set_next_attempt(0, u32::MAX);
    let mut motion_rng = stream(seed, 3);
    let mut motors = MotorState::default();
    let c = &cal_config;
    // Each try: two spins, the first running on by up to a turn to set up the second.
    let limit = c.listen_ticks as u32 + 4 * c.attempts as u32 * c.max_spin_ticks as u32;
    let mut now = 0;
    while now < limit {
        channel.tick(now, &arena, &nodes, |rx| {
            if rx.to == 0 {
                calibrator.on_message(&rx.message, rx.distance_mm, now);
            }
            rx.message.decode().is_some()
        });
        let cmd = calibrator.step(now);
        if let CalibrationStatus::Done(_) = calibrator.status() {
            break;
        }
        config.motors.step(
            traits,
            &mut motors,
            &mut pose,
            (cmd.left, cmd.right),
            &mut motion_rng,
        );
        nodes[0].pos = pose.pos;
        now += 1;
    }
    let outcome = match calibrator.status() {
        CalibrationStatus::Done(o) => o,
        _ => Outcome::Failed,
    };
    CalibrationRun {
        outcome,
        ticks: now,
        true_deg_s: true_turn_rate(config, traits),
    }
}

/// A robot's mean turn rate at its calibrated turn duties, °/s.
pub fn true_turn_rate(config: &KilobotConfig, traits: &RobotTraits) -> f64 {
    let m = &config.motors;
    let duties = config.controller.motion.calibration;
    let left = effectiveness(duties.turn_left, traits.optimum[0], m.duty_tolerance);
    let right = effectiveness(duties.turn_right, traits.optimum[1], m.duty_tolerance);
    m.turn_rate_deg_s * (traits.turn_left * left + traits.turn_right * right) / 2.0
}
