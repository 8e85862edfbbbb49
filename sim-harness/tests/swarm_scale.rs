//! The Kilobot world at swarm scale: the neighbour index gives what all pairs give, thread
//! counts do not change a bit, large-swarm layouts are sound, and 1,024 robots run without a
//! fault.

use policy_format::TaskKind;
use sim_harness::kilobot::arena::{Arena, Body};
use sim_harness::kilobot::layout::{inside, random_layout};
use sim_harness::kilobot::layout_csv::parse_layout_csv;
use sim_harness::kilobot::motion::Pose;
use sim_harness::kilobot::neighbors::Neighbors;
use sim_harness::kilobot::{
    hex_layout, side_for_density, Boundary, Channel, ChannelConfig, CollisionConfig, KilobotConfig,
    Node, Point, SharedImage, World, BODY_DIAMETER_MM, PAPER_DENSITY,
};
use sim_harness::rng::{stream, unit_f32};
use sim_harness::testkit::Scenario;
use std::path::{Path, PathBuf};
use std::process::Command;

fn policy(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../policies")
        .join(name);
    std::fs::read(path).unwrap()
}

fn arena(boundary: Boundary, side_mm: f64) -> Arena {
    Arena { boundary, side_mm }
}

fn random_points(n: usize, side: f64, seed: u64) -> Vec<Point> {
    let mut rng = stream(seed, 9);
    (0..n)
        .map(|_| {
            Point::new(
                side * unit_f32(&mut rng) as f64,
                side * unit_f32(&mut rng) as f64,
            )
        })
        .collect()
}

/// The collision sweep as it was before the index: all pairs, every sweep.
fn resolve_all_pairs(arena: &Arena, bodies: &mut [Body], diameter: f64, cfg: &CollisionConfig) {
    let mut sweeps = 0;
    while sweeps < cfg.iterations {
        sweeps += 1;
        let mut worst: f64 = 0.0;
        for i in 0..bodies.len() {
            for j in i + 1..bodies.len() {
                let (a, b) = (bodies[i], bodies[j]);
                if a.fixed && b.fixed {
                    continue;
                }
                let d = arena.delta(a.pos, b.pos);
                let dist = d.norm();
                let overlap = diameter - dist;
                if overlap <= 0.0 {
                    continue;
                }
                worst = worst.max(overlap);
                let dir = if dist > 1e-9 {
                    d / dist
                } else {
                    let angle = (i as f64 + 2.0 * j as f64) * 2.399_963_229_728_653;
                    Point::new(angle.cos(), angle.sin())
                };
                let (sa, sb) = match (a.fixed, b.fixed) {
                    (true, _) => (0.0, 1.0),
                    (_, true) => (1.0, 0.0),
                    _ => (0.5, 0.5),
                };
                bodies[i].pos -= dir * (overlap * sa);
                bodies[j].pos += dir * (overlap * sb);
            }
        }
        let mut clamped = false;
        for b in bodies.iter_mut().filter(|b| !b.fixed) {
            clamped |= arena.confine(&mut b.pos, diameter / 2.0);
        }
        if worst <= cfg.tolerance_mm && !clamped {
            break;
        }
    }
}

#[test]
fn indexed_collisions_match_the_all_pairs_sweep_bit_for_bit() {
    let cfg = CollisionConfig::default();
    for (k, boundary) in [Boundary::Walls, Boundary::Torus].into_iter().enumerate() {
        for (n, side) in [(40, 200.0), (300, 900.0), (120, 330.0)] {
            let a = arena(boundary, side);
            let mut bodies: Vec<Body> = random_points(n, side, 17 + k as u64 + n as u64)
                .into_iter()
                .enumerate()
                .map(|(i, pos)| Body { pos, fixed: i == 0 })
                .collect();
            let mut reference = bodies.clone();
            let res = a.resolve(&mut bodies, BODY_DIAMETER_MM, &cfg);
            resolve_all_pairs(&a, &mut reference, BODY_DIAMETER_MM, &cfg);
            assert!(res.sweeps > 1, "a crowded start needs several sweeps");
            for (x, y) in bodies.iter().zip(&reference) {
                assert_eq!(x.pos.x.to_bits(), y.pos.x.to_bits(), "{boundary:?} {n}");
                assert_eq!(x.pos.y.to_bits(), y.pos.y.to_bits(), "{boundary:?} {n}");
            }
            let all_pairs = a.max_overlap(&bodies, BODY_DIAMETER_MM).max(0.0);
            assert_eq!(res.max_overlap_mm.to_bits(), all_pairs.to_bits());
        }
    }
}

