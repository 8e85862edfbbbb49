//! The motor model: calibrated duties give kilolib's 1 cm/s and 45°/s, a one-motor turn
//! pivots about the inside rear leg (or, under the lateral rule, the outside side leg), a motor needs its spin-up kick, off-calibration duties move
//! less, and the firmware's full forward step covers one world unit.

use firmware::motion::{Calibration, MotionConfig, MotorSchedule};
use firmware::ActionQ;
use sim_harness::kilobot::motion::{effectiveness, MotorState, Pose, RobotTraits};
use sim_harness::kilobot::{MotorModel, Point, Units};
use sim_harness::pivot::LegPivot;
use sim_harness::rng::stream;

fn drive(model: &MotorModel, duties: &[(u8, u8)], pose: &mut Pose) {
    let traits = RobotTraits {
        pivot: model.pivot,
        ..RobotTraits::nominal(&Calibration::default())
    };
    let mut state = MotorState::default();
    let mut rng = stream(1, 1);
    for &d in duties {
        model.step(&traits, &mut state, pose, d, &mut rng);
    }
}

fn start() -> Pose {
    Pose {
        pos: Point::new(100.0, 100.0),
        heading: 0.0,
    }
}

#[test]
fn calibrated_forward_is_one_centimetre_per_second() {
    let model = MotorModel::ideal();
    let mut pose = start();
    let mut duties = vec![(255, 255)];
    duties.extend(std::iter::repeat_n((70, 70), 31));
    drive(&model, &duties, &mut pose);
    let moved = (pose.pos - start().pos).norm();
    assert!((moved - 10.0).abs() < 1e-9, "moved {moved} mm in 31 ticks");
    assert!(pose.heading.abs() < 1e-12);
}

#[test]
fn one_motor_turns_about_the_inside_rear_leg_at_45_degrees_per_second() {
    let model = MotorModel::ideal();
    assert_eq!(model.pivot, LegPivot::KILOBOT);
    let mut pose = start();
    let mut duties = vec![(255, 0)];
    duties.extend(std::iter::repeat_n((70, 0), 31));
    drive(&model, &duties, &mut pose);
    assert!((pose.heading.to_degrees() - 45.0).abs() < 1e-9);
    // Left motor, counter-clockwise: about the left rear leg, 125.5° from the front (+x), 17 mm
    // out. The centre stays 17 mm from it and has moved forward and to the left.
    let a = 125.5f64.to_radians();
    let pivot = Point::new(100.0 + 17.0 * a.cos(), 100.0 + 17.0 * a.sin());
    assert!(((pose.pos - pivot).norm() - 17.0).abs() < 1e-9);
    assert!(pose.pos.x > 100.0 && pose.pos.y > 100.0, "{:?}", pose.pos);
    let mut right = start();
    let mut duties = vec![(0, 255)];
    duties.extend(std::iter::repeat_n((0, 70), 31));
    drive(&model, &duties, &mut right);
    assert!((right.heading.to_degrees() + 45.0).abs() < 1e-9);
    let pivot = Point::new(100.0 + 17.0 * a.cos(), 100.0 - 17.0 * a.sin());
    assert!(((right.pos - pivot).norm() - 17.0).abs() < 1e-9);
    assert!(
        right.pos.x > 100.0 && right.pos.y < 100.0,
        "{:?}",
        right.pos
    );
}

#[test]
fn under_the_lateral_rule_one_motor_turns_about_the_outside_side_leg() {
    let model = MotorModel {
        pivot: LegPivot::LATERAL_OUTSIDE,
        ..MotorModel::ideal()
    };
    let mut pose = start();
    let mut duties = vec![(255, 0)];
    duties.extend(std::iter::repeat_n((70, 0), 31));
    drive(&model, &duties, &mut pose);
    assert!((pose.heading.to_degrees() - 45.0).abs() < 1e-9);
    // Pivot: the right leg, 15 mm to the right of the start heading (+x): at (100, 85).
    let pivot = Point::new(100.0, 85.0);
    assert!(((pose.pos - pivot).norm() - 15.0).abs() < 1e-9);
}

#[test]
fn motors_need_a_spin_up_kick_and_work_best_at_their_calibration() {
    let model = MotorModel::ideal();
    let mut pose = start();
    drive(&model, &[(70, 70); 31], &mut pose);
    assert_eq!(pose, start(), "no kick from rest: the motors never start");
    assert_eq!(effectiveness(70, 70.0, 40.0), 1.0);
    assert_eq!(effectiveness(90, 70.0, 40.0), 0.5);
    assert_eq!(effectiveness(255, 70.0, 40.0), 0.0);
    let mut slow = start();
    let mut duties = vec![(255, 255)];
    duties.extend(std::iter::repeat_n((90, 90), 31));
    drive(&model, &duties, &mut slow);
    assert!(((slow.pos - start().pos).norm() - 5.0).abs() < 1e-9);
}

#[test]
fn a_full_firmware_step_covers_one_world_unit_and_a_full_turn_half_a_circle() {
    let model = MotorModel::ideal();
    let cfg = MotionConfig::default();
    let units = Units::default();
    let schedule = MotorSchedule::plan(ActionQ { r: 127, phi: 127 }, &cfg);
    let duties: Vec<(u8, u8)> = (0..schedule.duration())
        .map(|t| schedule.motors_at(t, &cfg.calibration))
        .collect();
    let mut pose = start();
    drive(&model, &duties, &mut pose);
    // a_phi = pi: the firmware rounds to whole ticks, so within one tick's turn (1.45°).
    let turned = pose.heading.abs().to_degrees();
    assert!((turned - 180.0).abs() < 1.5, "turned {turned}°");
    let forward_mm = schedule.forward_ticks() as f64 * model.mm_per_tick();
    let forward_u = units.to_units(forward_mm);
    assert!(
        (forward_u - 1.0).abs() < 0.02,
        "a_r = 1 drove {forward_u} u"
    );
}

#[test]
fn robots_differ_by_their_drawn_traits() {
    let model = MotorModel::default();
    let mut rng = stream(9, 9);
    let a = RobotTraits::draw(&model, &Calibration::default(), &mut rng);
    let b = RobotTraits::draw(&model, &Calibration::default(), &mut rng);
    assert_ne!(a.speed, b.speed);
    for t in [a, b] {
        assert!((0.3..=1.7).contains(&t.speed) && (0.3..=1.7).contains(&t.turn_left));
    }
}
