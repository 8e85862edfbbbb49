//! The Kilobot world's motor model against Kilombo's own trajectories.
//!
//! `tests/data/kilombo_trajectories.json` holds one robot's pose after every second of
//! scripted motor sequences (left, right, forward, stops and alternations, 20 s each), recorded
//! from Kilombo built from source (JIC-CSB/kilombo, the commit the file names) at its default
//! rates (13 °/s, 7 mm/s) and at 45 °/s, 10 mm/s; the file says how. The Kilobot world with
//! Kilombo's settings (its rates, the default [`LegPivot::KILOBOT`] legs, no noise or spread,
//! duties at the calibrated 75) must land within 0.5 mm and 0.5° of every pose.
//!
//! Kilombo's frame is its screen's: `x` right, `y` down, heading `(sin d, cos d)`. Seen from
//! above, in this world's right-handed frame, that is the mirror image `(x, −y)` with heading
//! `d − π/2`; under it both agree that the left motor turns a robot to its left (kilolib's
//! `kilo_turn_left` is the left motor's duty) about its left rear leg.
//!
//! Collisions are not compared: Kilombo pushes each overlapping pair 1 mm apart per step
//! (`separate_clashing_bots`), this world resolves every overlap within the tick
//! ([`sim_harness::kilobot::CollisionConfig`]), so pushes differ by design.

use firmware::motion::Calibration;
use serde::Deserialize;
use sim_harness::kilobot::motion::{wrap_angle, MotorState, Pose, RobotTraits};
use sim_harness::kilobot::{MotorModel, Point, TICKS_PER_SECOND};
use sim_harness::pivot::LegPivot;
use sim_harness::rng::stream;

const FIXTURE: &str = "tests/data/kilombo_trajectories.json";
const MAX_POSITION_MM: f64 = 0.5;
const MAX_HEADING_DEG: f64 = 0.5;

#[derive(Deserialize)]
struct Fixture {
    kilombo_commit: String,
    settings: Vec<Setting>,
}

#[derive(Deserialize)]
struct Setting {
    name: String,
    turn_rate_deg_s: f64,
    speed_mm_s: f64,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    phases: Vec<Phase>,
    poses: Vec<KilomboPose>,
}

#[derive(Deserialize)]
struct Phase {
    left: u8,
    right: u8,
    seconds: u32,
}

#[derive(Deserialize)]
struct KilomboPose {
    t: f64,
    x: f64,
    y: f64,
    direction: f64,
}

impl KilomboPose {
    /// This world's pose for Kilombo's (module docs: the mirror of its screen frame).
    fn pose(&self) -> Pose {
        Pose {
            pos: Point::new(self.x, -self.y),
            heading: wrap_angle(self.direction - core::f64::consts::FRAC_PI_2),
        }
    }
}

/// Kilombo's settings in this world: its rates, the Kilobot's legs, nothing random, no
/// spin-up needed (Kilombo ignores `spinup_motors`), best duties at its calibrated 75.
fn kilombo_world(setting: &Setting) -> (MotorModel, RobotTraits) {
    let model = MotorModel {
        forward_speed_mm_s: setting.speed_mm_s,
        turn_rate_deg_s: setting.turn_rate_deg_s,
        require_spinup: false,
        ..MotorModel::ideal()
    };
    assert_eq!(model.pivot, LegPivot::KILOBOT, "the default geometry");
    let duty = Calibration {
        turn_left: 75,
        turn_right: 75,
        straight_left: 75,
        straight_right: 75,
    };
    (model, RobotTraits::nominal(&duty))
}

/// The position (mm) and heading (degrees) error at each of a case's poses, the robot turning
/// about `pivot`.
fn errors(setting: &Setting, case: &Case, pivot: LegPivot) -> Vec<(f64, f64)> {
    let (model, traits) = kilombo_world(setting);
    let traits = RobotTraits { pivot, ..traits };
    let ticks_per_second = TICKS_PER_SECOND as u32;
    let duties: Vec<(u8, u8)> = case
        .phases
        .iter()
        .flat_map(|p| {
            std::iter::repeat_n((p.left, p.right), (p.seconds * ticks_per_second) as usize)
        })
        .collect();
    let mut pose = case.poses[0].pose();
    let mut state = MotorState::default();
    let mut rng = stream(0, 0);
    let mut tick = 0usize;
    let mut out = Vec::with_capacity(case.poses.len());
    for expected in &case.poses {
        let until = (expected.t * TICKS_PER_SECOND).round() as usize;
        assert!(
            until <= duties.len(),
            "{}: pose at {} s past the script",
            case.name,
            expected.t
        );
        while tick < until {
            model.step(&traits, &mut state, &mut pose, duties[tick], &mut rng);
            tick += 1;
        }
        let want = expected.pose();
        out.push((
            (pose.pos - want.pos).norm(),
            wrap_angle(pose.heading - want.heading).abs().to_degrees(),
        ));
    }
    out
}

/// The worst position (mm) and heading (degrees) error of one case over all its poses, on the
/// Kilobot's legs.
fn worst_error(setting: &Setting, case: &Case) -> (f64, f64) {
    errors(setting, case, LegPivot::KILOBOT)
        .into_iter()
        .fold((0.0f64, 0.0f64), |(mm, deg), (m, d)| {
            (mm.max(m), deg.max(d))
        })
}

fn fixture() -> Fixture {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_kilobot_world_walks_kilombos_trajectories_within_half_a_millimetre_and_degree() {
    let fixture = fixture();
    assert_eq!(
        fixture.kilombo_commit.len(),
        40,
        "the fixture names Kilombo's commit"
    );
    assert_eq!(fixture.settings.len(), 2);
    let mut cases = 0;
    for setting in &fixture.settings {
        for case in &setting.cases {
            assert!(case.poses.len() >= 20, "{}: a pose a second", case.name);
            let (mm, deg) = worst_error(setting, case);
            println!(
                "{} / {}: worst {mm:.2e} mm, {deg:.2e}°",
                setting.name, case.name
            );
            assert!(
                mm <= MAX_POSITION_MM && deg <= MAX_HEADING_DEG,
                "{} / {}: {mm} mm, {deg}° off Kilombo",
                setting.name,
                case.name
            );
            cases += 1;
        }
    }
    assert!(cases >= 12, "{cases} cases");
}

#[test]
fn the_earlier_lateral_rule_does_not_walk_them() {
    // The check can fail: the geometry this world used before misses Kilombo's turns by
    // far more than the tolerance.
    let fixture = fixture();
    let setting = &fixture.settings[0];
    let case = setting
        .cases
        .iter()
        .find(|c| c.name.starts_with("left1-right1"))
        .expect("an alternating case");
    // The script ends with the last pose.
    let total: u32 = case.phases.iter().map(|p| p.seconds).sum();
    assert_eq!(case.poses.last().unwrap().t, total as f64);
    let (off, _) = *errors(setting, case, LegPivot::LATERAL_OUTSIDE)
        .last()
        .unwrap();
    assert!(off > 10.0 * MAX_POSITION_MM, "only {off} mm off");
}
