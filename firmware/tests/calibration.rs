//! The turn-rate self-calibration: its period estimate on series a pivoting robot would
//! measure, its refusal of series without a turn in them, and the procedure's phases, motor
//! commands and outcomes.

use firmware::calibration::{
    rotation_period_ticks, troughs_of, CalibrationConfig, CalibrationStatus, Outcome,
    TurnCalibrator,
};
use firmware::message::{KiloMessage, Payload};
use firmware::motion::StoredRates;
use proptest::prelude::*;

/// Distance (mm) from a reference `d0` mm away to a robot spinning at `deg_s` on a leg 15 mm
/// from its centre, `t` ticks into the spin (31 ticks/s).
fn pivot_distance(deg_s: f64, d0: f64, t: f64) -> f64 {
    let a = (deg_s * t / 31.0).to_radians();
    let (x, y) = (15.0 * a.cos(), 15.0 * a.sin());
    ((d0 - x).powi(2) + y * y).sqrt()
}

/// A small deterministic generator for noise and drops.
struct Lcg(u64);
impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.unit().max(1e-12), self.unit());
        (-2.0 * u.ln()).sqrt() * (core::f64::consts::TAU * v).cos()
    }
}

/// Samples every 16 ticks for `ticks`, with Gaussian noise `sigma` and a fraction `drop`
/// of messages lost.
fn series(deg_s: f64, sigma: f64, drop: f64, ticks: u16, seed: u64) -> (Vec<u16>, Vec<u8>) {
    let mut rng = Lcg(seed);
    let (mut at, mut d) = (Vec::new(), Vec::new());
    for t in (0..ticks).step_by(16) {
        if rng.unit() < drop {
            continue;
        }
        let v = pivot_distance(deg_s, 60.0, t as f64) + sigma * rng.normal();
        at.push(t);
        d.push(v.round().clamp(0.0, 255.0) as u8);
    }
    (at, d)
}

fn rate_of(at: &[u16], d: &[u8]) -> Option<f64> {
    rotation_period_ticks(at, d).map(|p| 360.0 * 31.0 * 16.0 / p as f64)
}

#[test]
fn clean_pivot_series_give_their_rate_within_two_percent() {
    for deg_s in [13.0, 20.0, 30.0, 45.0, 60.0] {
        let (at, d) = series(deg_s, 0.0, 0.0, 3_100, 1);
        let got = rate_of(&at, &d).unwrap_or_else(|| panic!("{deg_s}: no period"));
        assert!(
            (got / deg_s - 1.0).abs() < 0.02,
            "{deg_s} °/s measured {got}"
        );
    }
}

#[test]
fn noisy_lossy_series_give_their_rate_within_four_percent() {
    let mut none = 0;
    for seed in 0..20 {
        for deg_s in [13.0, 25.0, 45.0] {
            let (at, d) = series(deg_s, 3.0, 0.2, 3_100, seed);
            let Some(got) = rate_of(&at, &d) else {
                // A burst of lost messages over a trough and its neighbours.
                none += 1;
                continue;
            };
            assert!(
                (got / deg_s - 1.0).abs() < 0.04,
                "{deg_s} seed {seed}: {got}"
            );
        }
    }
    assert!(none <= 2, "{none} of 60 series gave no period");
}

#[test]
fn series_without_a_turn_give_no_period() {
    // Standing still: noise only, however long.
    for seed in 0..50 {
        let mut rng = Lcg(seed);
        let at: Vec<u16> = (0..3_100).step_by(16).collect();
        let d: Vec<u8> = at
            .iter()
            .map(|_| (60.0 + 3.0 * rng.normal()).round() as u8)
            .collect();
        assert_eq!(rotation_period_ticks(&at, &d), None, "seed {seed}");
    }
    // Flat, empty, single samples, less than one turn.
    assert_eq!(rotation_period_ticks(&[0, 16, 32], &[60, 60, 60]), None);
    assert_eq!(rotation_period_ticks(&[], &[]), None);
    assert_eq!(rotation_period_ticks(&[5], &[80]), None);
    let (at, d) = series(13.0, 0.0, 0.0, 1_500, 1);
    assert!(troughs_of(&at, &d).count < 3);
    assert_eq!(rotation_period_ticks(&at, &d), None);
}

