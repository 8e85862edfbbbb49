//! Unit tests of the paper world's internals: torus geometry, heading wrap, the cell grid's
//! candidate sets and the spec checks. The batch, its observations and rewards are tested
//! through the public API in `sim-harness/tests/paper_*.rs`.

use super::cells::CellGrid;
use super::torus::{wrap_angle, Torus};
use super::{state_dim, TaskKind, WorldSpec};
use crate::rng::{stream, unit_f32};
use core::f32::consts::PI;
use std::collections::BTreeMap;

#[test]
fn distances_wrap_around_the_seam() {
    let t = Torus::new(20.0);
    let d = t.dist2(-9.9, 0.0, 9.9, 0.0).sqrt();
    assert!((d - 0.2).abs() < 1e-5, "{d}");
    let d = t.dist2(0.0, -9.9, 0.0, 9.9).sqrt();
    assert!((d - 0.2).abs() < 1e-5, "{d}");
    // Both axes at once: corners are neighbours.
    let d = t.dist2(-9.5, -9.5, 9.5, 9.5).sqrt();
    assert!((d - 2f32.sqrt()).abs() < 1e-5, "{d}");
    // Never more than half the side per axis.
    assert!((t.fold(-10.0, 0.0).abs() - 10.0).abs() < 1e-6);
    assert!((t.fold(3.0, -3.0) - 6.0).abs() < 1e-6);
}

#[test]
fn wrap_keeps_the_half_open_interval() {
    let t = Torus::new(20.0);
    for v in [
        10.0, -10.0, 10.5, -10.5, 29.99, -30.0, 1e-9, -1e-9, 9.999_999, 1234.5,
    ] {
        let w = t.wrap(v);
        assert!((-10.0..10.0).contains(&w), "{v} -> {w}");
        let k = ((v - w) / 20.0).round();
        assert!((v - w - 20.0 * k).abs() < 1e-3, "{v} -> {w}");
    }
    // The smallest step below -L/2 must not round to +L/2.
    let v = -10.0f32 - f32::EPSILON * 8.0;
    assert!((-10.0..10.0).contains(&t.wrap(v)));
    for v in [PI, -PI, 3.0 * PI, -7.5, 7.5, 0.0, 100.0] {
        let w = wrap_angle(v);
        assert!((-PI..PI).contains(&w), "{v} -> {w}");
        assert!((w.cos() - v.cos()).abs() < 1e-4 && (w.sin() - v.sin()).abs() < 1e-4);
    }
}

#[test]
fn circle_encoding_has_no_jump_at_the_seam() {
    let t = Torus::new(30.0);
    let [a, b] = t.circle(-15.0);
    let [c, d] = t.circle(14.999_99);
    assert!((a - c).abs() < 1e-4 && (b - d).abs() < 1e-4);
    let [c0, s0] = t.circle(0.0);
    assert!((c0 - 1.0).abs() < 1e-6 && s0.abs() < 1e-6);
}

#[test]
fn cell_pairs_are_every_pair_within_reach_once() {
    let reach = 4.0 + 1.0 / 256.0;
    for side in [20.0f32, 30.0, 12.5] {
        let mut g = CellGrid::new(side, reach, 300).expect("at least 3 cells");
        assert!(g.cells_per_axis() >= 3);
        assert!(side / g.cells_per_axis() as f32 >= reach);
        let t = Torus::new(side);
        let mut rng = stream(7, side as u64);
        let x: Vec<f32> = (0..300)
            .map(|_| t.wrap((unit_f32(&mut rng) - 0.5) * side))
            .collect();
        // Crowd some agents onto cell borders and the seam.
        let y: Vec<f32> = (0..300)
            .map(|i| {
                if i % 5 == 0 {
                    t.wrap(-side / 2.0 + (i % 3) as f32 * side / g.cells_per_axis() as f32)
                } else {
                    t.wrap((unit_f32(&mut rng) - 0.5) * side)
                }
            })
            .collect();
        g.build(&x, &y, &[]);
        let mut slots: Vec<u32> = g.sorted_idx().to_vec();
        slots.sort_unstable();
        assert_eq!(
            slots,
            (0..300).collect::<Vec<u32>>(),
            "every agent in one slot"
        );
        let mut got = BTreeMap::new();
        let idx = g.sorted_idx().to_vec();
        g.for_each_pair(&t, reach * reach, |a, b, v| {
            let (i, j) = (idx[a].min(idx[b]), idx[a].max(idx[b]));
            assert!(
                got.insert((i, j), v).is_none(),
                "pair {i} {j} visited twice"
            );
        });
        let mut want = BTreeMap::new();
        for i in 0..300u32 {
            for j in i + 1..300 {
                let v = t.dist2(x[i as usize], y[i as usize], x[j as usize], y[j as usize]);
                if v <= reach * reach {
                    want.insert((i, j), v);
                }
            }
        }
        assert_eq!(got, want, "side {side}");
        assert!(want.len() > 300);
    }
    // Too small a torus for 3 cells: no grid.
    assert!(CellGrid::new(10.0, reach, 4).is_none());
}

