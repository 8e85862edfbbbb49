//! The paper world's robot model (`sim_harness::paper::robot_model`) through the batch API: bodies
//! never end a step overlapping, a turn pivots on a leg, the model is reproducible, and with
//! the model off nothing changes.

use sim_harness::paper::{BatchEnv, RobotModel, TaskKind, Torus, WorldSpec};

fn spec(robot: RobotModel, agents: usize) -> WorldSpec {
    WorldSpec {
        robot,
        ..WorldSpec::paper(TaskKind::Graph, agents)
    }
}

/// Steps `env` with a fixed pseudo-random action pattern for `steps` steps, returning every
/// step's positions.
fn roll(env: &mut BatchEnv, steps: usize) -> Vec<(Vec<f32>, Vec<f32>)> {
    let n = env.rows();
    let mut out = Vec::new();
    for t in 0..steps {
        let actions: Vec<f32> = (0..n)
            .flat_map(|i| {
                let k = (i * 7 + t * 3) % 11;
                [k as f32 / 10.0, (k as f32 - 5.0) * 0.6]
            })
            .collect();
        env.step(&actions);
        let v = env.agent_view(0);
        out.push((v.x.to_vec(), v.y.to_vec()));
    }
    out
}

#[test]
fn bodies_never_end_a_step_overlapping() {
    let model = RobotModel::kilobot(17.5);
    // 12 agents crowd a 20 x 20 torus enough to collide often.
    let mut env = BatchEnv::new(spec(model, 12), 1, 5).unwrap();
    env.reset();
    let torus = Torus::new(20.0);
    let mut closest = f32::MAX;
    for (x, y) in roll(&mut env, 300) {
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                closest = closest.min(torus.dist2(x[i], y[i], x[j], y[j]).sqrt());
            }
        }
    }
    // Eight sweeps settle a dozen bodies to within a few hundredths of a unit (< 1 mm).
    assert!(
        closest > model.body_diameter - 0.05,
        "closest pair {closest} < body {}",
        model.body_diameter
    );
    // Point agents do come closer than a body (so the test above can fail).
    let mut env = BatchEnv::new(spec(RobotModel::NONE, 12), 1, 5).unwrap();
    env.reset();
    let mut closest = f32::MAX;
    for (x, y) in roll(&mut env, 300) {
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                closest = closest.min(torus.dist2(x[i], y[i], x[j], y[j]).sqrt());
            }
        }
    }
    assert!(closest < 1.886 - 0.05, "{closest}");
}

#[test]
fn a_pure_turn_pivots_on_a_leg() {
    let model = RobotModel {
        pivot_offset: 0.857,
        ..RobotModel::NONE
    };
    let mut env = BatchEnv::new(spec(model, 1), 1, 1).unwrap();
    env.set_state(0, &[0.0], &[0.0], &[0.0], None);
    // A half turn counter-clockwise about the right leg at (0, -o): the centre ends at
    // (0, -2o), heading -x.
    env.step(&[0.0, core::f32::consts::PI]);
    let v = env.agent_view(0);
    assert!(v.x[0].abs() < 1e-4, "{}", v.x[0]);
    assert!((v.y[0] + 2.0 * 0.857).abs() < 1e-4, "{}", v.y[0]);
    // Without the model the agent turns in place.
    let mut env = BatchEnv::new(spec(RobotModel::NONE, 1), 1, 1).unwrap();
    env.set_state(0, &[0.0], &[0.0], &[0.0], None);
    env.step(&[0.0, core::f32::consts::PI]);
    let v = env.agent_view(0);
    assert_eq!((v.x[0], v.y[0]), (0.0, 0.0));
}

