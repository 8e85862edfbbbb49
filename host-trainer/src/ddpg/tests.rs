//! The update's behaviour on toy problems whose answers are known.

use super::learner::join_rows;
use super::*;
use crate::nn::{Compute, Mlp, Workspace};
use crate::train::{Preset, Task, TrainConfig};
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn toy_config(agents: usize) -> DdpgConfig {
    DdpgConfig {
        agents,
        state_dim: 3,
        history_dim: 5,
        actor_hidden: vec![16],
        critic_hidden: vec![24, 12],
        gamma: 0.9,
        tau: 0.01,
        lr_actor: 1e-3,
        lr_critic: 1e-3,
        batch: 8,
        ..DdpgConfig::from_train(
            &TrainConfig::preset(Preset::Paper, Task::Graph, agents),
            3,
            5,
        )
    }
}

fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// `mean_b Q(s_b, μ(h_b))` for explicit networks, in f64 accumulation.
fn objective(config: &DdpgConfig, actor: &Mlp, critic: &Mlp, batch: &Batch) -> f64 {
    let (b, m) = (config.batch, config.agents);
    let compute = Compute::single();
    let mut aw = Workspace::new(actor, b * m);
    let actions = actor.forward(&compute, &batch.h, b * m, &mut aw).to_vec();
    let mut input = vec![0.0; b * critic.inputs()];
    join_rows(&mut input, &batch.s, &actions, config.state_dim, m * 2);
    let mut cw = Workspace::new(critic, b);
    let q = critic.forward(&compute, &input, b, &mut cw);
    q.iter().map(|&v| v as f64).sum::<f64>() / b as f64
}

#[test]
fn critic_loss_falls_on_a_fixed_batch() {
    let config = toy_config(3);
    let mut learner = GuidedDdpg::new(config.clone(), 1);
    let batch = Batch::random(&config, &mut rng(2));
    let first = learner.update(&batch).unwrap().critic_loss;
    let mut last = first;
    for _ in 0..300 {
        last = learner.update(&batch).unwrap().critic_loss;
    }
    assert!(last < 0.1 * first, "loss {first} -> {last}");
}

/// A frozen critic built by hand with its maximum inside the box: per agent and component,
/// `−elu(a − c) − elu(c − a)` is concave with its peak at `a = c`. The actor must climb to
/// `c` for every agent, whatever its history.
#[test]
fn actor_moves_to_the_critics_argmax() {
    let agents = 2;
    let config = DdpgConfig {
        critic_hidden: vec![4 * agents],
        lr_critic: 0.0,
        lr_actor: 3e-3,
        ..toy_config(agents)
    };
    let best = [0.7f32, -1.0];
    let mut learner = GuidedDdpg::new(config.clone(), 3);
    {
        let critic = learner.critic_mut();
        let inputs = critic.inputs();
        let (hidden, out) = (critic.layers()[0].clone(), critic.layers()[1].clone());
        let p = critic.params_mut();
        p[hidden.weights.start..out.bias.end].fill(0.0);
        for agent in 0..agents {
            for (j, centre) in best.iter().enumerate() {
                let column = config.state_dim + 2 * agent + j;
                for (k, sign) in [(0, 1.0), (1, -1.0)] {
                    let unit = 4 * agent + 2 * j + k;
                    p[hidden.weights.start + unit * inputs + column] = sign;
                    p[hidden.bias.start + unit] = -sign * centre;
                    p[out.weights.start + unit] = -1.0;
                }
            }
        }
    }
    learner.sync_targets();
    let mut r = rng(4);
    let probe = Batch::random(&config, &mut r);
    let rows = config.batch * agents;
    let error = |a: &[f32]| {
        a.chunks_exact(2)
            .map(|a| (a[0] - best[0]).abs().max((a[1] - best[1]).abs() / 3.0))
            .fold(0.0f32, f32::max)
    };
    let start = error(&learner.act(&probe.h, rows));
    for _ in 0..1500 {
        learner.update(&Batch::random(&config, &mut r)).unwrap();
    }
    let end = error(&learner.act(&probe.h, rows));
    assert!(
        end < 0.05 && end < 0.1 * start,
        "worst error {start} -> {end}"
    );
}