#[test]
fn specs_are_checked() {
    let ok = WorldSpec::paper(TaskKind::Graph, 8);
    assert!(ok.validate().is_ok());
    assert_eq!(ok.input_len(), 10 * 23);
    assert_eq!(
        WorldSpec::paper(TaskKind::Localization, 8).input_len(),
        10 * 26
    );
    let mut bad = ok;
    bad.agents = 0;
    assert!(bad.validate().is_err());
    let mut bad = ok;
    bad.obs = WorldSpec::paper(TaskKind::Localization, 8).obs;
    assert!(bad.validate().is_err(), "task features must match the task");
    let mut bad = ok;
    bad.obs.history = 30;
    assert!(bad.validate().is_err(), "history beyond the capacity");
    assert_eq!(state_dim(TaskKind::Graph, 5), 30);
    assert_eq!(state_dim(TaskKind::Localization, 5), 39);
}

#[test]
fn distance_features_are_the_torus_distances_after_the_poses() {
    use super::{BatchEnv, CriticState};
    for task in [TaskKind::Graph, TaskKind::Localization] {
        let m = 5;
        let plain = WorldSpec::paper(task, m);
        let spec = WorldSpec {
            critic_state: CriticState::PosesAndDistances,
            ..plain
        };
        let pairs = m * (m - 1) / 2;
        let extra = pairs + if task == TaskKind::Localization { m } else { 0 };
        assert_eq!(spec.state_dim(), plain.state_dim() + extra);
        let (a, b) = (
            BatchEnv::new(plain, 2, 3).unwrap(),
            BatchEnv::new(spec, 2, 3).unwrap(),
        );
        let mut sa = vec![0.0; 2 * plain.state_dim()];
        let mut sb = vec![0.0; 2 * spec.state_dim()];
        a.write_states(&mut sa);
        b.write_states(&mut sb);
        let torus = Torus::new(plain.side);
        let d = plain.obs.comm_radius_q8 as f32 / 256.0;
        for env in 0..2 {
            let (ra, rb) = (
                &sa[env * plain.state_dim()..(env + 1) * plain.state_dim()],
                &sb[env * spec.state_dim()..(env + 1) * spec.state_dim()],
            );
            assert_eq!(&rb[..ra.len()], ra, "the poses come first, unchanged");
            let v = b.agent_view(env);
            let mut at = ra.len();
            for i in 0..m {
                for j in i + 1..m {
                    let want = torus.dist2(v.x[i], v.y[i], v.x[j], v.y[j]).sqrt() / d;
                    assert!((rb[at] - want).abs() < 1e-5, "pair ({i},{j})");
                    at += 1;
                }
            }
            if task == TaskKind::Localization {
                for i in 0..m {
                    let t = v.target.expect("localization has a target");
                    let want = torus.dist2(v.x[i], v.y[i], t[0], t[1]).sqrt() / d;
                    assert!((rb[at] - want).abs() < 1e-5, "agent {i} to the target");
                    at += 1;
                }
            }
            assert_eq!(at, rb.len());
        }
    }
}

#[test]
fn motor_features_are_each_agents_multipliers_after_the_distances() {
    use super::{BatchEnv, CriticState, RobotModel};
    for task in [TaskKind::Graph, TaskKind::Localization] {
        let m = 4;
        // Fixed rates, no spread: every agent's multipliers are known exactly.
        let robot = RobotModel {
            turn_rate_scale: Some((0.5, 0.5)),
            speed_scale: Some((0.75, 0.75)),
            ..RobotModel::NONE
        };
        let distances = WorldSpec {
            critic_state: CriticState::PosesAndDistances,
            robot,
            ..WorldSpec::paper(task, m)
        };
        let motors = WorldSpec {
            critic_state: CriticState::PosesDistancesAndMotors,
            ..distances
        };
        assert_eq!(motors.state_dim(), distances.state_dim() + 3 * m);
        let (a, b) = (
            BatchEnv::new(distances, 2, 3).unwrap(),
            BatchEnv::new(motors, 2, 3).unwrap(),
        );
        let mut sa = vec![0.0; 2 * distances.state_dim()];
        let mut sb = vec![0.0; 2 * motors.state_dim()];
        a.write_states(&mut sa);
        b.write_states(&mut sb);
        for env in 0..2 {
            let rb = &sb[env * motors.state_dim()..(env + 1) * motors.state_dim()];
            let ra = &sa[env * distances.state_dim()..(env + 1) * distances.state_dim()];
            assert_eq!(
                &rb[..ra.len()],
                ra,
                "poses and distances come first, unchanged"
            );
            assert_eq!(&rb[ra.len()..], [0.5, 0.5, 0.75].repeat(m).as_slice());
        }
    }
}