proptest! {
    /// Whatever the samples, the estimate never panics and any rate it gives is one the
    /// EEPROM cell accepts.
    #[test]
    fn any_series_is_safe(at in proptest::collection::vec(any::<u16>(), 0..200),
                          d in proptest::collection::vec(any::<u8>(), 0..200)) {
        let mut at = at;
        at.sort_unstable();
        let r = troughs_of(&at, &d);
        if let Some(rate) = r.rate_deg_s() {
            prop_assert!(StoredRates::TURN_RANGE.contains(&rate));
        }
    }
}

const REFERENCE: u16 = 7;

fn reference_message() -> KiloMessage {
    KiloMessage::encode(Payload {
        sender: REFERENCE,
        flags: 0,
    })
}

/// Runs a calibrator beside a reference for `ticks`, the robot turning at `ccw` and `cw` °/s
/// (its angle follows the motor commands it gives), a message every 16 ticks.
fn run(cal: &mut TurnCalibrator<300>, ccw: f64, cw: f64, ticks: u32) -> Vec<(u8, u8)> {
    let mut angle = 0.0f64;
    let mut commands = Vec::new();
    for now in 0..ticks {
        if now % 16 == 3 {
            // The centre circles the leg; only the angle matters for the distance.
            let x = 15.0 * angle.to_radians().cos();
            let y = 15.0 * angle.to_radians().sin();
            let d = ((60.0 - x).powi(2) + y * y).sqrt().round() as u16;
            cal.on_message(&reference_message(), d, now);
        }
        let cmd = cal.step(now);
        commands.push((cmd.left, cmd.right));
        match (cmd.left > 0, cmd.right > 0) {
            (true, false) => angle += ccw / 31.0,
            (false, true) => angle -= cw / 31.0,
            _ => {}
        }
    }
    commands
}

#[test]
fn the_procedure_spins_both_ways_and_measures_the_mean_rate() {
    let mut cal = TurnCalibrator::<300>::new(1, CalibrationConfig::default());
    assert_eq!(cal.outgoing(), None);
    let commands = run(&mut cal, 12.0, 16.0, 12_000);
    assert_eq!(cal.status(), CalibrationStatus::Done(Outcome::Measured(14)));
    assert_eq!(cal.rate().map(|r| r.turn_deg_s), Some(14));
    assert_eq!(cal.rate().map(|r| r.forward()), Some(None));
    // Kick, then the turn duty, counter-clockwise first; motors off at the end.
    let first = commands.iter().position(|c| *c != (0, 0)).unwrap();
    assert_eq!(commands[first], (255, 0));
    assert_eq!(commands[first + 1], (70, 0));
    assert!(commands.contains(&(0, 255)) && commands.contains(&(0, 70)));
    assert_eq!(*commands.last().unwrap(), (0, 0));
    // Done: it stands still and serves as the next robot's reference.
    let msg = cal.outgoing().expect("transmits once done");
    assert_eq!(msg.decode().map(|p| p.sender), Some(1));
}

#[test]
fn a_robot_that_hears_nobody_becomes_the_reference() {
    let mut cal = TurnCalibrator::<300>::new(1, CalibrationConfig::default());
    for now in 0..400 {
        assert_eq!(cal.step(now).left, 0);
    }
    assert_eq!(cal.status(), CalibrationStatus::Done(Outcome::Reference));
    assert_eq!(cal.rate(), None);
    assert!(cal.outgoing().is_some());
}

#[test]
fn a_robot_that_does_not_turn_fails_and_stores_nothing() {
    let mut cal = TurnCalibrator::<300>::new(1, CalibrationConfig::default());
    run(&mut cal, 0.0, 0.0, 16_000);
    assert_eq!(cal.status(), CalibrationStatus::Done(Outcome::Failed));
    assert_eq!(cal.rate(), None);
}

#[test]
fn corrupt_foreign_and_own_messages_are_ignored() {
    let mut cal = TurnCalibrator::<300>::new(1, CalibrationConfig::default());
    let mut bad = reference_message();
    bad.0[0] ^= 1;
    assert!(!cal.on_message(&bad, 60, 0));
    let own = KiloMessage::encode(Payload {
        sender: 1,
        flags: 0,
    });
    assert!(!cal.on_message(&own, 60, 0));
    cal.step(0);
    assert_eq!(cal.status(), CalibrationStatus::Listening);
    // The reference is locked in; another sender's samples are dropped while spinning.
    cal.on_message(&reference_message(), 60, 1);
    cal.step(2);
    assert!(matches!(cal.status(), CalibrationStatus::Spinning { .. }));
    let other = KiloMessage::encode(Payload {
        sender: 9,
        flags: 0,
    });
    assert!(!cal.on_message(&other, 50, 40));
    assert!(cal.on_message(&reference_message(), 50, 40));
}

