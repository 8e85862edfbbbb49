//! Replaying a recorded trace ([`crate::testkit::trace`]) as PNG frames and a GIF: no policy
//! and no simulation, every frame draws what the trace recorded (`sim-harness render --trace
//! FILE`).
//!
//! One episode of the trace is replayed ([`TraceRenderOptions::episode`]). Frames are taken
//! every `every` kilo_ticks, at ticks `0, K, 2K, …` and at the episode's last tick (the same
//! schedule as [`super::frame_steps`], in ticks); frame `t` shows the state after `t` ticks
//! (frame 0: the robots as the episode started). PNGs are `frame-<tick>.png`.
//!
//! # What a frame shows
//! - The arena of the trace header: a walled box (dark frame) or a torus (everything drawn
//!   wrapped), in mm.
//! - Robots as 33 mm discs with a heading arrow, filled with the LED colour the firmware set
//!   (grey when off), outlined; the comm radius (red circle) and, for the graph task, the edge
//!   band (green ring) of the header.
//! - Edges (graph task): robot pairs whose recorded (f32) positions are within the header's
//!   band, as black lines.
//! - The messages of the frame's ticks (those since the previous frame), one thin line per
//!   sender–receiver pair between their bodies' positions in the frame: blue delivered, orange
//!   lost, magenta corrupted or rejected. The beacon (localization) is the blue dot.
//! - Text: the arena, task, swarm and episode; the tick (and seconds), the swarm's completed
//!   control steps (the least over robots, as evaluation counts them) and the edges (graph) or
//!   localized robots (localization: the paper's latched bit, recomputed from the recorded
//!   poses with the header's comm radius); then the message counts of the frame's ticks.

use super::kilobot::POINT_BEACON_MM;
use super::scene::{Link, LinkKind, Mark, Scene, Tint};
use super::{validate_output, FrameStats, Recorder, RenderError};
use crate::kilobot::config::BODY_RADIUS_MM;
use crate::kilobot::{Arena, Boundary, ChannelEventKind, Point};
use crate::testkit::trace::{Message, Record, RobotSample, Trace, TraceError, TraceHeader};
use policy_format::TaskKind;
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Default frame interval, kilo_ticks (about one second).
pub const DEFAULT_EVERY_TICKS: u32 = 31;

/// Which episode to replay and where the frames go.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRenderOptions {
    /// The episode's index in the run (its [`Record::Episode`] `index`).
    pub episode: u32,
    /// A frame every this many ticks (at least 1).
    pub every: u32,
    /// Frame side in pixels, within [`super::SIZE_RANGE`].
    pub size: u32,
    /// Folder for the PNG frames (`None`: no PNGs).
    pub frames_dir: Option<PathBuf>,
    /// The animated GIF (`None`: no GIF).
    pub gif: Option<PathBuf>,
    /// GIF frame delay, centiseconds.
    pub gif_delay_cs: u16,
}

impl Default for TraceRenderOptions {
    /// Episode 0, a frame every [`DEFAULT_EVERY_TICKS`], 480 px, 10 frames a second, nothing
    /// written yet.
    fn default() -> Self {
        TraceRenderOptions {
            episode: 0,
            every: DEFAULT_EVERY_TICKS,
            size: 480,
            frames_dir: None,
            gif: None,
            gif_delay_cs: 10,
        }
    }
}

/// Channel events over a frame's ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct MessageCounts {
    /// Broadcasts that went out.
    pub sent: u32,
    /// Receptions the firmware accepted.
    pub delivered: u32,
    /// Receptions the channel dropped.
    pub lost: u32,
    /// Receptions with a flipped bit (delivered or rejected).
    pub corrupted: u32,
}

/// What one replayed frame showed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TraceFrame {
    /// Ticks elapsed (the state after this many ticks).
    pub tick: u32,
    /// Swarm control steps completed (the least over robots).
    pub control_step: u32,
    /// Robot pairs in the edge band.
    pub edges: usize,
    /// Localized robots (localization only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized: Option<usize>,
    /// Channel events since the previous frame.
    pub messages: MessageCounts,
}

