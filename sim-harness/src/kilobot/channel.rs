//! The IR channel: who broadcasts when, who hears it, what distance they estimate, and what
//! gets lost or corrupted on the way. The model and its defaults are documented on
//! [`ChannelConfig`].
//!
//! The channel knows emitters only as [`Node`]s (position, current message, whether it
//! receives); the world hands each reception to the receiving firmware and reports back
//! whether the firmware accepted it. Draws happen in a fixed order (emitters by index, then
//! receivers by index) from one generator, so a seed fixes everything.

use super::arena::{Arena, Point};
use super::config::{ChannelConfig, BODY_DIAMETER_MM};
use super::neighbors::{AllPairs, Candidates};
use crate::rng::{normal_f32, unit_f32, RngCore, WorldRng};
use firmware::message::{KiloMessage, MESSAGE_LEN};
use serde::Serialize;

/// Contender counts `k` tallied separately; larger `k` are tallied with the last one.
pub const CONTENTION_BUCKETS: usize = 8;

/// One emitter or receiver as the channel sees it in a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    /// Centre, mm.
    pub pos: Point,
    /// The message it broadcasts (kilolib's `message_tx`).
    pub message: KiloMessage,
    /// Whether it listens (robots do, the beacon does not).
    pub receives: bool,
}

/// One message arriving at a receiver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reception {
    /// Index of the sending node.
    pub from: usize,
    /// Index of the receiving node.
    pub to: usize,
    /// The 12 bytes as received (possibly with one bit flipped).
    pub message: KiloMessage,
    /// The distance estimate handed to `message_rx`, mm (kilolib's `estimate_distance`).
    pub distance_mm: u16,
    /// True centre-to-centre distance, mm.
    pub true_distance_mm: f64,
    /// Whether the channel flipped a bit.
    pub corrupted: bool,
}

/// Message counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ChannelStats {
    /// Broadcast attempts.
    pub attempts: u64,
    /// Attempts that lost contention (retried later).
    pub collided: u64,
    /// Broadcasts that went out.
    pub sent: u64,
    /// Receivers within range of a broadcast.
    pub receptions: u64,
    /// Receptions dropped by the channel (`loss_probability`).
    pub lost: u64,
    /// Receptions handed over with a flipped bit.
    pub corrupted: u64,
    /// Receptions the firmware accepted.
    pub delivered: u64,
    /// Receptions the firmware rejected (bad CRC or foreign type).
    pub rejected: u64,
    /// Attempts by number of other attempting senders in range (`k`, last bucket `k >= 7`).
    pub attempts_by_contenders: [u64; CONTENTION_BUCKETS],
    /// Successful attempts by `k`.
    pub sent_by_contenders: [u64; CONTENTION_BUCKETS],
}

impl ChannelStats {
    /// Adds `other` into `self`.
    pub fn add(&mut self, other: &ChannelStats) {
        self.attempts += other.attempts;
        self.collided += other.collided;
        self.sent += other.sent;
        self.receptions += other.receptions;
        self.lost += other.lost;
        self.corrupted += other.corrupted;
        self.delivered += other.delivered;
        self.rejected += other.rejected;
        for k in 0..CONTENTION_BUCKETS {
            self.attempts_by_contenders[k] += other.attempts_by_contenders[k];
            self.sent_by_contenders[k] += other.sent_by_contenders[k];
        }
    }
}

/// What happened to one broadcast attempt or one reception.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum ChannelEventKind {
    /// The attempt lost contention (the sender retries later).
    Collided,
    /// The broadcast went out.
    Sent,
    /// A receiver in range dropped it.
    Lost,
    /// The receiver's firmware accepted it.
    Delivered,
    /// The receiver's firmware rejected it (bad CRC or foreign type).
    Rejected,
}