#[test]
fn indexed_channel_matches_the_all_pairs_channel() {
    for boundary in [Boundary::Walls, Boundary::Torus] {
        let a = arena(boundary, 600.0);
        let points = random_points(250, 600.0, 3);
        let nodes: Vec<Node> = points
            .iter()
            .enumerate()
            .map(|(i, &pos)| Node {
                pos,
                message: firmware::message::KiloMessage([i as u8; 12]),
                receives: i % 7 != 0,
            })
            .collect();
        let config = ChannelConfig::default();
        let mut index = Neighbors::new(config.range_mm, 10.0);
        index.rebuild(&a, &points);
        let mut plain = Channel::new(config, nodes.len(), stream(5, 2));
        let mut indexed = plain.clone();
        let (mut got_plain, mut got_indexed) = (Vec::new(), Vec::new());
        for now in 0..80 {
            plain.tick(now, &a, &nodes, |rx| {
                got_plain.push(*rx);
                rx.to % 3 != 0
            });
            indexed.tick_among(now, &a, &nodes, &index, |rx| {
                got_indexed.push(*rx);
                rx.to % 3 != 0
            });
        }
        assert!(got_plain.len() > 1000, "the channel should be busy");
        assert_eq!(got_plain, got_indexed);
        assert_eq!(plain.stats(), indexed.stats());
    }
}

