//! Tick-by-tick traces of Kilobot episodes: a compact binary file (`--trace FILE` on `run` and
//! `check`, [`Scenario::trace_file`](super::Scenario::trace_file) in tests) and its decoder.
//!
//! This module owns the trace format, the writer (an [`EpisodeObserver`], so it records any
//! evaluation) and the reader. Replaying a trace as pictures is
//! [`crate::render::trace`] (`sim-harness render --trace FILE`).
//!
//! # Format (version 2)
//! ```text
//! file    := magic header record*
//! magic   := "KBTRACE" 0x02                  8 bytes; the last byte is the format version
//! header  := postcard(TraceHeader)
//! record  := postcard(Record)                one after another until the end of the file
//! ```
//! [postcard](https://docs.rs/postcard) is self-delimiting: integers are LEB128 varints, `f32`
//! and `f64` little-endian, enums a varint variant index, `Vec`s a varint length then the
//! items, `Option` a 0/1 byte. Decode with `postcard::take_from_bytes` record by record, or
//! with [`Trace::decode`].
//!
//! Each episode is one [`Record::Episode`] (its seed, beacon and the robots at tick 0), one
//! [`Record::Tick`] per kilo_tick (every robot's pose, motor duties, LED and control steps
//! after that tick's physics, and every channel event of the tick) and one
//! [`Record::EpisodeEnd`]. Message endpoints are node indices: robots `0..agents` (firmware id
//! `index + 1`), then the beacon (`agents`); [`NO_RECEIVER`] marks broadcast-level events
//! (`Sent`, `Collided`). A six-robot tick takes about 80 to 110 bytes: a 100-step episode
//! (some 7,700 ticks) is about 0.8 MB.
//!
//! Version 2 added the comm radius, the edge band and whether the beacon is a body to the
//! header, so a trace can be drawn without the image or the configuration. Files of another
//! version are refused with [`TraceError::Version`] (record them again).

use crate::kilobot::eval::{EpisodeObserver, EpisodeReport};
use crate::kilobot::world::EDGE_BAND_UNITS;
use crate::kilobot::{ChannelEvent, ChannelEventKind, World};
use policy_format::TaskKind;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// The trace format version this build writes and reads.
pub const FORMAT_VERSION: u8 = 2;
/// The first 8 bytes of a trace file: `KBTRACE` and the format version.
pub const MAGIC: [u8; 8] = *b"KBTRACE\x02";
/// Largest trace file read (some 250 episodes of 100 steps).
pub const MAX_TRACE_FILE_BYTES: u64 = 1 << 31;
/// The receiver of broadcast-level events (`Sent`, `Collided`).
pub const NO_RECEIVER: u16 = u16::MAX;

/// What a trace is of; written once, before the first record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceHeader {
    /// The task.
    pub task: TaskKind,
    /// Robots per episode.
    pub agents: u16,
    /// Seed of the run (each episode's own seed is in its [`Record::Episode`]).
    pub seed: u64,
    /// Control steps per episode asked for (`u32::MAX` for a tick-limited scenario).
    pub episode_steps: u32,
    /// Whether the arena is a torus (else a walled box).
    pub torus: bool,
    /// Arena side, mm (origin at a corner).
    pub arena_side_mm: f32,
    /// The paper unit in mm.
    pub mm_per_unit: f32,
    /// kilo_ticks per second.
    pub ticks_per_second: f32,
    /// The image's communication radius, mm (the localization bit latches within it of the
    /// beacon).
    pub comm_radius_mm: f32,
    /// The paper's edge band `[lo, hi]` in world units (a robot pair at a distance inside it is
    /// an edge).
    pub edge_band_units: [f32; 2],
    /// Whether the beacon is a body (else a point emitter).
    pub beacon_is_body: bool,
}

/// One robot at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotSample {
    /// Centre x, mm.
    pub x_mm: f32,
    /// Centre y, mm.
    pub y_mm: f32,
    /// Heading, radians counter-clockwise from +x.
    pub heading: f32,
    /// Left motor duty the firmware set.
    pub left: u8,
    /// Right motor duty the firmware set.
    pub right: u8,
    /// LED, kilolib's packed colour byte.
    pub led: u8,
    /// Control steps the firmware has run.
    pub control_steps: u32,
}

/// One channel event: a broadcast attempt or a reception.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Message {
    /// What happened.
    pub kind: ChannelEventKind,
    /// Sending node.
    pub from: u16,
    /// Receiving node, or [`NO_RECEIVER`].
    pub to: u16,
    /// Distance estimate handed to the firmware, mm (0 unless delivered or rejected).
    pub distance_mm: u16,
    /// Whether the channel flipped a bit.
    pub corrupted: bool,
}

