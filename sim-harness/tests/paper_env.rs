//! The paper world through its public API: rewards against brute force, localization latching
//! and `b`, histories against the firmware's own History + build_frame, cell list against all
//! pairs, determinism and thread-count independence, and the critic state layout.

use firmware::frame::{build_frame, TargetSense};
use firmware::histogram::{units_to_q8, HistogramSpec};
use firmware::history::History;
use firmware::ActionQ;
use sim_harness::paper::{state_dim, BatchEnv, NeighbourSearch, TaskKind, WorldSpec, HISTORY_CAP};
use sim_harness::rng::{stream, unit_f32};

/// Random actions, a quarter of them outside the bounds (they must be clipped).
fn actions(rows: usize, seed: u64) -> Vec<f32> {
    let mut rng = stream(seed, 99);
    (0..rows)
        .flat_map(|_| {
            let wide = unit_f32(&mut rng) < 0.25;
            let s = if wide { 3.0 } else { 1.0 };
            [
                (unit_f32(&mut rng) * 2.0 - 0.5) * s,
                (unit_f32(&mut rng) * 2.0 - 1.0) * core::f32::consts::PI * s,
            ]
        })
        .collect()
}

fn clip(a: &[f32]) -> (f32, f32) {
    (
        a[0].clamp(0.0, 1.0),
        a[1].clamp(-core::f32::consts::PI, core::f32::consts::PI),
    )
}

/// Torus distance in f64 from the f32 state.
fn dist(side: f64, ax: f32, ay: f32, bx: f32, by: f32) -> f64 {
    let f = |d: f64| {
        let d = d.rem_euclid(side);
        d.min(side - d)
    };
    let (dx, dy) = (f(ax as f64 - bx as f64), f(ay as f64 - by as f64));
    (dx * dx + dy * dy).sqrt()
}

#[test]
fn agents_across_the_seam_are_neighbours() {
    let mut env = BatchEnv::new(WorldSpec::paper(TaskKind::Graph, 2), 1, 0).unwrap();
    env.set_state(0, &[-9.9, 9.9], &[0.0, 0.0], &[0.0, 0.0], None);
    let spec = *env.spec();
    let mut expect = vec![0i8; spec.obs.frame_len()];
    let d = env.agent_view(0).x[0] - env.agent_view(0).x[1] + 20.0;
    assert!((d - 0.2).abs() < 1e-5);
    build_frame(
        &spec.obs,
        &HistogramSpec::new(&spec.obs),
        [units_to_q8(d)],
        None,
        ActionQ::default(),
        &mut expect,
    );
    assert_eq!(env.newest_frame(0, 0), &expect[..]);
    assert_eq!(env.newest_frame(0, 1), &expect[..]);
    assert!(
        expect.iter().any(|&q| q != 0),
        "the neighbour shows in the histogram"
    );
}

#[test]
fn graph_reward_matches_a_brute_force_count() {
    let agents = 12;
    let mut env = BatchEnv::new(WorldSpec::paper(TaskKind::Graph, agents), 16, 3).unwrap();
    let mut total_edges = 0;
    for step in 0..40 {
        let a = actions(env.rows(), step);
        env.step(&a);
        for e in 0..env.envs() {
            let v = env.agent_view(e);
            let mut edges = 0u32;
            for i in 0..agents {
                for m in i + 1..agents {
                    let d = dist(20.0, v.x[i], v.y[i], v.x[m], v.y[m]);
                    edges += (1.5..=3.0).contains(&d) as u32;
                }
            }
            let effort: f64 = a[e * agents * 2..(e + 1) * agents * 2]
                .chunks(2)
                .map(|x| {
                    let (r, p) = clip(x);
                    ((r * r + p * p) as f64).sqrt()
                })
                .sum();
            assert_eq!(env.edges()[e], edges);
            let want = edges as f64 - 0.05 * effort;
            assert!(
                (env.rewards()[e] as f64 - want).abs() < 1e-3,
                "{} vs {want}",
                env.rewards()[e]
            );
            total_edges += edges;
        }
    }
    assert!(total_edges > 50, "the random states have edges to count");
}