/// A frozen linear critic `Q = 5 a_r − 5 a_φ` rewards leaving the box forever; inverting
/// gradients stop the actor at the bounds `a_r = 1`, `a_φ = −π` instead.
#[test]
fn inverting_gradients_keep_actions_in_bounds() {
    let config = DdpgConfig {
        critic_hidden: vec![],
        lr_critic: 0.0,
        lr_actor: 3e-3,
        ..toy_config(2)
    };
    let mut learner = GuidedDdpg::new(config.clone(), 5);
    let s_dim = config.state_dim;
    {
        let critic = learner.critic_mut();
        let weights = critic.layers()[0].weights.clone();
        let w = &mut critic.params_mut()[weights];
        w.fill(0.0);
        for agent in 0..2 {
            w[s_dim + 2 * agent] = 5.0;
            w[s_dim + 2 * agent + 1] = -5.0;
        }
    }
    learner.sync_targets();
    let mut r = rng(6);
    let probe = Batch::random(&config, &mut r);
    let rows = config.batch * config.agents;
    for step in 0..2500 {
        learner.update(&Batch::random(&config, &mut r)).unwrap();
        if step >= 1500 {
            let actions = learner.act(&probe.h, rows);
            for a in actions.chunks_exact(2) {
                assert!((0.0..=1.05).contains(&a[0]), "a_r {} at step {step}", a[0]);
                let pi = std::f32::consts::PI;
                assert!(
                    (-pi - 0.15..=pi).contains(&a[1]),
                    "a_phi {} at step {step}",
                    a[1]
                );
            }
        }
    }
    // And the actor did go where the critic points.
    let actions = learner.act(&probe.h, rows);
    let mean_r: f32 = actions.iter().step_by(2).sum::<f32>() / rows as f32;
    let mean_phi: f32 = actions.iter().skip(1).step_by(2).sum::<f32>() / rows as f32;
    assert!(mean_r > 0.9 && mean_phi < -2.9, "{mean_r} {mean_phi}");
}

/// With bounds so wide that inverting gradients scale every component by ½, the actor's
/// gradient is −½ ∇θ mean_b Q(s, μ(h¹)…μ(hᴹ)): the sum over agents, averaged over the batch.
#[test]
fn actor_gradient_is_the_policy_gradient_summed_over_agents() {
    let config = DdpgConfig {
        bounds: ActionBounds {
            low: [-1e4; 2],
            high: [1e4; 2],
        },
        lr_critic: 0.0,
        actor_output_init: 0.3,
        critic_output_init: 0.3,
        ..toy_config(3)
    };
    let mut learner = GuidedDdpg::new(config.clone(), 7);
    let batch = Batch::random(&config, &mut rng(8));
    let actor = learner.actor().clone();
    learner.update(&batch).unwrap();
    let grads = learner.scratch.actor_grads.clone();
    let critic = learner.critic().clone();
    let mut r = rng(9);
    for _ in 0..4 {
        let direction: Vec<f32> = (0..grads.len())
            .map(|_| (r.next_u32() >> 8) as f32 / (1u32 << 24) as f32 - 0.5)
            .collect();
        let eps = 1e-2f32;
        let shifted = |sign: f32| {
            let mut a = actor.clone();
            for (p, d) in a.params_mut().iter_mut().zip(&direction) {
                *p += sign * eps * d;
            }
            objective(&config, &a, &critic, &batch)
        };
        let numeric = (shifted(1.0) - shifted(-1.0)) / (2.0 * eps as f64);
        let analytic: f64 = grads
            .iter()
            .zip(&direction)
            .map(|(&g, &d)| g as f64 * d as f64)
            .sum();
        assert!(
            (analytic + 0.5 * numeric).abs() < 0.02 * numeric.abs() + 1e-5,
            "analytic {analytic} vs -numeric/2 {}",
            -0.5 * numeric
        );
    }
}