/// What [`render_trace`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceRenderOutput {
    /// The trace file, when read from one.
    pub trace: Option<PathBuf>,
    /// Task, `graph` or `localization`.
    pub task: &'static str,
    /// Robots.
    pub agents: usize,
    /// The episode replayed.
    pub episode: u32,
    /// Episodes in the trace.
    pub episodes: usize,
    /// The episode's seed.
    pub episode_seed: u64,
    /// Ticks of the episode in the trace.
    pub ticks: u32,
    /// Frame interval, ticks.
    pub every: u32,
    /// Frame side, pixels.
    pub size: u32,
    /// PNG files, in tick order.
    pub frames: Vec<PathBuf>,
    /// The GIF, if written.
    pub gif: Option<PathBuf>,
    /// Frames in the GIF.
    pub gif_frames: usize,
    /// Each frame's figures, in tick order.
    pub frame_stats: Vec<TraceFrame>,
}

/// One episode of a trace, checked against its header.
struct Episode<'a> {
    header: &'a TraceHeader,
    index: u32,
    seed: u64,
    beacon: Option<Point>,
    start: &'a [RobotSample],
    ticks: Vec<(u32, &'a [RobotSample], &'a [Message])>,
    arena: Arena,
}

fn corrupt(m: String) -> RenderError {
    RenderError::Input(format!("corrupt trace: {m}"))
}

impl<'a> Episode<'a> {
    fn find(trace: &'a Trace, index: u32) -> Result<(Self, usize), RenderError> {
        let h = &trace.header;
        let sane = |v: f32| v.is_finite() && v > 0.0;
        if !(sane(h.arena_side_mm) && sane(h.mm_per_unit) && sane(h.ticks_per_second)) {
            return Err(corrupt(
                "the header's arena, unit or clock is not positive".into(),
            ));
        }
        let episodes = trace.episodes();
        let mut indices = episodes.iter().filter_map(|e| match e[0] {
            Record::Episode { index, .. } => Some(index),
            _ => None,
        });
        let records = episodes
            .iter()
            .find(|e| matches!(e[0], Record::Episode { index: i, .. } if i == index))
            .ok_or_else(|| {
                RenderError::Input(match (indices.next(), indices.next_back()) {
                    (None, _) => "the trace holds no episode".into(),
                    (Some(a), b) => format!(
                        "episode {index} is not in the trace (it holds episodes {a}..={})",
                        b.unwrap_or(a)
                    ),
                })
            })?;
        let Record::Episode {
            seed,
            beacon,
            robots,
            ..
        } = &records[0]
        else {
            unreachable!("episodes() starts each slice at an Episode record")
        };
        let agents = h.agents as usize;
        let ticks: Vec<_> = records[1..]
            .iter()
            .filter_map(|r| match r {
                Record::Tick {
                    tick,
                    robots,
                    messages,
                } => Some((*tick, robots.as_slice(), messages.as_slice())),
                _ => None,
            })
            .collect();
        if robots.len() != agents || ticks.iter().any(|t| t.1.len() != agents) {
            return Err(corrupt(format!(
                "episode {index} has a tick without the header's {agents} robots"
            )));
        }
        let episode = Episode {
            header: h,
            index,
            seed: *seed,
            beacon: beacon.map(|[x, y]| Point::new(x as f64, y as f64)),
            start: robots,
            ticks,
            arena: Arena {
                boundary: if h.torus {
                    Boundary::Torus
                } else {
                    Boundary::Walls
                },
                side_mm: h.arena_side_mm as f64,
            },
        };
        Ok((episode, episodes.len()))
    }

    fn len(&self) -> u32 {
        self.ticks.len() as u32
    }

    /// Calls `frame` for each scheduled frame, in tick order.
    fn replay(
        &self,
        every: u32,
        emit: &mut dyn FnMut(TraceFrame, Scene) -> Result<(), RenderError>,
    ) -> Result<(), RenderError> {
        let every = every.max(1);
        let n = self.len();
        let graph = self.header.task == TaskKind::Graph;
        let mut localized = vec![false; self.start.len()];
        let mut window: Vec<&Message> = Vec::new();
        let mut since = 0;
        self.latch(self.start, &mut localized);
        let (stats, scene) = self.frame(0, 0, self.start, &[], &localized, graph);
        emit(stats, scene)?;
        for (k, &(_, robots, messages)) in self.ticks.iter().enumerate() {
            let t = k as u32 + 1;
            self.latch(robots, &mut localized);
            window.extend(messages);
            if t.is_multiple_of(every) || t == n {
                let (stats, scene) = self.frame(t, since, robots, &window, &localized, graph);
                emit(stats, scene)?;
                window.clear();
                since = t;
            }
        }
        Ok(())
    }

