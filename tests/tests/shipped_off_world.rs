//! The shipped robot images off the world they were selected in, as firmware in the Kilobot
//! world: 100 episodes of seed 11 per condition, each condition on the same episodes, the
//! figure at control step 150 (edges; localized robots). On an open table every robot image
//! keeps at least 80 % of its walled-box figure and beats robots that stand still there; robots
//! that turn at 13 °/s keep at least 80 % of the 45 °/s figure when their firmware knows the
//! rate, stored in EEPROM or measured by the robot itself (`firmware::calibration`); and on the
//! lateral-outside legs ([`LegPivot::LATERAL_OUTSIDE`], the other turning rule) every image
//! still beats robots that stand still twice over, `localization-robot` keeping 90 % of what
//! the image it replaced, trained on those legs, scored there (3.33 robots).
//! `localization-robot` also keeps 70 % of its box figure on the nominal schedule at 13 °/s
//! (the graph images do not: results/FINDINGS.md, "Off the training world").
//!
//! Measured when shipped (box, open, 13 °/s stored, 13 °/s self-calibrated, 13 °/s nominal,
//! lateral legs): graph-4-robot 2.21, 2.24, 2.57, 2.72, 0.78, 1.65 edges; graph-6-robot 4.55,
//! 4.06, 4.40, 4.21, 1.53, 2.28; localization-robot 3.47, 3.32, 4.37, 4.11, 2.64, 3.14 robots.
//! The images these replaced, trained on the lateral legs only, fail here on the Kilobot's:
//! graph-4-robot and graph-6-robot keep 75 % and 67 % of their box figures in the open (1.22
//! and 2.48 edges in the box, 40 % and 46 % of what they score on their own legs).

use policy_format::TaskKind;
use sim_harness::kilobot::{evaluate_acting, Acting, Baseline, Boundary, KilobotConfig};
use sim_harness::pivot::LegPivot;
use std::path::PathBuf;

const EPISODES: usize = 100;
const SEED: u64 = 11;

fn image(stem: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../policies")
        .join(format!("{stem}.kpol"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// How the robots of a condition differ from the default Kilobot world.
#[derive(Clone, Copy)]
struct Condition {
    boundary: Boundary,
    turn_deg_s: Option<f64>,
    rates_stored: bool,
    self_calibrated: bool,
    legs: LegPivot,
    acting: Acting<'static>,
}

const BOX: Condition = Condition {
    boundary: Boundary::Walls,
    turn_deg_s: None,
    rates_stored: false,
    self_calibrated: false,
    legs: LegPivot::KILOBOT,
    acting: Acting::Firmware,
};

/// The mean count at step 150 of `stem` (on `agents` robots) under `c`.
fn figure(bytes: &[u8], task: TaskKind, agents: usize, c: Condition) -> f64 {
    let mut config = KilobotConfig::default();
    config.arena.boundary = c.boundary;
    config.motors.turn_rate_range_deg_s = c.turn_deg_s.map(|t| (t, t));
    config.motors.rates_stored = c.rates_stored;
    config.motors.self_calibrated = c.self_calibrated;
    config.motors.pivot = c.legs;
    let run = (agents, EPISODES, SEED);
    let (report, _) =
        evaluate_acting(bytes, c.acting, &config, task, run, &mut ()).expect("Kilobot episodes");
    let at = match task {
        TaskKind::Graph => report.edges_per_step_at,
        TaskKind::Localization => report.localized_per_step_at,
    };
    at.expect("per-step figures")["150"]
}

/// What else one image is held to beyond the common goals.
struct Extra {
    /// 13 °/s on the nominal 45 °/s schedule keeps this share of the box figure.
    nominal_13: Option<f64>,
    /// On the lateral legs, at least this (the figure the image it replaced had there, less
    /// 10 %).
    lateral_floor: Option<f64>,
}

impl Extra {
    const NONE: Extra = Extra {
        nominal_13: None,
        lateral_floor: None,
    };
}

/// Asserts the open-table, 13 °/s and other-legs goals for one image (13 °/s with stored and
/// with self-calibrated rates) and its [`Extra`] ones.
fn holds_off_its_world(stem: &str, task: TaskKind, agents: usize, extra: Extra) {
    let bytes = image(stem);
    let at = |c| figure(&bytes, task, agents, c);
    let open = Condition {
        boundary: Boundary::Open,
        ..BOX
    };
    let (in_box, in_open) = (at(BOX), at(open));
    let still = at(Condition {
        acting: Acting::Baseline(Baseline::Still),
        ..open
    });
    assert!(
        in_open >= 0.8 * in_box && in_open > 1.5 * still,
        "{stem}: open {in_open:.2}, box {in_box:.2}, still robots in the open {still:.2}"
    );
    let slow = Condition {
        turn_deg_s: Some(13.0),
        ..BOX
    };
    let stored = at(Condition {
        rates_stored: true,
        ..slow
    });
    assert!(
        stored >= 0.8 * in_box,
        "{stem}: 13 °/s with stored rates {stored:.2}, 45 °/s {in_box:.2}"
    );
    let measured = at(Condition {
        self_calibrated: true,
        ..slow
    });
    assert!(
        measured >= 0.8 * in_box,
        "{stem}: 13 °/s self-calibrated {measured:.2}, 45 °/s {in_box:.2}"
    );
    if let Some(share) = extra.nominal_13 {
        let nominal = at(slow);
        assert!(
            nominal >= share * in_box,
            "{stem}: 13 °/s on the nominal schedule {nominal:.2}, 45 °/s {in_box:.2}"
        );
    }
    let lateral = Condition {
        legs: LegPivot::LATERAL_OUTSIDE,
        ..BOX
    };
    let (on_lateral, still_lateral) = (
        at(lateral),
        at(Condition {
            acting: Acting::Baseline(Baseline::Still),
            ..lateral
        }),
    );
    assert!(
        on_lateral > 2.0 * still_lateral && on_lateral >= extra.lateral_floor.unwrap_or(0.0),
        "{stem}: on the lateral legs {on_lateral:.2}, still robots {still_lateral:.2}"
    );
}

#[test]
fn graph_4_robot_holds_up_on_an_open_table_with_stored_or_measured_rates_and_on_other_legs() {
    holds_off_its_world("graph-4-robot", TaskKind::Graph, 4, Extra::NONE);
}

#[test]
fn graph_6_robot_holds_up_on_an_open_table_with_stored_or_measured_rates_and_on_other_legs() {
    holds_off_its_world("graph-6-robot", TaskKind::Graph, 6, Extra::NONE);
}

#[test]
fn localization_robot_holds_up_on_an_open_table_at_13_degrees_per_second_and_on_other_legs() {
    let extra = Extra {
        nominal_13: Some(0.7),
        lateral_floor: Some(0.9 * 3.33),
    };
    holds_off_its_world("localization-robot", TaskKind::Localization, 8, extra);
}