#[test]
fn localization_latches_and_reports_neighbours_that_see_the_target() {
    let spec = WorldSpec::paper(TaskKind::Localization, 3);
    let mut env = BatchEnv::new(spec, 1, 0).unwrap();
    // Agent 0 sees the target at distance 3; agent 1 is 3 from agent 0 but 6 from the
    // target; agent 2 is far away. All face +x.
    env.set_state(
        0,
        &[3.0, 6.0, -12.0],
        &[0.0, 0.0, -12.0],
        &[0.0; 3],
        Some([0.0, 0.0]),
    );
    let absent = spec.obs.target_absent_q();
    assert_eq!(env.localized()[0], 1);
    assert_eq!(&env.newest_frame(0, 0)[..3], &[127, 95, 0]); // 127 * 3 / 4 = 95.25
    assert_eq!(&env.newest_frame(0, 1)[..3], &[0, absent, 127]);
    assert_eq!(&env.newest_frame(0, 2)[..3], &[0, absent, 0]);
    // Agent 0 drives away 1 unit per step: at 4 it still sees the target, at 5 it does not
    // but stays localized; agent 1 then has no neighbour that sees it.
    let go = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    env.step(&go);
    assert_eq!(&env.newest_frame(0, 0)[..3], &[127, 127, 0]);
    assert_eq!(env.newest_frame(0, 1)[2], 127);
    assert!((env.rewards()[0] - (1.0 - 0.05)).abs() < 1e-6);
    env.step(&go);
    assert_eq!(&env.newest_frame(0, 0)[..3], &[127, absent, 0]);
    assert_eq!(
        env.newest_frame(0, 1)[2],
        0,
        "b is 'currently sees', not the latch"
    );
    assert_eq!(env.localized()[0], 1);
    assert!(env.agent_view(0).localized[0]);
    // Agent 1 reaches the target's range: both localized.
    env.set_state(
        0,
        &[3.0, 3.5, -12.0],
        &[0.0, 0.0, -12.0],
        &[0.0; 3],
        Some([0.0, 0.0]),
    );
    assert_eq!(env.localized()[0], 2);
    assert_eq!(&env.newest_frame(0, 1)[..3], &[127, 111, 127]);
}

/// Replays the batch's actions through the firmware's History + build_frame with brute-force
/// neighbour distances, and checks every agent's history, int8 and f32.
fn histories_are_firmware_histories(task: TaskKind, search: NeighbourSearch) {
    let agents = 9;
    let spec = WorldSpec {
        search,
        ..WorldSpec::paper(task, agents)
    };
    let envs = 3;
    let mut env = BatchEnv::new(spec, envs, 11).unwrap();
    let hist = HistogramSpec::new(&spec.obs);
    let n = spec.obs.input_len();
    let mut mine: Vec<History<HISTORY_CAP>> = (0..envs * agents)
        .map(|_| History::new(spec.obs.frame_len(), spec.obs.history as usize).unwrap())
        .collect();
    let mut latched = vec![false; envs * agents];
    let mut prev = vec![ActionQ::default(); envs * agents];
    let mut got_i8 = vec![0i8; env.rows() * n];
    let mut got_f32 = vec![0f32; env.rows() * n];
    let mut want = vec![0i8; n];
    let mut frame = vec![0i8; spec.obs.frame_len()];
    let side = spec.side as f64;
    for step in 0..25u64 {
        if step > 0 {
            let a = actions(env.rows(), step);
            env.step(&a);
            for (p, x) in prev.iter_mut().zip(a.chunks(2)) {
                let (r, phi) = clip(x);
                *p = ActionQ::from_real(r, phi, &spec.action);
            }
        }
        env.write_histories_i8(&mut got_i8);
        env.write_histories_f32(&mut got_f32);
        for e in 0..envs {
            let v = env.agent_view(e);
            let q =
                |i: usize, j: usize| units_to_q8(dist(side, v.x[i], v.y[i], v.x[j], v.y[j]) as f32);
            let tq = |i: usize| {
                let [tx, ty] = v.target.unwrap();
                units_to_q8(dist(side, v.x[i], v.y[i], tx, ty) as f32)
            };
            for i in 0..agents {
                let row = e * agents + i;
                let sense = (task == TaskKind::Localization).then(|| {
                    let sees = tq(i) <= 1024;
                    latched[row] |= sees;
                    TargetSense {
                        localized: latched[row],
                        target_q8: sees.then(|| tq(i)),
                        neighbour_sees: (0..agents)
                            .any(|j| j != i && q(i, j) <= 1024 && tq(j) <= 1024),
                    }
                });
                let others = (0..agents).filter(|&j| j != i).map(|j| q(i, j));
                build_frame(
                    &spec.obs,
                    &hist,
                    others,
                    sense.as_ref(),
                    prev[row],
                    &mut frame,
                );
                mine[row].push(&frame);
                mine[row].copy_to(&mut want);
                assert_eq!(
                    &got_i8[row * n..(row + 1) * n],
                    &want[..],
                    "step {step} env {e} agent {i}"
                );
                assert_eq!(env.newest_frame(e, i), &frame[..]);
                for (k, (&g, &w)) in got_f32[row * n..].iter().zip(&want).enumerate() {
                    assert_eq!(g, w as f32 * spec.obs.feature_scale(k, &spec.action));
                }
            }
        }
    }
    // The first frames were zero-padded history: after 25 steps all 10 slots are filled.
    assert!(got_i8[..n].iter().any(|&q| q != 0));
}