fn world_fingerprint(threads: usize, boundary: Boundary, agents: usize) -> Vec<u64> {
    let image = SharedImage::new(&policy("graph-6-robot.kpol"));
    let mut config = KilobotConfig::default();
    config.arena.boundary = boundary;
    config.arena.side_mm = Some(side_for_density(agents, PAPER_DENSITY * 3.0));
    let mut world = World::new(&image, &config, TaskKind::Graph, agents, 21).unwrap();
    world.set_threads(threads).unwrap();
    let mut out = Vec::new();
    for _ in 0..240 {
        world.tick();
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for r in world.robots() {
            for v in [r.pose.pos.x, r.pose.pos.y, r.pose.heading] {
                h = (h ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
            }
            h = (h ^ r.firmware.hal.outgoing.0[0] as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
        out.push(h);
    }
    out.push(world.collisions());
    out.push(world.channel_stats().delivered);
    out
}

#[test]
fn thread_counts_give_identical_worlds() {
    for boundary in [Boundary::Walls, Boundary::Torus] {
        let one = world_fingerprint(1, boundary, 300);
        assert_eq!(
            one,
            world_fingerprint(2, boundary, 300),
            "{boundary:?}, 2 threads"
        );
        assert_eq!(
            one,
            world_fingerprint(3, boundary, 300),
            "{boundary:?}, 3 threads"
        );
    }
}

#[test]
fn zero_threads_are_refused() {
    let image = SharedImage::new(&policy("graph-6-robot.kpol"));
    let config = KilobotConfig::default();
    let mut world = World::new(&image, &config, TaskKind::Graph, 4, 1).unwrap();
    assert!(world.set_threads(0).is_err());
}

/// A layout's robots as free bodies, for the arena's overlap check.
fn free_bodies(robots: &[Pose]) -> Vec<Body> {
    robots
        .iter()
        .map(|p| Body {
            pos: p.pos,
            fixed: false,
        })
        .collect()
}

#[test]
fn random_layouts_at_paper_density_do_not_overlap() {
    let config = KilobotConfig::default();
    let n = 3000;
    let a = arena(Boundary::Walls, side_for_density(n, PAPER_DENSITY));
    let layout = random_layout(&a, TaskKind::Graph, n, &config, 4).unwrap();
    let bodies = free_bodies(&layout.robots);
    assert!(a.max_overlap(&bodies, BODY_DIAMETER_MM) <= 0.0);
    assert!(layout.robots.iter().all(|p| inside(&a, p.pos)));
}

#[test]
fn hexagonal_blocks_are_packed_centred_and_refused_when_they_do_not_fit() {
    let a = arena(Boundary::Walls, 2000.0);
    let layout = hex_layout(&a, TaskKind::Graph, 1024, 36.0, 1).unwrap();
    assert_eq!(layout.robots.len(), 1024);
    let bodies = free_bodies(&layout.robots);
    // No overlap; neighbours in a row, and across rows, sit one spacing apart.
    assert_eq!(a.max_overlap(&bodies, BODY_DIAMETER_MM), 0.0);
    let (p0, p1) = (layout.robots[0].pos, layout.robots[1].pos);
    assert!((a.distance(p0, p1) - 36.0).abs() < 1e-9);
    let cols = layout.robots.iter().take_while(|p| p.pos.y == p0.y).count();
    assert!((a.distance(p0, layout.robots[cols].pos) - 36.0).abs() < 1e-9);
    let n = layout.robots.len() as f64;
    let centre = layout.robots.iter().fold(Point::zeros(), |c, p| c + p.pos) / n;
    assert!(
        (centre - Point::new(1000.0, 1000.0)).norm() < 40.0,
        "{centre:?}"
    );
    assert!(hex_layout(
        &arena(Boundary::Walls, 500.0),
        TaskKind::Graph,
        1024,
        36.0,
        1
    )
    .is_err());
    assert!(
        hex_layout(&a, TaskKind::Graph, 10, 20.0, 1).is_err(),
        "overlapping spacing"
    );
}

#[test]
fn positions_files_name_the_line_of_each_fault() {
    let a = arena(Boundary::Walls, 500.0);
    let file = Path::new("swarm.csv");
    let good = "x_mm,y_mm,heading\n# two robots\n100,100,0.5\n\n200,100\nbeacon,300,300\n";
    let layout = parse_layout_csv(good, file, &a).unwrap();
    assert_eq!(layout.robots.len(), 2);
    assert_eq!(layout.robots[0].heading, 0.5);
    assert_eq!(layout.beacon, Some(Point::new(300.0, 300.0)));
    let cases = [
        ("100,100\n100,abc\n", "swarm.csv:2:"),
        (
            "100,100\n110,100\n",
            "swarm.csv:2: robot overlaps the robot on line 1",
        ),
        ("100,100,0,7\n", "swarm.csv:1: expected"),
        (
            "600,100\n",
            "swarm.csv:1: robot at (600.0, 100.0) mm is outside",
        ),
        ("100,inf\n", "swarm.csv:1:"),
        ("# nothing\n", "swarm.csv: no robot positions"),
        ("beacon,1\n", "swarm.csv:1: expected `beacon"),
    ];
    for (text, want) in cases {
        let e = parse_layout_csv(text, file, &a).unwrap_err().to_string();
        assert!(e.starts_with(want), "{text:?}: {e}");
    }
}

#[test]
fn bench_refuses_a_bad_positions_file_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("lab.csv");
    std::fs::write(&csv, "100,100\n100,105\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sim-harness"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(["bench", "--seconds", "1", "--positions"])
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("lab.csv:2: robot overlaps the robot on line 1"),
        "{stderr}"
    );
}

#[test]
fn bench_reports_a_row_per_robot_and_thread_count() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim-harness"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args([
            "bench",
            "--agents",
            "10,40",
            "--threads",
            "1,2",
            "--seconds",
            "2",
            "--json",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for row in rows {
        assert_eq!(row["ticks"], 62);
        let parts = ["firmware_s", "channel_s", "physics_s"]
            .map(|k| row[k].as_f64().unwrap())
            .iter()
            .sum::<f64>();
        assert!(parts <= row["wall_s"].as_f64().unwrap() * 1.01 + 1e-3);
        assert!(row["real_time_factor"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(rows[0]["robots"], 10);
    assert_eq!(rows[3]["robots"], 40);
    assert_eq!(rows[3]["threads"], 2);
}

#[test]
fn a_1024_robot_swarm_runs_without_a_fault() {
    let report = Scenario::graph()
        .policy(policy("graph-6-robot.kpol"))
        .in_box(2000.0)
        .hex_block(1024, 40.0)
        .sample_every(1_000)
        .seed(3)
        .run_ticks(124)
        .unwrap();
    report.check_all_running().unwrap();
    assert_eq!(report.summary.robots, 1024);
    assert!(
        report.messages().delivered > 5_000,
        "{:?}",
        report.messages()
    );
    assert!(report.episode.max_overlap_mm <= 0.05);
}
