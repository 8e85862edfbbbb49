//! The Kilobot world against a recorded run: a fixture (tests/data/kilobot_recorded.json) holds
//! per-episode figures and a hash of every tick's poses, motor duties and outgoing messages for
//! a handful of worlds (box and torus, graph and localization, small and crowded swarms, loss,
//! noise and corruption on), recorded before the spatial index replaced the all-pairs loops. A
//! fresh run must match it exactly, bit for bit. The graph cases run the image they were
//! recorded with, the box-only graph-6-robot (tests/data/graph-6-robot-box-only.kpol, CRC-32
//! 0x20df7cb5), which policies/ no longer ships. They run under the turning rule they were
//! recorded with, the lateral-outside leg ([`LegPivot::LATERAL_OUTSIDE`]), which therefore
//! stays exactly what it was; the default Kilobot geometry is held to Kilombo's own
//! trajectories by `kilombo_trajectories.rs`.
//!
//! To re-record after a deliberate change of the world's behaviour:
//! `cargo test -p sim-harness --test kilobot_recorded -- --ignored record`.

use policy_format::TaskKind;
use sim_harness::kilobot::eval::{evaluate_observed, EpisodeObserver};
use sim_harness::kilobot::{Boundary, KilobotConfig, World};
use sim_harness::pivot::LegPivot;
use std::path::PathBuf;

const FIXTURE: &str = "tests/data/kilobot_recorded.json";

struct Case {
    name: &'static str,
    /// The image, relative to this crate.
    policy: &'static str,
    task: TaskKind,
    boundary: Boundary,
    agents: usize,
    side_mm: Option<f64>,
    episodes: usize,
    steps: u32,
    seed: u64,
    loss: f64,
}

fn cases() -> Vec<Case> {
    let graph = |name, boundary, agents, side_mm, episodes, steps, seed, loss| Case {
        name,
        policy: "tests/data/graph-6-robot-box-only.kpol",
        task: TaskKind::Graph,
        boundary,
        agents,
        side_mm,
        episodes,
        steps,
        seed,
        loss,
    };
    vec![
        graph("graph-box-6", Boundary::Walls, 6, None, 3, 40, 7, 0.05),
        graph(
            "graph-torus-40",
            Boundary::Torus,
            40,
            Some(783.0),
            2,
            30,
            11,
            0.2,
        ),
        graph(
            "graph-box-150",
            Boundary::Walls,
            150,
            Some(1516.0),
            1,
            20,
            5,
            0.05,
        ),
        graph(
            "graph-box-crowded-60",
            Boundary::Walls,
            60,
            Some(330.0),
            1,
            20,
            13,
            0.05,
        ),
        graph(
            "graph-torus-crowded-50",
            Boundary::Torus,
            50,
            Some(300.0),
            1,
            15,
            17,
            0.1,
        ),
        Case {
            name: "localization-box-10",
            policy: "../policies/localization.kpol",
            task: TaskKind::Localization,
            boundary: Boundary::Walls,
            agents: 10,
            side_mm: None,
            episodes: 2,
            steps: 30,
            seed: 3,
            loss: 0.05,
        },
    ]
}

/// FNV-1a over every tick's state.
#[derive(Default)]
struct TickHash {
    hash: u64,
    per_episode: Vec<u64>,
}

impl TickHash {
    fn eat(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.hash ^= b as u64;
            self.hash = self.hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

impl EpisodeObserver for TickHash {
    fn start(&mut self, _episode: usize, _seed: u64, _world: &mut World) {
        self.hash = 0xcbf2_9ce4_8422_2325;
    }
    fn tick(&mut self, world: &mut World) {
        for r in world.robots() {
            self.eat(&r.pose.pos.x.to_bits().to_le_bytes());
            self.eat(&r.pose.pos.y.to_bits().to_le_bytes());
            self.eat(&r.pose.heading.to_bits().to_le_bytes());
            self.eat(&[r.firmware.hal.left, r.firmware.hal.right]);
            self.eat(&r.firmware.hal.outgoing.0);
        }
        self.eat(&world.collisions().to_le_bytes());
        self.eat(&world.wall_contacts().to_le_bytes());
    }
    fn end(&mut self, _report: &sim_harness::kilobot::EpisodeReport) {
        self.per_episode.push(self.hash);
    }
}

fn run_case(case: &Case) -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(case.policy);
    let image = std::fs::read(&path).unwrap();
    let mut config = KilobotConfig::default();
    config.arena.boundary = case.boundary;
    config.arena.side_mm = case.side_mm;
    config.channel.loss_probability = case.loss;
    config.episode_steps = case.steps;
    config.motors.pivot = LegPivot::LATERAL_OUTSIDE;
    let mut hash = TickHash::default();
    let run = (case.agents, case.episodes, case.seed);
    let (_, episodes) = evaluate_observed(&image, &config, case.task, run, &mut hash).unwrap();
    let episodes: Vec<serde_json::Value> = episodes
        .iter()
        .zip(&hash.per_episode)
        .map(|(e, h)| {
            serde_json::json!({
                "return_bits": format!("{:016x}", e.ret.to_bits()),
                "return": e.ret,
                "ticks": e.ticks,
                "collisions": e.collisions,
                "wall_contacts": e.wall_contacts,
                "max_overlap_bits": format!("{:016x}", e.max_overlap_mm.to_bits()),
                "messages": e.messages,
                "state_at": e.state_at,
                "tick_hash": format!("{h:016x}"),
            })
        })
        .collect();
    serde_json::json!({ "case": case.name, "episodes": episodes })
}

fn fixture_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(FIXTURE)
}

fn render(runs: &[serde_json::Value]) -> String {
    serde_json::to_string_pretty(runs).unwrap() + "\n"
}

#[test]
fn fresh_runs_match_the_recorded_runs_bit_for_bit() {
    // Compared as text: every float is written with the digits that round-trip its bits.
    let recorded = std::fs::read_to_string(fixture_path()).expect("the recorded fixture");
    let fresh: Vec<serde_json::Value> = cases().iter().map(run_case).collect();
    if render(&fresh) != recorded {
        let want: Vec<serde_json::Value> = serde_json::from_str(&recorded).unwrap();
        for (got, want) in fresh.iter().zip(&want) {
            let (g, w) = (
                render(std::slice::from_ref(got)),
                render(std::slice::from_ref(want)),
            );
            assert_eq!(g, w, "case {} differs from its recording", got["case"]);
        }
        panic!("the fresh runs differ from the recording (case count or formatting)");
    }
}

#[test]
#[ignore = "re-records the fixture"]
fn record() {
    let all: Vec<serde_json::Value> = cases().iter().map(run_case).collect();
    std::fs::write(fixture_path(), render(&all)).unwrap();
}
