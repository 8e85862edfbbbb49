//! The open arena and robots at other rates: the hashed neighbour index lists what all pairs
//! give wherever the robots are, robots leave the start square with no wall and no wrap, the
//! task's counts follow them, rates drawn per robot reach the motors (and, stored, the
//! firmware's schedule), and the baselines stand still or move.

use policy_format::TaskKind;
use sim_harness::kilobot::arena::Arena;
use sim_harness::kilobot::motion::RobotTraits;
use sim_harness::kilobot::neighbors::Neighbors;
use sim_harness::kilobot::{
    evaluate_acting, random_policy_image, side_for_density, Acting, Baseline, Boundary,
    KilobotConfig, MotorModel, Point, SharedImage, World, PAPER_DENSITY,
};
use sim_harness::rng::{stream, unit_f32};

fn open(side_mm: f64) -> Arena {
    Arena {
        boundary: Boundary::Open,
        side_mm,
    }
}

/// Points in clusters scattered over a plane kilometres wide, on both sides of the origin.
fn scattered(n: usize, seed: u64) -> Vec<Point> {
    let mut rng = stream(seed, 5);
    let mut u = || unit_f32(&mut rng) as f64;
    (0..n)
        .map(|k| {
            let centre = Point::new((k / 10) as f64 * 997.0 - 40_000.0, (k % 7) as f64 * -3e5);
            centre + Point::new(200.0 * u(), 200.0 * u())
        })
        .collect()
}

#[test]
fn the_open_index_lists_every_pair_in_reach_wherever_the_points_are() {
    let arena = open(300.0);
    let (reach, skin) = (70.0, 10.0);
    for (n, seed) in [(1usize, 1u64), (40, 2), (700, 3)] {
        let mut points = scattered(n, seed);
        let mut index = Neighbors::new(reach, skin);
        for round in 0..3 {
            index.refresh(&arena, &points);
            for (i, p) in points.iter().enumerate() {
                let want: Vec<u32> = (0..n)
                    .filter(|&j| j != i && (points[j] - p).norm() <= reach + skin)
                    .map(|j| j as u32)
                    .collect();
                assert_eq!(index.of(i), want.as_slice(), "n {n} round {round} node {i}");
            }
            // Drift every point past the skin so the next refresh rebuilds.
            for p in &mut points {
                *p += Point::new(11.0, -7.0 * round as f64);
            }
        }
    }
}

fn graph_image() -> SharedImage {
    SharedImage::new(&random_policy_image(TaskKind::Graph, &[16], 5).unwrap())
}

fn open_config() -> KilobotConfig {
    let mut c = KilobotConfig::default();
    c.arena.boundary = Boundary::Open;
    c
}

#[test]
fn robots_leave_the_start_square_and_still_count_their_edges() {
    let agents = 6;
    let mut world = World::new(&graph_image(), &open_config(), TaskKind::Graph, agents, 7).unwrap();
    world.use_baseline(Baseline::Random);
    let side = side_for_density(agents, PAPER_DENSITY);
    assert_eq!(world.arena().side_mm, side);
    let inside = |p: Point| (0.0..=side).contains(&p.x) && (0.0..=side).contains(&p.y);
    assert!(world.robots().iter().all(|r| inside(r.pose.pos)));
    let mut left = false;
    for _ in 0..20_000 {
        world.tick();
        left |= world.robots().iter().any(|r| !inside(r.pose.pos));
    }
    assert!(left, "no robot left the {side:.0} mm start square");
    assert_eq!(world.wall_contacts(), 0);
    let n = world.robots().len();
    let brute = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .filter(|&(i, j)| (1.5..=3.0).contains(&world.distance_units(i, j)))
        .count();
    assert_eq!(world.edges(), brute);
}