#[test]
fn updates_are_deterministic_for_a_seed() {
    let config = toy_config(4);
    let batches: Vec<Batch> = {
        let mut r = rng(10);
        (0..5).map(|_| Batch::random(&config, &mut r)).collect()
    };
    let run = |seed: u64| {
        let mut learner = GuidedDdpg::new(config.clone(), seed);
        let stats: Vec<UpdateStats> = batches.iter().map(|b| learner.update(b).unwrap()).collect();
        (learner, stats)
    };
    let (a, sa) = run(11);
    let (b, sb) = run(11);
    let (c, _) = run(12);
    assert_eq!(sa, sb);
    for (x, y) in [
        (a.actor(), b.actor()),
        (a.critic(), b.critic()),
        (a.actor_target(), b.actor_target()),
        (a.critic_target(), b.critic_target()),
    ] {
        assert_eq!(x.params(), y.params());
    }
    assert_ne!(a.actor().params(), c.actor().params());
    assert_eq!(a.updates(), 5);
}

#[test]
fn non_finite_batches_are_refused_without_touching_weights() {
    let config = toy_config(2);
    let mut learner = GuidedDdpg::new(config.clone(), 13);
    let before = learner.clone();
    let mut batch = Batch::random(&config, &mut rng(14));
    batch.r[3] = f32::NAN;
    assert_eq!(
        learner.update(&batch),
        Err(UpdateError::NonFinite("critic loss"))
    );
    assert_eq!(learner.critic().params(), before.critic().params());
    batch.r[3] = 0.0;
    batch.h[0] = f32::INFINITY;
    assert!(matches!(
        learner.update(&batch),
        Err(UpdateError::NonFinite(_))
    ));
    // The critic step ran (its inputs were finite) and moved its target; the actor and its
    // target did not move.
    assert_eq!(learner.actor().params(), before.actor().params());
    assert_eq!(
        learner.actor_target().params(),
        before.actor_target().params()
    );
    assert_ne!(
        learner.critic_target().params(),
        before.critic_target().params()
    );
    batch.h.pop();
    assert!(matches!(
        learner.update(&batch),
        Err(UpdateError::BatchShape(_))
    ));
}

#[test]
fn targets_trail_the_online_networks_by_tau() {
    let config = toy_config(2);
    let mut learner = GuidedDdpg::new(config.clone(), 15);
    let target_before = learner.actor_target().params().to_vec();
    learner
        .update(&Batch::random(&config, &mut rng(16)))
        .unwrap();
    for ((t, t0), a) in learner
        .actor_target()
        .params()
        .iter()
        .zip(&target_before)
        .zip(learner.actor().params())
    {
        assert!((t - (config.tau * a + (1.0 - config.tau) * t0)).abs() < 1e-6);
    }
    let float = learner.actor_float_mlp();
    assert_eq!(float.layers.len(), 2);
    assert_eq!(float.layers[0].weights, learner.actor().weights(0));
}

#[test]
fn threaded_products_stay_deterministic() {
    // Wide enough that the products pass the threshold for splitting over threads.
    let config = DdpgConfig {
        history_dim: 230,
        actor_hidden: vec![512],
        ..toy_config(4)
    };
    let batches: Vec<Batch> = {
        let mut r = rng(17);
        (0..3).map(|_| Batch::random(&config, &mut r)).collect()
    };
    let run = || {
        let mut learner = GuidedDdpg::new(config.clone(), 18);
        learner.set_compute(Compute::with_threads(2));
        for b in &batches {
            learner.update(b).unwrap();
        }
        learner.actor().params().to_vec()
    };
    assert_eq!(run(), run());
}