    fn latch(&self, robots: &[RobotSample], localized: &mut [bool]) {
        let Some(b) = self.beacon else { return };
        let radius = self.header.comm_radius_mm as f64;
        for (l, r) in localized.iter_mut().zip(robots) {
            *l |= self.arena.distance(pos(r), b) <= radius;
        }
    }

    fn frame(
        &self,
        t: u32,
        since: u32,
        robots: &[RobotSample],
        window: &[&Message],
        localized: &[bool],
        graph: bool,
    ) -> (TraceFrame, Scene) {
        let h = self.header;
        let mm = h.mm_per_unit as f64;
        let (lo, hi) = (
            h.edge_band_units[0] as f64 * mm,
            h.edge_band_units[1] as f64 * mm,
        );
        let mut edges = Vec::new();
        for i in 0..robots.len() {
            for j in i + 1..robots.len() {
                let (a, b) = (pos(&robots[i]), pos(&robots[j]));
                let d = self.arena.delta(a, b);
                if (lo..=hi).contains(&d.norm()) {
                    edges.push([(a.x, a.y), (a.x + d.x, a.y + d.y)]);
                }
            }
        }
        let (links, counts) = self.links(robots, window);
        let control_step = robots
            .iter()
            .map(|r| r.control_steps.saturating_sub(1))
            .min()
            .unwrap_or(0);
        let found = localized.iter().filter(|&&l| l).count();
        let stats = TraceFrame {
            tick: t,
            control_step,
            edges: edges.len(),
            localized: (!graph).then_some(found),
            messages: counts,
        };
        let torus = h.torus;
        let agents = robots.len();
        let shown = if graph {
            format!("edges: {}", edges.len())
        } else {
            format!("localized: {found}/{agents}")
        };
        let MessageCounts {
            sent,
            delivered,
            lost,
            corrupted,
        } = counts;
        let scene = Scene {
            lo: 0.0,
            hi: h.arena_side_mm as f64,
            torus,
            walls: !torus,
            unit: "mm",
            comm_radius: h.comm_radius_mm as f64,
            band: graph.then_some((lo, hi)),
            body_radius: BODY_RADIUS_MM,
            arrow_len: BODY_RADIUS_MM * 1.7,
            robots: robots
                .iter()
                .map(|r| Mark {
                    pos: (r.x_mm as f64, r.y_mm as f64),
                    heading: r.heading as f64,
                    tint: Tint::Led(r.led),
                })
                .collect(),
            edges: if graph { edges } else { Vec::new() },
            links,
            target: self.beacon.map(|b| {
                let r = if h.beacon_is_body {
                    BODY_RADIUS_MM
                } else {
                    POINT_BEACON_MM
                };
                ((b.x, b.y), r)
            }),
            title: format!(
                "trace, Kilobot {} {:.0} mm, {}, {agents} robots, episode {}",
                if torus { "torus" } else { "box" },
                h.arena_side_mm,
                if graph { "graph" } else { "localization" },
                self.index
            ),
            status: format!(
                "tick {t} ({:.1} s)  step {control_step}   {shown}",
                t as f64 / h.ticks_per_second as f64
            ),
            note: Some(format!(
                "ticks {since}..{t}: {sent} sent, {delivered} delivered, {lost} lost, \
                 {corrupted} corrupted"
            )),
        };
        (stats, scene)
    }