/// One record of a trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Record {
    /// An episode starts.
    Episode {
        /// Episode index in the run.
        index: u32,
        /// The episode's seed (its world is `World::new(.., seed)`).
        seed: u64,
        /// Beacon position, mm (localization).
        beacon: Option<[f32; 2]>,
        /// The robots at tick 0.
        robots: Vec<RobotSample>,
    },
    /// One kilo_tick.
    Tick {
        /// The tick that ran.
        tick: u32,
        /// Every robot after the tick's physics.
        robots: Vec<RobotSample>,
        /// The tick's channel events, in the channel's order.
        messages: Vec<Message>,
    },
    /// The episode is over.
    EpisodeEnd {
        /// Ticks simulated.
        ticks: u32,
        /// The paper's return.
        ret: f64,
        /// Whether the tick cap ended it.
        truncated: bool,
        /// Body-pair contacts started.
        collisions: u64,
    },
}

/// Why a trace could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TraceError {
    /// The file does not start with [`MAGIC`].
    BadMagic,
    /// A trace of another format version.
    Version {
        /// The file's version.
        found: u8,
    },
    /// A record (or the header) does not decode; `offset` is where it starts.
    Corrupt {
        /// Byte offset.
        offset: usize,
    },
    /// The file could not be read.
    Io(String),
}

impl core::fmt::Display for TraceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TraceError::BadMagic => write!(f, "not a Kilobot trace (bad magic)"),
            TraceError::Version { found } => write!(
                f,
                "trace format version {found} is not supported (this build reads version \
                 {FORMAT_VERSION}): record the run again with --trace"
            ),
            TraceError::Corrupt { offset } => write!(f, "corrupt trace record at byte {offset}"),
            TraceError::Io(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for TraceError {}

/// A decoded trace.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// What it is of.
    pub header: TraceHeader,
    /// The records, in file order.
    pub records: Vec<Record>,
}

impl Trace {
    /// Decodes a whole trace file's bytes.
    pub fn decode(bytes: &[u8]) -> Result<Trace, TraceError> {
        let rest = match bytes.strip_prefix(&MAGIC[..7]) {
            Some([v, rest @ ..]) if *v == FORMAT_VERSION => rest,
            Some([v, ..]) => return Err(TraceError::Version { found: *v }),
            _ => return Err(TraceError::BadMagic),
        };
        let corrupt = |rest: &[u8]| TraceError::Corrupt {
            offset: bytes.len() - rest.len(),
        };
        let (header, mut rest) =
            postcard::take_from_bytes::<TraceHeader>(rest).map_err(|_| corrupt(rest))?;
        let mut records = Vec::new();
        while !rest.is_empty() {
            let (record, next) =
                postcard::take_from_bytes::<Record>(rest).map_err(|_| corrupt(rest))?;
            records.push(record);
            rest = next;
        }
        Ok(Trace { header, records })
    }

    /// Reads and decodes a trace file (a regular file: a FIFO or device is refused without
    /// being opened).
    pub fn read(path: &Path) -> Result<Trace, TraceError> {
        let bytes = policy_files::io::read_input(path, MAX_TRACE_FILE_BYTES)
            .map_err(|e| TraceError::Io(format!("cannot read {e}")))?;
        Trace::decode(&bytes)
    }

    /// Each episode's records: its [`Record::Episode`] first, then its ticks and (unless the
    /// run was cut short) its [`Record::EpisodeEnd`]. Records before the first episode are
    /// left out.
    pub fn episodes(&self) -> Vec<&[Record]> {
        let starts: Vec<usize> = (0..self.records.len())
            .filter(|&i| matches!(self.records[i], Record::Episode { .. }))
            .collect();
        let ends = starts.iter().skip(1).copied().chain([self.records.len()]);
        starts
            .iter()
            .zip(ends)
            .map(|(&a, b)| &self.records[a..b])
            .collect()
    }

    /// The tick records, in order.
    pub fn ticks(&self) -> impl Iterator<Item = (u32, &[RobotSample], &[Message])> {
        self.records.iter().filter_map(|r| match r {
            Record::Tick {
                tick,
                robots,
                messages,
            } => Some((*tick, robots.as_slice(), messages.as_slice())),
            _ => None,
        })
    }

    /// Channel events of `kind` over the whole trace.
    pub fn count_messages(&self, kind: ChannelEventKind) -> usize {
        self.ticks()
            .flat_map(|(_, _, m)| m)
            .filter(|m| m.kind == kind)
            .count()
    }
}