#[test]
fn a_half_turn_about_the_inside_rear_leg_lands_two_legs_away() {
    use sim_harness::pivot::LegPivot;
    let k = LegPivot::KILOBOT.scaled(1.0 / 17.5);
    let model = RobotModel {
        pivot_offset: k.radius as f32,
        pivot_side: k.side,
        pivot_angle_deg: k.angle_deg as f32,
        ..RobotModel::NONE
    };
    let mut env = BatchEnv::new(spec(model, 1), 1, 1).unwrap();
    env.set_state(0, &[0.0], &[0.0], &[0.0], None);
    // Heading +x, turning left about the left rear leg at r·(cos 125.5°, sin 125.5°).
    env.step(&[0.0, core::f32::consts::PI]);
    let v = env.agent_view(0);
    let a = 125.5f32.to_radians();
    let (lx, ly) = (k.radius as f32 * a.cos(), k.radius as f32 * a.sin());
    assert!(
        (v.x[0] - 2.0 * lx).abs() < 1e-4,
        "{} vs {}",
        v.x[0],
        2.0 * lx
    );
    assert!(
        (v.y[0] - 2.0 * ly).abs() < 1e-4,
        "{} vs {}",
        v.y[0],
        2.0 * ly
    );
}

#[test]
fn the_model_is_reproducible_and_changes_what_agents_observe() {
    let model = RobotModel::kilobot(17.5);
    // The same start for every model (the model's own draws shift later resets).
    let run = |robot: RobotModel| {
        let mut env = BatchEnv::new(spec(robot, 6), 2, 9).unwrap();
        let xs = [0.0, 1.0, 2.2, -1.5, 3.0, -3.0];
        let ys = [0.0, 1.5, -0.5, 2.0, 2.5, -2.0];
        let phis = [0.0, 1.0, 2.0, 3.0, -1.0, -2.0];
        env.set_state(0, &xs, &ys, &phis, None);
        let poses = roll(&mut env, 40);
        let mut hist = vec![0i8; env.rows() * env.input_len()];
        env.write_histories_i8(&mut hist);
        (poses, hist, env.rewards().to_vec())
    };
    assert_eq!(run(model), run(model));
    let (paper_poses, paper_hist, _) = run(RobotModel::NONE);
    let (robot_poses, robot_hist, _) = run(model);
    assert_ne!(paper_poses, robot_poses);
    assert_ne!(paper_hist, robot_hist);
    // Lag alone (no other effect) changes observations but not the motion.
    let lag = RobotModel {
        sensing_lag: true,
        ..RobotModel::NONE
    };
    let (lag_poses, lag_hist, _) = run(lag);
    assert_eq!(lag_poses, paper_poses);
    assert_ne!(lag_hist, paper_hist);
}

#[test]
fn a_bad_model_is_refused() {
    let bad = RobotModel {
        pivot_offset: -1.0,
        ..RobotModel::NONE
    };
    assert!(BatchEnv::new(spec(bad, 4), 1, 0).is_err());
}

