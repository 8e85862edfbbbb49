//! One guided DDPG update at the firmware-size and the paper-size networks (graph task, 4
//! agents, batch 32, one thread): the same configurations as `bench-update`.

use criterion::{criterion_group, criterion_main, Criterion};
use host_trainer::bench_update::bench_config;
use host_trainer::ddpg::{Batch, DdpgConfig, GuidedDdpg};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::hint::black_box;

fn config(actor: &[usize], critic: &[usize]) -> DdpgConfig {
    bench_config(4, actor, critic, 32)
}

fn bench(c: &mut Criterion) {
    let cases = [
        (
            "update/firmware_actor64x32_critic256x128",
            config(&[64, 32], &[256, 128]),
        ),
        (
            "update/paper_actor1024x512x256x128_critic512x256x128",
            config(&[1024, 512, 256, 128], &[512, 256, 128]),
        ),
    ];
    for (name, cfg) in cases {
        let mut learner = GuidedDdpg::new(cfg.clone(), 0);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let batches: Vec<Batch> = (0..8).map(|_| Batch::random(&cfg, &mut rng)).collect();
        let mut i = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                i += 1;
                black_box(
                    learner
                        .update(&batches[i % batches.len()])
                        .expect("finite update"),
                )
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