/// One entry of the channel's event log ([`Channel::record_events`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelEvent {
    /// What happened.
    pub kind: ChannelEventKind,
    /// Sending node (robots by index, then the beacon).
    pub from: usize,
    /// Receiving node; `None` for `Collided` and `Sent`.
    pub to: Option<usize>,
    /// Distance estimate handed to the firmware, mm (0 for `Collided`, `Sent`, `Lost`).
    pub distance_mm: u16,
    /// Whether the channel flipped a bit (`Delivered` or `Rejected` only).
    pub corrupted: bool,
}

/// The channel's state: each emitter's next attempt, each receiver's distance gain.
#[derive(Debug, Clone)]
pub struct Channel {
    config: ChannelConfig,
    next_tx: Vec<u32>,
    alpha: Vec<f64>,
    rng: WorldRng,
    stats: ChannelStats,
    attempting: Vec<bool>,
    events: Option<Vec<ChannelEvent>>,
}

impl Channel {
    /// A channel for `nodes` emitters with random tx phases in `0..tx_period_ticks` and
    /// per-receiver distance gains, all drawn from `rng`.
    pub fn new(config: ChannelConfig, nodes: usize, mut rng: WorldRng) -> Self {
        let period = config.tx_period_ticks.max(1);
        let next_tx = (0..nodes).map(|_| rng.next_u32() % period).collect();
        let d = config.distance;
        let alpha = (0..nodes)
            .map(|_| d.alpha + d.alpha_spread * normal_f32(&mut rng) as f64)
            .collect();
        Channel {
            config,
            next_tx,
            alpha,
            rng,
            stats: ChannelStats::default(),
            attempting: vec![false; nodes],
            events: None,
        }
    }

    /// Starts (or stops) logging every attempt and reception as a [`ChannelEvent`]; off by
    /// default. Logging draws nothing, so it does not change a seeded run.
    pub fn record_events(&mut self, on: bool) {
        self.events = on.then(Vec::new);
    }

    /// Moves the events logged since the last call into `out` (nothing when logging is off).
    pub fn take_events(&mut self, out: &mut Vec<ChannelEvent>) {
        if let Some(events) = &mut self.events {
            out.append(events);
        }
    }

