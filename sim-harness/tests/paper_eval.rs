//! The evaluation loop and the one-environment convenience: episode shapes, returns equal to
//! the summed step rewards, episode k on stream k however episodes are batched, and the int8
//! path seeing the same histories as the float path.

use sim_harness::paper::{
    run_episodes, run_episodes_i8, BatchEnv, PaperEnv, TaskKind, WorldSpec, EVAL_BATCH_ENVS,
};

/// A fixed scripted policy: drive forward, turn by an amount read from the newest histogram.
fn scripted(inputs: &[f32], rows: usize, out: &mut [f32], input_len: usize) {
    for r in 0..rows {
        let h = &inputs[r * input_len..(r + 1) * input_len];
        let s: f32 = h[input_len - 23..input_len - 2].iter().sum();
        out[2 * r] = 0.5;
        out[2 * r + 1] = if s > 0.0 { 0.3 } else { -0.2 };
    }
}

#[test]
fn run_episodes_shapes_returns_and_streams() {
    let spec = WorldSpec::paper(TaskKind::Graph, 4);
    let n = spec.input_len();
    let episodes = EVAL_BATCH_ENVS + 3;
    let report = run_episodes(TaskKind::Graph, 4, episodes, 8, &mut |h, rows, a| {
        scripted(h, rows, a, n)
    })
    .unwrap();
    assert_eq!(report.returns.len(), episodes);
    assert!(report.edges.iter().all(|e| e.len() == spec.horizon + 1));
    assert!(report
        .localized_fraction
        .iter()
        .flatten()
        .all(|&f| f == 0.0));
    assert_eq!(report.mean_edges().len(), spec.horizon + 1);

    // Episode 65 (second batch) replayed on its own: stream 65, the same return and curve.
    let k = EVAL_BATCH_ENVS + 1;
    let mut env = BatchEnv::with_first_stream(spec, 1, 8, k as u64).unwrap();
    let mut h = vec![0f32; env.rows() * n];
    let mut a = vec![0f32; env.rows() * 2];
    let mut ret = 0f64;
    let mut edges = vec![env.edges()[0]];
    while !env.done() {
        env.write_histories_f32(&mut h);
        scripted(&h, env.rows(), &mut a, n);
        env.step(&a);
        ret += env.rewards()[0] as f64;
        edges.push(env.edges()[0]);
    }
    assert_eq!(report.returns[k], ret);
    assert_eq!(report.edges[k], edges);
}

#[test]
fn int8_and_float_paths_see_the_same_histories() {
    let spec = WorldSpec::paper(TaskKind::Localization, 3);
    let n = spec.input_len();
    let scales: Vec<f32> = (0..n)
        .map(|j| spec.obs.feature_scale(j, &spec.action))
        .collect();
    let f = run_episodes(TaskKind::Localization, 3, 2, 1, &mut |h, rows, a| {
        scripted(h, rows, a, n)
    })
    .unwrap();
    let q = run_episodes_i8(spec, 2, 1, &mut |h, rows, a| {
        let real: Vec<f32> = h
            .iter()
            .zip(scales.iter().cycle())
            .map(|(&q, &s)| q as f32 * s)
            .collect();
        scripted(&real, rows, a, n)
    })
    .unwrap();
    assert_eq!(f, q);
    assert!(f.localized_fraction.iter().all(|e| e.len() == 501));
}

#[test]
fn paper_env_steps_one_environment() {
    let mut env = PaperEnv::paper(TaskKind::Graph, 3, 0).unwrap();
    let mut state = vec![0f32; env.batch().state_dim()];
    let mut steps = 0;
    loop {
        let info = env.step(&[0.2, 0.1, 0.0, 0.0, 1.0, -1.0]);
        steps += 1;
        if info.done {
            break;
        }
    }
    assert_eq!(steps, 500);
    env.write_state(&mut state);
    assert!(state.iter().all(|v| v.abs() <= 1.0));
    assert_eq!(env.history(0).frames(), 10);
    env.reset();
    assert_eq!(env.batch().t(), 0);
}

#[test]
fn sensing_groups_are_the_components_within_the_comm_radius() {
    let spec = WorldSpec::paper(TaskKind::Graph, 4);
    let mut env = BatchEnv::new(spec, 1, 0).unwrap();
    let mut groups = |x: [f32; 4], y: [f32; 4]| {
        env.set_state(0, &x, &y, &[0.0; 4], None);
        env.sensing_groups(0)
    };
    // A chain 0 - 1 - 2 (3.5 u apart, within d = 4; 0 and 2 are 7 u apart), agent 3 far off.
    assert_eq!(groups([0.0, 3.5, 7.0, -7.0], [0.0, 0.0, 0.0, 7.0]), 2);
    // 6 u from agent 0, 7 u from agent 2 the short way round the seam: still apart.
    assert_eq!(groups([0.0, 3.5, 7.0, -6.0], [0.0; 4]), 2);
    // Across the seam: -9.5 is 3.5 u from 7.0 on the torus of side 20 (16.5 u the long way).
    assert_eq!(groups([0.0, 3.5, 7.0, -9.5], [0.0; 4]), 1);
    // Everyone apart.
    assert_eq!(groups([-8.0, -2.0, 4.0, 0.0], [0.0, 0.0, 0.0, 8.0]), 4);
}

#[test]
fn a_start_square_starts_the_swarm_inside_it_and_the_report_counts_its_groups() {
    let spec = WorldSpec {
        start_square: Some(2.0),
        ..WorldSpec::paper(TaskKind::Graph, 8)
    };
    let env = BatchEnv::new(spec, 16, 3).unwrap();
    for e in 0..16 {
        let v = env.agent_view(e);
        assert!(v.x.iter().chain(v.y).all(|c| c.abs() <= 1.0), "{v:?}");
        // Within a 2 u square every pair is within d = 4: one group.
        assert_eq!(env.sensing_groups(e), 1);
    }
    let report = sim_harness::paper::run_episodes_spec(spec, 3, 3, &mut |_, rows, a| {
        a[..rows * 2].fill(0.0)
    })
    .unwrap();
    assert_eq!(report.groups.len(), 3);
    assert!(report.groups.iter().all(|g| g.len() == spec.horizon + 1));
    assert!(report.groups.iter().flatten().all(|&g| g == 1));
    // The paper's start spreads 8 agents over the whole torus: most episodes start split.
    let paper = WorldSpec::paper(TaskKind::Graph, 8);
    let report = sim_harness::paper::run_episodes_spec(paper, 32, 3, &mut |_, rows, a| {
        a[..rows * 2].fill(0.0)
    })
    .unwrap();
    let split = report.groups.iter().filter(|g| g[0] > 1).count();
    assert!(split > 16, "{split} of 32 start split");
    // A square larger than the torus is refused.
    let too_big = WorldSpec {
        start_square: Some(21.0),
        ..paper
    };
    assert!(BatchEnv::new(too_big, 1, 0).is_err());
}
