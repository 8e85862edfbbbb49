//! With an ideal channel and matching units, the histogram each robot's firmware builds from IR
//! messages equals the paper world's histogram for the same positions (the firmware's own
//! `HistogramSpec::fill` over `units_to_q8(distance in units)`), within one Q7 step for the
//! whole-mm rounding of kilolib's distance estimate. Same for the localization task's target
//! distance feature.

use firmware::frame::target_q;
use firmware::histogram::{units_to_q8, HistogramSpec};
use policy_format::quant::random_mlp;
use policy_format::{ObservationSpec, PolicyView, TaskKind};
use sim_harness::kilobot::image::image_from_mlp;
use sim_harness::kilobot::world::Layout;
use sim_harness::kilobot::{Boundary, KilobotConfig, Point, Pose, SharedImage, World};

/// A network whose output layer is all zeros: the action is always (0, 0), so robots run a
/// control step every tick and never move.
fn still_image(task: TaskKind) -> Vec<u8> {
    let obs = ObservationSpec::paper(task);
    let mut mlp = random_mlp(&obs, &[16], 21);
    let last = mlp.layers.last_mut().unwrap();
    last.weights.iter_mut().for_each(|w| *w = 0.0);
    last.bias.iter_mut().for_each(|b| *b = 0.0);
    image_from_mlp(&mlp, task, 21).unwrap()
}

fn poses(points: &[(f64, f64)]) -> Vec<Pose> {
    points
        .iter()
        .map(|&(x, y)| Pose {
            pos: Point::new(x, y),
            heading: 0.3,
        })
        .collect()
}

/// A `cols × rows` grid with spacings `dx`, `dy` from `origin`: when `dx`, `dy` and the
/// diagonal are whole mm (a Pythagorean triple) and longer hops are out of range, every
/// distance a robot hears is exact in whole mm.
fn grid(origin: (f64, f64), (dx, dy): (f64, f64), cols: usize, rows: usize) -> Vec<(f64, f64)> {
    (0..rows)
        .flat_map(|r| (0..cols).map(move |c| (origin.0 + c as f64 * dx, origin.1 + r as f64 * dy)))
        .collect()
}

/// What the paper histogram is computed over.
#[derive(Clone, Copy, PartialEq)]
enum Reference {
    /// True distances (layouts with whole-mm distances).
    True,
    /// True distances rounded to whole mm, as kilolib's estimate is (any layout).
    RoundedToMm,
}

/// Runs the layout long enough for every robot to hear every neighbour and compares each
/// robot's newest frame with the paper observation, within one Q7 step.
fn check(task: TaskKind, boundary: Boundary, layout: Layout, reference: Reference) {
    let bytes = still_image(task);
    let image = SharedImage::new(&bytes);
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let obs = view.meta().obs;
    let spec = HistogramSpec::new(&obs);
    let mut config = KilobotConfig::ideal();
    config.arena.boundary = boundary;
    let mut world = World::with_layout(&image, &config, task, &layout, 3).unwrap();
    let start: Vec<Pose> = world.robots().iter().map(|r| r.pose).collect();
    for _ in 0..(config.controller.start_jitter as u32 + 2 * config.channel.tx_period_ticks + 2) {
        world.tick();
    }
    let units = world.units();
    let reference_units = |mm: f64| match reference {
        Reference::True => units.to_units(mm),
        Reference::RoundedToMm => units.to_units(mm.round()),
    };
    let n = world.robots().len();
    let mut with_neighbours = 0;
    for (i, start_pose) in start.iter().enumerate() {
        let robot = &world.robots()[i];
        assert_eq!(robot.pose, *start_pose, "robot {i} moved");
        let frame = robot.firmware.controller.history().unwrap().newest();
        let fw = &frame[obs.histogram_offset()..obs.action_offset()];
        let mut paper = vec![0i8; obs.bins as usize];
        let pos = |j: usize| world.robots()[j].pose.pos;
        spec.fill(
            (0..n).filter(|&j| j != i).map(|j| {
                units_to_q8(reference_units(world.arena().distance(pos(i), pos(j))) as f32)
            }),
            &mut paper,
        );
        for (k, (a, b)) in fw.iter().zip(&paper).enumerate() {
            assert!(
                (*a as i16 - *b as i16).abs() <= 1,
                "robot {i} bin {k}: firmware {a}, paper {b}\n{fw:?}\n{paper:?}"
            );
        }
        with_neighbours += paper.iter().any(|&b| b != 0) as usize;
        if let Some(beacon) = world.beacon() {
            let d = reference_units(world.arena().distance(robot.pose.pos, beacon.pos));
            let radius = obs.comm_radius_q8 as f64 / 256.0;
            let expected = if d <= radius {
                target_q(units_to_q8(d as f32), obs.comm_radius_q8)
            } else {
                obs.target_absent_q()
            };
            assert!(
                (frame[1] as i16 - expected as i16).abs() <= 1,
                "robot {i}: d_T firmware {} paper {expected}",
                frame[1]
            );
            assert_eq!(frame[0] == 127, d <= radius, "robot {i}: localization bit");
        }
    }
    assert!(
        with_neighbours >= n - 1,
        "the layout should give most robots neighbours"
    );
}

