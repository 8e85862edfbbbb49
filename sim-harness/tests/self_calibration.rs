//! The turn-rate self-calibration in the Kilobot world's motor model and noisy IR channel:
//! robots across 13-45°/s measure their own mean turn rate within a few percent, and a world
//! with `self_calibrated` boots each robot's firmware with what its own run measured.

use firmware::calibration::Outcome;
use sim_harness::kilobot::calibrate::{run_calibration, true_turn_rate};
use sim_harness::kilobot::{KilobotConfig, RobotTraits};
use sim_harness::rng::stream;

fn traits_at(config: &KilobotConfig, deg_s: f64, seed: u64) -> RobotTraits {
    let mut c = *config;
    c.motors.turn_rate_range_deg_s = Some((deg_s, deg_s));
    let stored = c.controller.motion.calibration;
    RobotTraits::draw(&c.motors, &stored, &mut stream(seed, 9))
}

#[test]
fn robots_from_13_to_45_deg_s_measure_their_rate() {
    measure_rates(KilobotConfig::default(), "Kilobot legs");
}

#[test]
fn robots_on_the_lateral_legs_measure_their_rate_too() {
    // The procedure is laid out for the Kilobot's rear legs; on the other rule it must still
    // measure, within the same limits.
    let mut config = KilobotConfig::default();
    config.motors.pivot = sim_harness::pivot::LegPivot::LATERAL_OUTSIDE;
    measure_rates(config, "lateral legs");
}

fn measure_rates(config: KilobotConfig, legs: &str) {
    for deg_s in [13.0, 20.0, 30.0, 45.0] {
        let (mut failed, mut sum_err) = (0, 0.0);
        for seed in 0..100 {
            let traits = traits_at(&config, deg_s, seed);
            let run = run_calibration(&config, &traits, seed);
            let truth = true_turn_rate(&config, &traits);
            let Outcome::Measured(rate) = run.outcome else {
                failed += 1;
                continue;
            };
            let err = rate as f64 / truth - 1.0;
            sum_err += err.abs();
            // The cell holds whole °/s: at 13°/s rounding alone is up to 4 %.
            assert!(
                err.abs() < 0.08,
                "{deg_s} °/s seed {seed}: true {truth:.1}, got {rate}"
            );
        }
        let mean_err = sum_err / (100 - failed) as f64;
        eprintln!("{legs}, {deg_s} °/s: {failed} of 100 failed, mean |error| {mean_err:.3}");
        assert!(failed <= 5, "{deg_s} °/s: {failed} of 100 failed");
        assert!(mean_err < 0.03, "{deg_s} °/s: mean |error| {mean_err:.3}");
    }
}

#[test]
fn a_robot_whose_motors_do_not_turn_it_stores_nothing() {
    let config = KilobotConfig::default();
    let mut traits = traits_at(&config, 45.0, 1);
    // Its best duties are far from the stored ones: the turn duty does not move it.
    traits.optimum = [200.0; 4];
    let run = run_calibration(&config, &traits, 1);
    assert_eq!(run.outcome, Outcome::Failed);
}