#[test]
fn the_first_spin_stops_where_the_other_leg_lands_55_mm_away() {
    use firmware::calibration::{stop_phase_deg, LEG_RADIUS_MM};
    // The legs as the Kilobot world places them: left rear pivot, the right rear leg beside it.
    let a = 125.5f64.to_radians();
    let r = LEG_RADIUS_MM as f64;
    for pivot in [40u32, 52, 61, 70] {
        let p = pivot as f64;
        // At the trough the centre sits between the pivot (origin) and the reference, which
        // lies `p` along +x; the body heading is then `π − a` from +x (the pivot is at `a` in
        // the body frame). Turn the body counter-clockwise by the stop phase.
        let heading = core::f64::consts::PI - a + (stop_phase_deg(pivot) as f64).to_radians();
        let centre = [-r * (heading + a).cos(), -r * (heading + a).sin()];
        let other = [
            centre[0] + r * (heading - a).cos(),
            centre[1] + r * (heading - a).sin(),
        ];
        let d = ((other[0] - p).powi(2) + other[1].powi(2)).sqrt();
        assert!((d - 55.0).abs() < 3.0, "pivot {pivot}: {d:.1} mm");
    }
    // Too far for any phase: the nearest the other leg gets (35° past the trough); too near:
    // the farthest, half a turn on from there.
    assert_eq!(stop_phase_deg(120), 35);
    assert_eq!(stop_phase_deg(0), 215);
}

#[test]
fn a_restarted_calibrator_starts_over() {
    let mut cal = TurnCalibrator::<300>::new(0, CalibrationConfig::ZERO);
    cal.restart(1, CalibrationConfig::default());
    run(&mut cal, 30.0, 30.0, 12_000);
    assert_eq!(cal.status(), CalibrationStatus::Done(Outcome::Measured(30)));
    cal.restart(1, CalibrationConfig::default());
    assert_eq!(cal.status(), CalibrationStatus::Listening);
    assert_eq!(
        (cal.rate(), cal.outgoing(), cal.samples().0.len()),
        (None, None, 0)
    );
}

/// The inputs of robot-avr's `bench_calibration` (simavr), on the host: the answer the AVR
/// build must give (`cargo xtask avr-report` checks it is this 22 °/s).
#[test]
fn the_avr_bench_inputs_give_22_deg_s_on_the_host() {
    const CIRCLE_MM: [u8; 64] = [
        37, 37, 37, 38, 39, 39, 40, 42, 43, 44, 45, 47, 48, 50, 51, 53, 54, 56, 57, 58, 59, 61, 62,
        63, 63, 64, 65, 66, 66, 66, 67, 67, 67, 67, 67, 66, 66, 66, 65, 64, 63, 63, 62, 61, 59, 58,
        57, 56, 54, 53, 51, 50, 48, 47, 45, 44, 43, 42, 40, 39, 39, 38, 37, 37,
    ];
    let mut cal = TurnCalibrator::<300>::new(0, CalibrationConfig::ZERO);
    cal.restart(1, CalibrationConfig::default());
    let reference = reference_message();
    let mut angle: u16 = 0;
    let mut now = 0u32;
    while now < 9_000 {
        if now % 16 == 3 {
            let d = CIRCLE_MM[(angle >> 10) as usize & 63];
            cal.on_message(&reference, d as u16, now);
        }
        let cmd = cal.step(now);
        match (cmd.left, cmd.right) {
            (l, 0) if l > 0 && l < 255 => angle = angle.wrapping_add(117),
            (0, r) if r > 0 && r < 255 => angle = angle.wrapping_sub(141),
            _ => {}
        }
        if let CalibrationStatus::Done(_) = cal.status() {
            break;
        }
        now += 1;
    }
    assert_eq!(cal.status(), CalibrationStatus::Done(Outcome::Measured(22)));
}
