//! Collision resolution keeps 33 mm bodies apart: random dense packings resolve, walls hold,
//! fixed bodies stay put, and a dense swarm running firmware never overlaps after a tick.

use policy_format::TaskKind;
use sim_harness::kilobot::arena::{Arena, Body, Point};
use sim_harness::kilobot::config::{CollisionConfig, KilobotConfig, BODY_RADIUS_MM};
use sim_harness::kilobot::{random_policy_image, Boundary, SharedImage, World, BODY_DIAMETER_MM};
use sim_harness::rng::{stream, unit_f32};

/// `n` bodies dropped uniformly (overlapping freely) into a `side` mm arena.
fn random_bodies(n: usize, side: f64, seed: u64) -> Vec<Body> {
    let mut rng = stream(seed, 7);
    (0..n)
        .map(|_| Body {
            pos: Point::new(
                unit_f32(&mut rng) as f64 * side,
                unit_f32(&mut rng) as f64 * side,
            ),
            fixed: false,
        })
        .collect()
}

fn generous() -> CollisionConfig {
    CollisionConfig {
        iterations: 5_000,
        tolerance_mm: 0.01,
        ..CollisionConfig::default()
    }
}

#[test]
fn random_dense_packings_resolve_in_a_box() {
    // 20 discs in 200 mm x 200 mm: 43 % of the area covered.
    let arena = Arena {
        boundary: Boundary::Walls,
        side_mm: 200.0,
    };
    for seed in 0..20 {
        let mut bodies = random_bodies(20, arena.side_mm, seed);
        let res = arena.resolve(&mut bodies, BODY_DIAMETER_MM, &generous());
        let overlap = arena.max_overlap(&bodies, BODY_DIAMETER_MM);
        assert!(
            overlap <= 0.02,
            "seed {seed}: overlap {overlap} mm after {res:?}"
        );
        for b in &bodies {
            for c in [b.pos.x, b.pos.y] {
                assert!(
                    (BODY_RADIUS_MM - 1e-9..=arena.side_mm - BODY_RADIUS_MM + 1e-9).contains(&c),
                    "seed {seed}: body outside the walls at {c}"
                );
            }
        }
    }
}

#[test]
fn random_dense_packings_resolve_on_a_torus() {
    let arena = Arena {
        boundary: Boundary::Torus,
        side_mm: 200.0,
    };
    for seed in 0..20 {
        let mut bodies = random_bodies(20, arena.side_mm, 100 + seed);
        arena.resolve(&mut bodies, BODY_DIAMETER_MM, &generous());
        let overlap = arena.max_overlap(&bodies, BODY_DIAMETER_MM);
        assert!(overlap <= 0.02, "seed {seed}: overlap {overlap} mm");
        assert!(bodies
            .iter()
            .all(|b| (0.0..arena.side_mm).contains(&b.pos.x)
                && (0.0..arena.side_mm).contains(&b.pos.y)));
    }
}

#[test]
fn torus_distances_wrap() {
    let arena = Arena {
        boundary: Boundary::Torus,
        side_mm: 100.0,
    };
    let d = arena.distance(Point::new(2.0, 50.0), Point::new(98.0, 50.0));
    assert!((d - 4.0).abs() < 1e-9);
    let walls = Arena {
        boundary: Boundary::Walls,
        ..arena
    };
    assert!((walls.distance(Point::new(2.0, 50.0), Point::new(98.0, 50.0)) - 96.0).abs() < 1e-9);
}

#[test]
fn fixed_bodies_do_not_move_and_coincident_centres_separate() {
    let arena = Arena {
        boundary: Boundary::Walls,
        side_mm: 300.0,
    };
    let beacon = Point::new(150.0, 150.0);
    let mut bodies = vec![
        Body {
            pos: beacon,
            fixed: true,
        },
        Body {
            pos: beacon,
            fixed: false,
        },
        Body {
            pos: Point::new(160.0, 150.0),
            fixed: false,
        },
        Body {
            pos: Point::new(160.0, 150.0),
            fixed: false,
        },
    ];
    arena.resolve(&mut bodies, BODY_DIAMETER_MM, &generous());
    assert_eq!(bodies[0].pos, beacon);
    assert!(arena.max_overlap(&bodies, BODY_DIAMETER_MM) <= 0.02);
}

#[test]
fn a_dense_swarm_never_overlaps_after_a_tick() {
    let image = SharedImage::new(&random_policy_image(TaskKind::Graph, &[16], 3).unwrap());
    let mut config = KilobotConfig::default();
    // 12 robots in 150 mm x 150 mm: 46 % covered, pushing each other constantly.
    config.arena.side_mm = Some(150.0);
    let mut world = World::new(&image, &config, TaskKind::Graph, 12, 5).unwrap();
    let tol = config.collision.tolerance_mm + 1e-9;
    for _ in 0..600 {
        world.tick();
        let bodies: Vec<Body> = world
            .robots()
            .iter()
            .map(|r| Body {
                pos: r.pose.pos,
                fixed: false,
            })
            .collect();
        let overlap = world.arena().max_overlap(&bodies, BODY_DIAMETER_MM);
        assert!(overlap <= tol, "tick {}: overlap {overlap} mm", world.now());
        for b in &bodies {
            assert!(b.pos.x >= BODY_RADIUS_MM - 1e-9 && b.pos.x <= 150.0 - BODY_RADIUS_MM + 1e-9);
            assert!(b.pos.y >= BODY_RADIUS_MM - 1e-9 && b.pos.y <= 150.0 - BODY_RADIUS_MM + 1e-9);
        }
    }
    assert!(world.max_overlap_mm() <= tol);
    assert!(
        world.collisions() > 0,
        "a dense moving swarm should bump into itself"
    );
}