    /// The window's receptions as lines (one per sender, receiver and outcome) and its counts.
    fn links(&self, robots: &[RobotSample], window: &[&Message]) -> (Vec<Link>, MessageCounts) {
        let mut counts = MessageCounts::default();
        let mut pairs = BTreeSet::new();
        for m in window {
            counts.corrupted += m.corrupted as u32;
            let kind = match m.kind {
                ChannelEventKind::Sent => {
                    counts.sent += 1;
                    continue;
                }
                ChannelEventKind::Collided => continue,
                ChannelEventKind::Lost => {
                    counts.lost += 1;
                    LinkKind::Lost
                }
                ChannelEventKind::Delivered => {
                    counts.delivered += 1;
                    if m.corrupted {
                        LinkKind::Corrupted
                    } else {
                        LinkKind::Delivered
                    }
                }
                ChannelEventKind::Rejected => LinkKind::Corrupted,
            };
            pairs.insert((m.from, m.to, kind));
        }
        let node = |i: u16| match robots.get(i as usize) {
            Some(r) => Some(pos(r)),
            None if i as usize == robots.len() => self.beacon,
            None => None,
        };
        let links = pairs
            .into_iter()
            .filter_map(|(from, to, kind)| {
                let (a, b) = (node(from)?, node(to)?);
                let d = self.arena.delta(a, b);
                Some(Link {
                    from: (a.x, a.y),
                    to: (a.x + d.x, a.y + d.y),
                    kind,
                })
            })
            .collect();
        (links, counts)
    }
}

fn pos(r: &RobotSample) -> Point {
    Point::new(r.x_mm as f64, r.y_mm as f64)
}

/// The figures of each frame of episode `episode` at a frame every `every` ticks, without
/// drawing anything.
pub fn trace_frames(
    trace: &Trace,
    episode: u32,
    every: u32,
) -> Result<Vec<TraceFrame>, RenderError> {
    let (ep, _) = Episode::find(trace, episode)?;
    let mut out = Vec::new();
    ep.replay(every, &mut |f, _| {
        out.push(f);
        Ok(())
    })?;
    Ok(out)
}

/// Replays one episode of `trace` as `opts` says and writes its frames; `on_frame(done,
/// total)` is called after each frame (for a progress bar). Bad options or an episode the
/// trace lacks fail before any file is created.
pub fn render_trace(
    trace: &Trace,
    opts: &TraceRenderOptions,
    on_frame: &mut dyn FnMut(usize, usize),
) -> Result<TraceRenderOutput, RenderError> {
    validate_output(
        opts.every as usize,
        opts.size,
        opts.frames_dir.as_deref(),
        opts.gif.as_deref(),
    )?;
    let (ep, episodes) = Episode::find(trace, opts.episode)?;
    super::check_frame_count(ep.len() as usize, opts.every as usize, "ticks")?;
    let total = super::frame_steps(ep.len() as usize, opts.every as usize).len();
    let digits = ep.len().to_string().len().max(3);
    let mut rec = Recorder::new(
        opts.size,
        opts.every as usize,
        opts.frames_dir.as_deref(),
        digits,
        opts.gif.as_deref(),
        opts.gif_delay_cs,
    )?;
    let mut stats = Vec::with_capacity(total);
    ep.replay(opts.every, &mut |f, scene| {
        let counts = FrameStats {
            step: f.tick as usize,
            edges: f.edges,
            localized: f.localized,
        };
        rec.record(&scene, counts)?;
        stats.push(f);
        on_frame(stats.len(), total);
        Ok(())
    })?;
    let written = rec.finish()?;
    Ok(TraceRenderOutput {
        trace: None,
        task: match trace.header.task {
            TaskKind::Graph => "graph",
            TaskKind::Localization => "localization",
        },
        agents: trace.header.agents as usize,
        episode: opts.episode,
        episodes,
        episode_seed: ep.seed,
        ticks: ep.len(),
        every: opts.every,
        size: opts.size,
        frames: written.pngs,
        gif: written.gif,
        gif_frames: written.gif_frames,
        frame_stats: stats,
    })
}

/// Reads the trace file at `path` and replays it ([`render_trace`]); a missing, foreign,
/// old-version or corrupt file is a one-line [`RenderError::Input`] naming it.
pub fn render_trace_file(
    path: &Path,
    opts: &TraceRenderOptions,
    on_frame: &mut dyn FnMut(usize, usize),
) -> Result<TraceRenderOutput, RenderError> {
    let trace = Trace::read(path).map_err(|e| match e {
        TraceError::Io(m) => RenderError::Input(m),
        e => RenderError::Input(format!("{}: {e}", path.display())),
    })?;
    let mut out = render_trace(&trace, opts, on_frame).map_err(|e| match e {
        RenderError::Input(m) => RenderError::Input(format!("{}: {m}", path.display())),
        e => e,
    })?;
    out.trace = Some(path.to_path_buf());
    Ok(out)
}