#[test]
fn drawn_rates_scale_the_motors_and_stored_ones_the_schedule() {
    let stored = firmware::motion::Calibration::TYPICAL;
    let model = MotorModel {
        turn_rate_range_deg_s: Some((13.0, 13.0)),
        forward_speed_range_mm_s: Some((5.0, 5.0)),
        ..MotorModel::ideal()
    };
    let t = RobotTraits::draw(&model, &stored, &mut stream(1, 1));
    assert!((t.turn_left - 13.0 / 45.0).abs() < 1e-12);
    assert!((t.turn_right - 13.0 / 45.0).abs() < 1e-12);
    assert!((t.speed - 0.5).abs() < 1e-12);
    assert_eq!(t.stored_rates, firmware::motion::StoredRates::BLANK);
    let t = RobotTraits::draw(
        &MotorModel {
            rates_stored: true,
            ..model
        },
        &stored,
        &mut stream(1, 1),
    );
    assert_eq!(
        (t.stored_rates.turn_deg_s, t.stored_rates.forward_tenth_mm_s),
        (13, 50)
    );
    // A range draws a rate per robot inside it.
    let range = MotorModel {
        turn_rate_range_deg_s: Some((13.0, 45.0)),
        ..MotorModel::ideal()
    };
    let mut rng = stream(2, 1);
    let rates: Vec<f64> = (0..200)
        .map(|_| 45.0 * RobotTraits::draw(&range, &stored, &mut rng).turn_left)
        .collect();
    assert!(rates.iter().all(|r| (13.0..=45.0).contains(r)));
    assert!(rates.iter().any(|&r| r < 20.0) && rates.iter().any(|&r| r > 38.0));

    // In a world: the stored rates size each robot's schedule; blank cells keep the nominal.
    let mut config = KilobotConfig {
        motors: model,
        ..KilobotConfig::default()
    };
    let world = World::new(&graph_image(), &config, TaskKind::Graph, 3, 1).unwrap();
    let nominal = config.controller.motion;
    assert!(world.robot_config(0).is_some_and(|c| c.motion == nominal));
    config.motors.rates_stored = true;
    let world = World::new(&graph_image(), &config, TaskKind::Graph, 3, 1).unwrap();
    let slow = firmware::motion::turn_ticks_q8(13);
    for i in 0..3 {
        let motion = world.robot_config(i).unwrap().motion;
        assert_eq!(motion.turn_ticks_per_step_q8, slow);
        assert_eq!(
            motion.forward_ticks_per_step_q8,
            firmware::motion::forward_ticks_q8(50)
        );
    }
}

#[test]
fn a_robot_turning_at_13_degrees_turns_less_unless_it_knows_its_rate() {
    // One robot, ideal motors and channel, a random image: the heading change over the first
    // control step's turn, nominal against slow against slow-and-stored.
    let heading_after = |turn: Option<f64>, stored: bool| {
        let mut config = KilobotConfig::ideal();
        config.controller.start_jitter = 0;
        config.motors.turn_rate_range_deg_s = turn.map(|r| (r, r));
        config.motors.rates_stored = stored;
        let mut world = World::new(&graph_image(), &config, TaskKind::Graph, 1, 3).unwrap();
        let start = world.robots()[0].pose.heading;
        let mut turned = 0.0;
        let mut last = start;
        for _ in 0..600 {
            world.tick();
            let h = world.robots()[0].pose.heading;
            let d = sim_harness::kilobot::motion::wrap_angle(h - last);
            last = h;
            turned += d;
            if world.robots()[0].firmware.controller.control_steps() >= 2 {
                break;
            }
        }
        turned
    };
    let nominal = heading_after(None, false);
    let slow = heading_after(Some(13.0), false);
    let known = heading_after(Some(13.0), true);
    assert!(nominal.abs() > 0.3, "{nominal}");
    assert!(
        (slow / nominal - 13.0 / 45.0).abs() < 0.05,
        "{slow} of {nominal}"
    );
    assert!((known / nominal - 1.0).abs() < 0.05, "{known} of {nominal}");
}

#[test]
fn still_robots_do_not_move_and_random_ones_do() {
    let image = random_policy_image(TaskKind::Graph, &[16], 5).unwrap();
    let mut config = open_config();
    config.episode_steps = 30;
    let run = |b| {
        evaluate_acting(
            &image,
            Acting::Baseline(b),
            &config,
            TaskKind::Graph,
            (5, 2, 9),
            &mut (),
        )
        .unwrap()
        .1
    };
    for e in run(Baseline::Still) {
        assert!(
            e.state_at.windows(2).all(|w| w[0] == w[1]),
            "{:?}",
            e.state_at
        );
        assert_eq!(e.action_norm_sum, 0.0);
    }
    let random = run(Baseline::Random);
    assert!(random.iter().all(|e| e.action_norm_sum > 0.0));
    // Same seed, same run.
    assert_eq!(random, run(Baseline::Random));
}