    fn log(&mut self, kind: ChannelEventKind, from: usize, to: Option<usize>, d: u16, c: bool) {
        if let Some(events) = &mut self.events {
            events.push(ChannelEvent {
                kind,
                from,
                to,
                distance_mm: d,
                corrupted: c,
            });
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ChannelConfig {
        &self.config
    }

    /// Counters so far.
    pub fn stats(&self) -> &ChannelStats {
        &self.stats
    }

    /// The tick at which node `i` next attempts a broadcast.
    pub fn next_attempt(&self, i: usize) -> Option<u32> {
        self.next_tx.get(i).copied()
    }

    /// Sets node `i`'s next attempt (tests: synchronised senders).
    pub fn set_next_attempt(&mut self, i: usize, tick: u32) {
        if let Some(t) = self.next_tx.get_mut(i) {
            *t = tick;
        }
    }

    /// Runs tick `now`: contention among due emitters, then delivery of each successful
    /// broadcast to the receivers in range. `deliver` hands a reception to its receiver and
    /// returns whether the receiver accepted it. Considers every pair of nodes; the world uses
    /// [`tick_among`](Self::tick_among) with its spatial index.
    pub fn tick(
        &mut self,
        now: u32,
        arena: &Arena,
        nodes: &[Node],
        deliver: impl FnMut(&Reception) -> bool,
    ) {
        self.tick_among(now, arena, nodes, &AllPairs::new(nodes.len()), deliver)
    }

    /// [`tick`](Self::tick) visiting only `candidates` (which must hold every node within
    /// `range_mm` of each node, ascending): the same draws in the same order, so the same
    /// outcome as all pairs.
    pub fn tick_among(
        &mut self,
        now: u32,
        arena: &Arena,
        nodes: &[Node],
        candidates: &impl Candidates,
        mut deliver: impl FnMut(&Reception) -> bool,
    ) {
        let n = nodes.len().min(self.next_tx.len());
        let range = self.config.range_mm;
        for i in 0..n {
            self.attempting[i] = now >= self.next_tx[i];
        }
        for i in 0..n {
            if !self.attempting[i] {
                continue;
            }
            let near = candidates.of(i);
            let k = near
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| {
                    j != i
                        && j < n
                        && self.attempting[j]
                        && arena.distance(nodes[i].pos, nodes[j].pos) <= range
                })
                .count();
            let bucket = k.min(CONTENTION_BUCKETS - 1);
            self.stats.attempts += 1;
            self.stats.attempts_by_contenders[bucket] += 1;
            let wins = !self.config.contention
                || k == 0
                || self.rng.next_u64().is_multiple_of(k as u64 + 1);
            if !wins {
                self.stats.collided += 1;
                self.log(ChannelEventKind::Collided, i, None, 0, false);
                self.next_tx[i] = now + self.config.retry_ticks.max(1);
                continue;
            }
            self.stats.sent += 1;
            self.stats.sent_by_contenders[bucket] += 1;
            self.log(ChannelEventKind::Sent, i, None, 0, false);
            self.next_tx[i] = now + self.config.tx_period_ticks.max(1);
            for &j in near {
                let j = j as usize;
                if j == i || j >= n || !nodes[j].receives {
                    continue;
                }
                let d = arena.distance(nodes[i].pos, nodes[j].pos);
                if d > range {
                    continue;
                }
                self.receive(i, j, d, nodes[i].message, &mut deliver);
            }
        }
    }

    fn receive(
        &mut self,
        i: usize,
        j: usize,
        d: f64,
        mut message: KiloMessage,
        deliver: &mut impl FnMut(&Reception) -> bool,
    ) {
        self.stats.receptions += 1;
        if self.draw(self.config.loss_probability) {
            self.stats.lost += 1;
            self.log(ChannelEventKind::Lost, i, Some(j), 0, false);
            return;
        }
        let distance_mm = self.estimate(j, d);
        let corrupted = self.draw(self.config.corruption_probability);
        if corrupted {
            let bit = (self.rng.next_u32() % (MESSAGE_LEN as u32 * 8)) as usize;
            message.0[bit / 8] ^= 1 << (bit % 8);
            self.stats.corrupted += 1;
        }
        let rx = Reception {
            from: i,
            to: j,
            message,
            distance_mm,
            true_distance_mm: d,
            corrupted,
        };
        let kind = if deliver(&rx) {
            self.stats.delivered += 1;
            ChannelEventKind::Delivered
        } else {
            self.stats.rejected += 1;
            ChannelEventKind::Rejected
        };
        self.log(kind, i, Some(j), distance_mm, corrupted);
    }

    /// True with probability `p` (no draw when `p` is 0 or 1, so an ideal channel does not
    /// consume randomness).
    fn draw(&mut self, p: f64) -> bool {
        if p <= 0.0 {
            false
        } else if p >= 1.0 {
            true
        } else {
            (unit_f32(&mut self.rng) as f64) < p
        }
    }

    /// Receiver `to`'s estimate of true distance `d` (mm): Kilombo's
    /// `α(d − 2r) + 2r + N(0, σ(d))`, rounded, clamped to `0..=255`.
    pub fn estimate(&mut self, to: usize, d: f64) -> u16 {
        let cfg = self.config.distance;
        let alpha = self.alpha.get(to).copied().unwrap_or(cfg.alpha);
        let body = BODY_DIAMETER_MM;
        let span = (self.config.range_mm - body).max(1e-9);
        let t = ((d - body) / span).clamp(0.0, 1.0);
        let f = cfg.sigma_contact_fraction;
        let sigma = cfg.sigma_mm * (f + (1.0 - f) * t);
        let noise = if sigma > 0.0 {
            sigma * normal_f32(&mut self.rng) as f64
        } else {
            0.0
        };
        let est = alpha * (d - body) + body + noise;
        est.round().clamp(0.0, 255.0) as u16
    }
}
