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