#[test]
fn the_open_arena_starts_at_paper_density_and_never_wraps() {
    use sim_harness::paper::robot_model::open_start_side;
    let model = RobotModel {
        open_arena: true,
        ..RobotModel::NONE
    };
    let agents = 4;
    let mut env = BatchEnv::new(spec(model, agents), 1, 3).unwrap();
    env.reset();
    let half = open_start_side(agents) / 2.0;
    let v = env.agent_view(0);
    assert!(v.x.iter().chain(v.y).all(|c| c.abs() <= half), "{:?}", v.x);
    // Straight ahead for 30 full steps: 30 u from where each agent started, past the paper
    // torus's seam, distances plain.
    env.set_state(
        0,
        &[9.0, 9.0, -9.0, 0.0],
        &[0.0, 2.0, 0.0, 0.0],
        &[0.0; 4],
        None,
    );
    for _ in 0..30 {
        env.step(&[1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    }
    let v = env.agent_view(0);
    assert!(
        (v.x[0] - 39.0).abs() < 1e-3 && (v.x[2] - 21.0).abs() < 1e-3,
        "{:?}",
        v.x
    );
    // Agents 0 and 1 drove side by side 2 u apart: one edge; agent 3 stayed behind.
    assert_eq!(env.edges()[0], 1);
    // On the paper's torus the same moves wrap.
    let mut torus = BatchEnv::new(spec(RobotModel::NONE, agents), 1, 3).unwrap();
    torus.set_state(
        0,
        &[9.0, 9.0, -9.0, 0.0],
        &[0.0, 2.0, 0.0, 0.0],
        &[0.0; 4],
        None,
    );
    torus.step(&[1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    assert!(torus.agent_view(0).x[0] < 0.0);
}

#[test]
fn rate_scales_shrink_turns_and_moves_per_agent() {
    let model = RobotModel {
        turn_rate_scale: Some((0.5, 0.5)),
        speed_scale: Some((0.25, 0.25)),
        ..RobotModel::NONE
    };
    assert!(model.validate().is_ok());
    let mut env = BatchEnv::new(spec(model, 1), 1, 1).unwrap();
    env.reset();
    env.set_state(0, &[0.0], &[0.0], &[0.0], None);
    env.step(&[1.0, 1.0]);
    let v = env.agent_view(0);
    assert!((v.phi[0] - 0.5).abs() < 1e-5, "{}", v.phi[0]);
    assert!(((v.x[0].powi(2) + v.y[0].powi(2)).sqrt() - 0.25).abs() < 1e-5);
    let bad = RobotModel {
        turn_rate_scale: Some((0.5, 0.2)),
        ..RobotModel::NONE
    };
    assert!(bad.validate().is_err());
}

#[test]
fn a_mixed_batch_steps_its_share_of_environments_in_the_open_and_the_rest_on_the_torus() {
    let base = RobotModel {
        turn_rate_scale: Some((0.3, 1.0)),
        distance_noise: 0.1,
        ..RobotModel::kilobot(17.5)
    };
    let mixed = RobotModel {
        open_share: 0.5,
        ..base
    };
    let open = RobotModel {
        open_arena: true,
        ..base
    };
    let (agents, envs) = (4, 4);
    let run = |model: RobotModel| {
        let mut env = BatchEnv::new(spec(model, agents), envs, 5).unwrap();
        let mut states = vec![0.0; envs * env.state_dim()];
        let mut out = Vec::new();
        for t in 0..40 {
            let actions: Vec<f32> = (0..env.rows())
                .flat_map(|i| [1.0, ((i + t) % 5) as f32 * 0.1 - 0.2])
                .collect();
            env.step(&actions);
            env.write_states(&mut states);
            let poses: Vec<Vec<f32>> = (0..envs)
                .map(|e| {
                    let v = env.agent_view(e);
                    v.x.iter().chain(v.y).copied().collect()
                })
                .collect();
            out.push((poses, states.clone(), env.edges().to_vec()));
        }
        (env, out)
    };
    let (env, mix) = run(mixed);
    assert_eq!(
        (0..envs).map(|e| env.env_is_open(e)).collect::<Vec<_>>(),
        [false, true, false, true]
    );
    let (_, torus) = run(base);
    let (_, plane) = run(open);
    let n = env.state_dim();
    for ((m, t), o) in mix.iter().zip(&torus).zip(&plane) {
        for e in 0..envs {
            let same = if e % 2 == 1 { o } else { t };
            assert_eq!(m.0[e], same.0[e], "env {e}");
            assert_eq!(m.1[e * n..][..n], same.1[e * n..][..n], "env {e}");
            assert_eq!(m.2[e], same.2[e], "env {e}");
        }
    }
    // 40 full steps straight on: the open environments have left the 20 u square, the torus
    // ones never do; and the same seed gives the same batch.
    let last = &mix.last().unwrap().0;
    let far = |e: usize| last[e].iter().any(|c| c.abs() > 10.0);
    assert!(far(1) && far(3) && !far(0) && !far(2));
    assert_eq!(run(mixed).1, mix);
    let bad = RobotModel {
        open_share: 1.5,
        ..base
    };
    assert!(bad.validate().is_err());
}