#[test]
fn firmware_histograms_equal_the_paper_histogram_on_whole_mm_layouts() {
    // Triples (36, 48, 60), (40, 42, 58), (33, 44, 55): hops of two cells are beyond 70 mm.
    for spacing in [(36.0, 48.0), (40.0, 42.0), (33.0, 44.0)] {
        for boundary in [Boundary::Walls, Boundary::Torus] {
            let layout = Layout {
                robots: poses(&grid((100.0, 100.0), spacing, 3, 2)),
                beacon: None,
            };
            check(TaskKind::Graph, boundary, layout, Reference::True);
        }
    }
}

#[test]
fn firmware_histograms_equal_the_paper_histogram_across_the_torus_seam() {
    // A 350 mm torus: the grid's columns sit at x = 320 and x = 6 (356 mm), 36 mm apart
    // through the seam.
    let mut points = grid((320.0, 100.0), (36.0, 48.0), 2, 3);
    for p in &mut points {
        p.0 = p.0.rem_euclid(350.0);
    }
    let layout = Layout {
        robots: poses(&points),
        beacon: None,
    };
    check(TaskKind::Graph, Boundary::Torus, layout, Reference::True);
}

#[test]
fn firmware_histograms_match_the_rounded_paper_histogram_anywhere() {
    let layout = Layout {
        robots: poses(&[
            (150.0, 150.0),
            (184.0, 150.0),
            (150.0, 190.0),
            (200.0, 200.0),
            (120.0, 210.0),
            (230.0, 150.0),
            (100.0, 100.0),
        ]),
        beacon: None,
    };
    check(
        TaskKind::Graph,
        Boundary::Walls,
        layout,
        Reference::RoundedToMm,
    );
}

#[test]
fn localization_frames_match_the_paper_observation() {
    // The beacon takes one node of a whole-mm grid; the last robot is out of its range.
    let mut points = grid((200.0, 200.0), (36.0, 48.0), 3, 2);
    let beacon = points.remove(4);
    points.push((90.0, 200.0));
    let layout = Layout {
        robots: poses(&points),
        beacon: Some(Point::new(beacon.0, beacon.1)),
    };
    check(
        TaskKind::Localization,
        Boundary::Walls,
        layout.clone(),
        Reference::True,
    );
    let mut scattered = layout;
    scattered.robots = poses(&[
        (200.0, 200.0),
        (236.0, 203.0),
        (200.0, 245.0),
        (280.0, 260.0),
        (300.0, 215.0),
        (150.0, 200.0),
    ]);
    scattered.beacon = Some(Point::new(250.0, 240.0));
    check(
        TaskKind::Localization,
        Boundary::Walls,
        scattered,
        Reference::RoundedToMm,
    );
}