#[test]
fn target_smoothing_noise_is_applied_to_the_target_actions_and_clamped() {
    let config = toy_config(2);
    let batch = Batch::random(&config, &mut rng(3));
    let target = |noise: f32| {
        let mut learner = GuidedDdpg::new(config.clone(), 7);
        let mut b = batch.clone();
        b.target_noise.fill(noise);
        learner.update(&b).unwrap().mean_target
    };
    // Pushed far past the upper bounds, both land on them: the same target.
    assert_eq!(target(1e6), target(2e6));
    // And that differs from no noise (the noise reaches the critic target).
    assert_ne!(target(0.0), target(1e6));
    // A critic-only update leaves the actor alone.
    let mut learner = GuidedDdpg::new(config.clone(), 7);
    let before = learner.actor().params().to_vec();
    learner.update_critic(&batch).unwrap();
    assert_eq!(learner.actor().params(), &before[..]);
    learner.update(&batch).unwrap();
    assert_ne!(learner.actor().params(), &before[..]);
}

/// Twin critics (TD3's clipped double-Q): the bootstrap uses the smaller of the two target
/// critics' values, both critics learn from the same targets, and the paper's path (one
/// critic) starts from the same networks.
#[test]
fn twin_critics_bootstrap_from_the_smaller_target_value() {
    let config = DdpgConfig {
        twin_critics: true,
        ..toy_config(2)
    };
    let batch = Batch::random(&config, &mut rng(4));
    let learner = GuidedDdpg::new(config.clone(), 9);
    let single = GuidedDdpg::new(toy_config(2), 9);
    assert_eq!(learner.actor().params(), single.actor().params());
    assert_eq!(learner.critic().params(), single.critic().params());
    assert!(single.twin().is_none());
    let (critic2, target2, _) = learner.twin().unwrap();
    assert_eq!(critic2.params(), target2.params());
    assert_ne!(critic2.params(), learner.critic().params());

    // The expected targets, by hand: y = r + γ (1 − done) min(Q1'(s2, μ'(h2)), Q2'(...)).
    let (b, m) = (config.batch, config.agents);
    let compute = Compute::single();
    let mut aw = crate::nn::Workspace::new(learner.actor_target(), b * m);
    let next = learner
        .actor_target()
        .forward(&compute, &batch.h2, b * m, &mut aw)
        .to_vec();
    let (s, a) = (config.state_dim, m * ACTION_DIM);
    let mut input = Vec::with_capacity(b * (s + a));
    for i in 0..b {
        input.extend_from_slice(&batch.s2[i * s..(i + 1) * s]);
        input.extend_from_slice(&next[i * a..(i + 1) * a]);
    }
    let q_of = |net: &Mlp| {
        let mut w = crate::nn::Workspace::new(net, b);
        net.forward(&compute, &input, b, &mut w).to_vec()
    };
    let (q1, q2) = (q_of(learner.critic_target()), q_of(target2));
    let mean_y = |q: &dyn Fn(usize) -> f32| {
        (0..b)
            .map(|i| batch.r[i] + config.gamma * (1.0 - batch.done[i]) * q(i))
            .sum::<f32>()
            / b as f32
    };
    let want_twin = mean_y(&|i| q1[i].min(q2[i]));
    let want_single = mean_y(&|i| q1[i]);
    assert!(q1.iter().zip(&q2).any(|(x, y)| x != y));

    let (mut twin, mut one) = (learner.clone(), single.clone());
    let got_twin = twin.update(&batch).unwrap().mean_target;
    let got_single = one.update(&batch).unwrap().mean_target;
    assert!(
        (got_twin - want_twin).abs() < 1e-5,
        "{got_twin} vs {want_twin}"
    );
    assert!(
        (got_single - want_single).abs() < 1e-5,
        "{got_single} vs {want_single}"
    );
    assert!(got_twin <= got_single + 1e-6);
    // Both critics stepped.
    let (c2_after, _, _) = twin.twin().unwrap();
    assert_ne!(c2_after.params(), critic2.params());
    assert_ne!(twin.critic().params(), learner.critic().params());
}