#[test]
fn graph_histories_are_firmware_histories() {
    histories_are_firmware_histories(TaskKind::Graph, NeighbourSearch::AllPairs);
    histories_are_firmware_histories(TaskKind::Graph, NeighbourSearch::CellList);
}

#[test]
fn localization_histories_are_firmware_histories() {
    histories_are_firmware_histories(TaskKind::Localization, NeighbourSearch::AllPairs);
    histories_are_firmware_histories(TaskKind::Localization, NeighbourSearch::CellList);
}

#[test]
fn history_starts_with_frame_zero_and_zero_slots() {
    let env = BatchEnv::new(WorldSpec::paper(TaskKind::Graph, 4), 2, 5).unwrap();
    let n = env.input_len();
    let f = env.frame_len();
    let mut h = vec![0i8; env.rows() * n];
    env.write_histories_i8(&mut h);
    for row in h.chunks(n) {
        assert!(
            row[..n - f].iter().all(|&q| q == 0),
            "unfilled slots are zero"
        );
        assert_eq!(&row[n - 2..], &[0, 0], "no previous action at reset");
    }
}

/// Everything observable after each step, for comparing runs.
fn trace(spec: WorldSpec, envs: usize, seed: u64, threads: usize, steps: u64) -> Vec<Vec<u8>> {
    let mut env = BatchEnv::new(spec, envs, seed).unwrap();
    env.set_threads(threads).unwrap();
    let mut out = Vec::new();
    let mut h = vec![0i8; env.rows() * env.input_len()];
    let mut s = vec![0f32; envs * env.state_dim()];
    for step in 0..steps {
        if step == steps / 2 {
            env.reset();
        }
        env.step(&actions(env.rows(), step + 1000 * seed));
        env.write_histories_i8(&mut h);
        env.write_states(&mut s);
        let mut rec: Vec<u8> = h.iter().map(|&q| q as u8).collect();
        rec.extend(env.rewards().iter().flat_map(|r| r.to_le_bytes()));
        rec.extend(env.edges().iter().flat_map(|r| r.to_le_bytes()));
        rec.extend(env.localized().iter().flat_map(|r| r.to_le_bytes()));
        rec.extend(s.iter().flat_map(|r| r.to_le_bytes()));
        out.push(rec);
    }
    out
}

#[test]
fn cell_list_equals_all_pairs() {
    for task in [TaskKind::Graph, TaskKind::Localization] {
        for agents in [40, 150] {
            let spec = |search| WorldSpec {
                search,
                ..WorldSpec::paper(task, agents)
            };
            let cells = BatchEnv::new(spec(NeighbourSearch::CellList), 1, 0).unwrap();
            assert!(cells.uses_cell_list());
            let a = trace(spec(NeighbourSearch::AllPairs), 3, 21, 1, 16);
            let b = trace(spec(NeighbourSearch::CellList), 3, 21, 1, 16);
            assert!(
                a == b,
                "{task:?} M={agents}: cell list differs from all pairs"
            );
        }
    }
}

