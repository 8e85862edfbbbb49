//! Criterion benchmarks of the paper world: one batched step (8 agents × 64 environments, both
//! tasks, single-threaded), the same with the actor-input and critic-state writes, and the
//! neighbour searches at a large swarm.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sim_harness::paper::{BatchEnv, NeighbourSearch, TaskKind, WorldSpec};
use sim_harness::rng::{stream, unit_f32};
use std::hint::black_box;

fn random_actions(rows: usize, seed: u64) -> Vec<f32> {
    let mut rng = stream(seed, 0);
    (0..rows)
        .flat_map(|_| {
            let r = unit_f32(&mut rng);
            let phi = (unit_f32(&mut rng) * 2.0 - 1.0) * core::f32::consts::PI;
            [r, phi]
        })
        .collect()
}

fn step_batch(c: &mut Criterion, name: &str, spec: WorldSpec, envs: usize, outputs: bool) {
    let mut env = BatchEnv::new(spec, envs, 1).expect("valid spec");
    let actions = random_actions(env.rows(), 2);
    let mut histories = vec![0.0f32; env.rows() * env.input_len()];
    let mut states = vec![0.0f32; envs * env.state_dim()];
    let mut group = c.benchmark_group("paper_step");
    group.throughput(Throughput::Elements(env.rows() as u64));
    group.bench_function(
        BenchmarkId::new(name, format!("{}x{}", spec.agents, envs)),
        |b| {
            b.iter(|| {
                if env.done() {
                    env.reset();
                }
                env.step(black_box(&actions));
                if outputs {
                    env.write_histories_f32(&mut histories);
                    env.write_states(&mut states);
                }
                black_box(env.rewards()[0])
            })
        },
    );
    group.finish();
}

fn benches(c: &mut Criterion) {
    for task in [TaskKind::Graph, TaskKind::Localization] {
        let name = format!("{task:?}").to_lowercase();
        step_batch(c, &name, WorldSpec::paper(task, 8), 64, false);
        step_batch(
            c,
            &format!("{name}+outputs"),
            WorldSpec::paper(task, 8),
            64,
            true,
        );
    }
    for (label, search) in [
        ("graph_all_pairs", NeighbourSearch::AllPairs),
        ("graph_cells", NeighbourSearch::CellList),
    ] {
        let spec = WorldSpec {
            search,
            ..WorldSpec::paper(TaskKind::Graph, 128)
        };
        step_batch(c, label, spec, 4, false);
    }
}

criterion_group! {
    name = env;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(env);
