//! The shipped robot images off the world they were selected in, as firmware in the Kilobot
//! world: 100 episodes of seed 11 per condition, each condition on the same episodes, the
//! figure at control step 150 (edges; localized robots). On an open table every robot image
//! keeps at least 80 % of its walled-box figure and beats robots that stand still there; robots
//! that turn at 13 °/s keep at least 80 % of the 45 °/s figure when their firmware knows the
//! rate, stored in EEPROM or measured by the robot itself (`firmware::calibration`), and
//! `localization-robot` also on the nominal schedule (the graph images do not:
//! results/FINDINGS.md, "Off the training world").
//!
//! Measured when shipped (box, open, 13 °/s stored, 13 °/s self-calibrated, 13 °/s nominal):
//! graph-4-robot 3.04, 2.98, 3.18, 2.98, 0.81 edges; graph-6-robot 5.38, 5.02, 5.61, 5.35,
//! 2.18; localization-robot 3.33, 3.12, 3.91, 3.74, 2.77 robots. The box-only images these
//! replaced fail here: graph-4-robot and graph-6-robot keep 79 % and 71 % in the open,
//! `localization` 69 % at 13 °/s with stored rates. At 30 episodes the old graph-4-robot would
//! pass (90 % in the open), hence 100.

use policy_format::TaskKind;
use sim_harness::kilobot::{evaluate_acting, Acting, Baseline, Boundary, KilobotConfig};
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
    acting: Acting<'static>,
}

const BOX: Condition = Condition {
    boundary: Boundary::Walls,
    turn_deg_s: None,
    rates_stored: false,
    self_calibrated: false,
    acting: Acting::Firmware,
};

/// The mean count at step 150 of `stem` (on `agents` robots) under `c`.
fn figure(bytes: &[u8], task: TaskKind, agents: usize, c: Condition) -> f64 {
    let mut config = KilobotConfig::default();
    config.arena.boundary = c.boundary;
    config.motors.turn_rate_range_deg_s = c.turn_deg_s.map(|t| (t, t));
    config.motors.rates_stored = c.rates_stored;
    config.motors.self_calibrated = c.self_calibrated;
    let run = (agents, EPISODES, SEED);
    let (report, _) =
        evaluate_acting(bytes, c.acting, &config, task, run, &mut ()).expect("Kilobot episodes");
    let at = match task {
        TaskKind::Graph => report.edges_per_step_at,
        TaskKind::Localization => report.localized_per_step_at,
    };
    at.expect("per-step figures")["150"]
}

/// Asserts the open-table and 13 °/s goals for one image (13 °/s with stored and with
/// self-calibrated rates); `nominal_13` also asserts the 13 °/s robot on the nominal 45 °/s
/// schedule.
fn holds_off_its_world(stem: &str, task: TaskKind, agents: usize, nominal_13: bool) {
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
    if nominal_13 {
        let nominal = at(slow);
        assert!(
            nominal >= 0.8 * in_box,
            "{stem}: 13 °/s on the nominal schedule {nominal:.2}, 45 °/s {in_box:.2}"
        );
    }
}

#[test]
fn graph_4_robot_holds_up_on_an_open_table_and_with_stored_or_measured_rates() {
    holds_off_its_world("graph-4-robot", TaskKind::Graph, 4, false);
}

#[test]
fn graph_6_robot_holds_up_on_an_open_table_and_with_stored_or_measured_rates() {
    holds_off_its_world("graph-6-robot", TaskKind::Graph, 6, false);
}

#[test]
fn localization_robot_holds_up_on_an_open_table_and_at_13_degrees_per_second() {
    holds_off_its_world("localization-robot", TaskKind::Localization, 8, true);
}