#[test]
fn runs_are_deterministic_and_independent_of_threads() {
    let spec = WorldSpec::paper(TaskKind::Localization, 6);
    let one = trace(spec, 7, 5, 1, 12);
    assert!(one == trace(spec, 7, 5, 1, 12), "same seed, same run");
    assert!(one == trace(spec, 7, 5, 2, 12), "2 threads");
    assert!(one == trace(spec, 7, 5, 3, 12), "3 threads");
    assert!(one != trace(spec, 7, 6, 1, 12), "another seed, another run");
    let cells = WorldSpec {
        search: NeighbourSearch::CellList,
        ..WorldSpec::paper(TaskKind::Localization, 64)
    };
    assert!(
        trace(cells, 3, 2, 1, 6) == trace(cells, 3, 2, 2, 6),
        "cell list, 2 threads"
    );
}

#[test]
fn auto_search_switches_with_swarm_size() {
    let uses = |task, m| {
        BatchEnv::new(WorldSpec::paper(task, m), 1, 0)
            .unwrap()
            .uses_cell_list()
    };
    assert!(!uses(TaskKind::Graph, 8) && !uses(TaskKind::Localization, 8));
    assert!(!uses(TaskKind::Graph, 128) && !uses(TaskKind::Localization, 128));
    assert!(uses(TaskKind::Graph, 256) && uses(TaskKind::Localization, 300));
}

#[test]
fn environments_draw_from_their_own_streams() {
    let spec = WorldSpec::paper(TaskKind::Graph, 5);
    let big = BatchEnv::new(spec, 6, 9).unwrap();
    let tail = BatchEnv::with_first_stream(spec, 2, 9, 4).unwrap();
    assert_eq!(big.agent_view(4).x, tail.agent_view(0).x);
    assert_eq!(big.agent_view(5).phi, tail.agent_view(1).phi);
    assert_ne!(big.agent_view(0).x, big.agent_view(1).x);
}

#[test]
fn global_state_layout() {
    let spec = WorldSpec::paper(TaskKind::Localization, 3);
    let mut env = BatchEnv::new(spec, 2, 0).unwrap();
    assert_eq!(env.state_dim(), state_dim(TaskKind::Localization, 3));
    env.set_state(
        1,
        &[-15.0, 7.5, 0.0],
        &[0.0, -7.5, 3.0],
        &[0.0, 1.0, -2.0],
        Some([2.0, 0.0]),
    );
    let mut s = vec![0f32; 2 * env.state_dim()];
    env.write_states(&mut s);
    let s = &s[env.state_dim()..];
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
    // Agent 0 at x = -15: cos(-π) = -1; y = 0; heading 0; not localized.
    assert!(
        close(&s[0..7], &[-1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0]),
        "{:?}",
        &s[0..7]
    );
    // Agent 1 at (7.5, -7.5) on a 30 torus: quarter turns; heading 1.
    assert!(close(
        &s[7..14],
        &[0.0, 1.0, 0.0, -1.0, 1f32.cos(), 1f32.sin(), 0.0]
    ));
    // Agent 2 is within 4 of the target at (2, 0).
    assert_eq!(s[20], 1.0);
    let tc = (core::f32::consts::TAU * 2.0 / 30.0).sin_cos();
    assert!(close(&s[21..25], &[tc.1, tc.0, 1.0, 0.0]));
    let g = BatchEnv::new(WorldSpec::paper(TaskKind::Graph, 4), 1, 0).unwrap();
    assert_eq!(g.state_dim(), 24);
}

#[test]
fn episodes_end_after_t_steps_and_bad_actions_are_clipped() {
    let mut spec = WorldSpec::paper(TaskKind::Graph, 3);
    spec.horizon = 5;
    let mut a = BatchEnv::new(spec, 1, 4).unwrap();
    let mut b = BatchEnv::new(spec, 1, 4).unwrap();
    let wild = [7.0, 9.0, -1.0, -9.0, f32::NAN, f32::INFINITY];
    let tame = [
        1.0,
        core::f32::consts::PI,
        0.0,
        -core::f32::consts::PI,
        0.0,
        core::f32::consts::PI,
    ];
    for t in 1..=5 {
        assert!(!a.done());
        a.step(&wild);
        b.step(&tame);
        assert_eq!(a.t(), t);
        assert_eq!(a.agent_view(0).x, b.agent_view(0).x);
        assert_eq!(a.rewards(), b.rewards());
        assert_eq!(a.newest_frame(0, 0), b.newest_frame(0, 0));
    }
    assert!(a.done());
    assert_eq!(&a.newest_frame(0, 0)[a.frame_len() - 2..], &[127, 127]);
    a.reset();
    assert!(!a.done() && a.t() == 0);
}