fn samples(world: &World) -> Vec<RobotSample> {
    world
        .robots()
        .iter()
        .map(|r| RobotSample {
            x_mm: r.pose.pos.x as f32,
            y_mm: r.pose.pos.y as f32,
            heading: r.pose.heading as f32,
            left: r.firmware.hal.left,
            right: r.firmware.hal.right,
            led: r.firmware.hal.led.packed(),
            control_steps: r.firmware.controller.control_steps(),
        })
        .collect()
}

fn message(e: &ChannelEvent) -> Message {
    Message {
        kind: e.kind,
        from: e.from as u16,
        to: e.to.map_or(NO_RECEIVER, |t| t as u16),
        distance_mm: e.distance_mm,
        corrupted: e.corrupted,
    }
}

/// Writes a trace as episodes run; the first I/O error stops writing and is kept for
/// [`finish`](Self::finish).
pub struct TraceWriter<W: Write> {
    out: W,
    seed: u64,
    episode_steps: u32,
    header_written: bool,
    events: Vec<ChannelEvent>,
    bytes: u64,
    error: Option<std::io::Error>,
}

impl TraceWriter<std::io::BufWriter<std::fs::File>> {
    /// A writer to a new file at `path`.
    pub fn create(path: &Path, seed: u64, episode_steps: u32) -> std::io::Result<Self> {
        let file = std::fs::File::create(path)?;
        Ok(TraceWriter::new(
            std::io::BufWriter::new(file),
            seed,
            episode_steps,
        ))
    }
}

impl<W: Write> TraceWriter<W> {
    /// A writer to `out` for a run seeded `seed` of `episode_steps` steps per episode. The
    /// header goes out with the first episode (it needs the world's arena and units).
    pub fn new(out: W, seed: u64, episode_steps: u32) -> Self {
        TraceWriter {
            out,
            seed,
            episode_steps,
            header_written: false,
            events: Vec::new(),
            bytes: 0,
            error: None,
        }
    }

    fn put<T: Serialize>(&mut self, value: &T) {
        if self.error.is_some() {
            return;
        }
        let result = postcard::to_stdvec(value)
            .map_err(std::io::Error::other)
            .and_then(|b| self.out.write_all(&b).map(|()| b.len()));
        match result {
            Ok(n) => self.bytes += n as u64,
            Err(e) => self.error = Some(e),
        }
    }

    /// Flushes and returns the bytes written, or the first error.
    pub fn finish(self) -> std::io::Result<u64> {
        self.finish_into().map(|(n, _)| n)
    }

    /// [`finish`](Self::finish), giving the writer back too (a staged output to commit).
    pub fn finish_into(mut self) -> std::io::Result<(u64, W)> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()?;
        Ok((self.bytes, self.out))
    }
}

impl<W: Write> EpisodeObserver for TraceWriter<W> {
    fn start(&mut self, episode: usize, seed: u64, world: &mut World) {
        if !self.header_written {
            self.header_written = true;
            let header = TraceHeader {
                task: world.task(),
                agents: world.robots().len() as u16,
                seed: self.seed,
                episode_steps: self.episode_steps,
                torus: world.arena().boundary == crate::kilobot::Boundary::Torus,
                arena_side_mm: world.arena().side_mm as f32,
                mm_per_unit: world.units().mm_per_unit as f32,
                ticks_per_second: crate::kilobot::TICKS_PER_SECOND as f32,
                comm_radius_mm: world.comm_radius_mm() as f32,
                edge_band_units: [EDGE_BAND_UNITS.0 as f32, EDGE_BAND_UNITS.1 as f32],
                beacon_is_body: world.config().beacon.is_body,
            };
            if let Err(e) = self.out.write_all(&MAGIC) {
                self.error = Some(e);
            }
            self.bytes += MAGIC.len() as u64;
            self.put(&header);
        }
        world.channel_mut().record_events(true);
        let record = Record::Episode {
            index: episode as u32,
            seed,
            beacon: world.beacon().map(|b| [b.pos.x as f32, b.pos.y as f32]),
            robots: samples(world),
        };
        self.put(&record);
    }

    fn tick(&mut self, world: &mut World) {
        self.events.clear();
        world.channel_mut().take_events(&mut self.events);
        let record = Record::Tick {
            tick: world.now().wrapping_sub(1),
            robots: samples(world),
            messages: self.events.iter().map(message).collect(),
        };
        self.put(&record);
    }

    fn end(&mut self, report: &EpisodeReport) {
        let record = Record::EpisodeEnd {
            ticks: report.ticks,
            ret: report.ret,
            truncated: report.truncated,
            collisions: report.collisions,
        };
        self.put(&record);
    }
}
