//! The replay memory of guided DDPG: transitions `(s, h, a, r, s', h')` for a swarm, stored
//! without copying histories.
//!
//! Environments are stepped in lockstep, so the memory is a ring of *slots*, one per world
//! step, each holding for every environment the global state `s_t`, every agent's newest
//! frame (int8, as the robot computes it), the joint action `a_t` and the reward `r_t`. An
//! agent's history `h_t` is the frames of slots `t-η+1 ..= t` of the same episode (zeros
//! before the episode started), and `(s', h')` is simply slot `t+1`. A transition therefore
//! costs one state, one frame per agent and one action per agent: 500,000 transitions of 8
//! graph agents take about 220 MB instead of the 3.9 GB that stored f32 histories would.

use crate::ddpg::Batch;
use rand_core::RngCore;

/// Longest history (frames) a replay memory serves.
pub const MAX_HISTORY: usize = 64;

/// Sizes of everything a slot holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplayShape {
    /// Environments stepped in lockstep.
    pub envs: usize,
    /// Agents per environment.
    pub agents: usize,
    /// Global state size per environment.
    pub state_dim: usize,
    /// Frame length (int8 elements).
    pub frame_len: usize,
    /// History length η in frames.
    pub history: usize,
}

impl ReplayShape {
    /// Actor input size: η frames.
    pub fn history_dim(&self) -> usize {
        self.frame_len * self.history
    }

    /// Bytes one stored transition costs.
    pub fn bytes_per_transition(&self) -> usize {
        self.state_dim * 4 + self.agents * (self.frame_len + 2 * 4) + 4 + 8
    }
}

/// Ring of lockstep slots. Invariants: `episode[k]`/`time[k]` describe what slot `k` holds
/// (`u32::MAX` = never written); arrays are sized `capacity × per-slot size`.
pub struct Replay {
    shape: ReplayShape,
    capacity: usize,
    states: Vec<f32>,
    frames: Vec<i8>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    episode: Vec<u32>,
    time: Vec<u32>,
    head: usize,
    written: usize,
    /// Real value of one int8 step of each history element.
    scales: Vec<f32>,
}

impl Replay {
    /// A memory for at least `transitions` transitions (rounded up to whole slots).
    /// `frame_scales` gives the real value of one step of each frame element.
    ///
    /// # Panics
    /// If `shape.history` exceeds [`MAX_HISTORY`].
    pub fn new(shape: ReplayShape, transitions: usize, frame_scales: &[f32]) -> Self {
        assert!(
            shape.history <= MAX_HISTORY,
            "history longer than {MAX_HISTORY}"
        );
        let capacity = transitions.div_ceil(shape.envs).max(2);
        let e = shape.envs;
        let scales = (0..shape.history_dim())
            .map(|j| {
                frame_scales
                    .get(j % shape.frame_len)
                    .copied()
                    .unwrap_or(0.0)
            })
            .collect();
        Replay {
            shape,
            capacity,
            states: vec![0.0; capacity * e * shape.state_dim],
            frames: vec![0; capacity * e * shape.agents * shape.frame_len],
            actions: vec![0.0; capacity * e * shape.agents * 2],
            rewards: vec![0.0; capacity * e],
            episode: vec![u32::MAX; capacity],
            time: vec![u32::MAX; capacity],
            head: 0,
            written: 0,
            scales,
        }
    }

    /// The shape this memory was built for.
    pub fn shape(&self) -> &ReplayShape {
        &self.shape
    }

    /// Slots held.
    pub fn capacity_slots(&self) -> usize {
        self.capacity
    }

    /// Bytes of the stored arrays.
    pub fn bytes(&self) -> usize {
        self.states.len() * 4 + self.frames.len() + self.actions.len() * 4 + self.rewards.len() * 4
    }

    /// Transitions that can be sampled now (approximately: slots with a successor × envs).
    pub fn len(&self) -> usize {
        self.written.min(self.capacity).saturating_sub(1) * self.shape.envs
    }

    /// True before two slots of one episode exist.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Stores world step `time` of batch-episode `episode`: `states [E×S]`, `frames [E×M×F]`
    /// (each agent's newest frame), `actions [E×M×2]` taken from this state and `rewards [E]`
    /// received for them (for the final state of an episode pass zeros).
    pub fn push(
        &mut self,
        episode: u32,
        time: u32,
        states: &[f32],
        frames: &[i8],
        actions: &[f32],
        rewards: &[f32],
    ) {
        let k = self.head;
        let sh = self.shape;
        let (e, m) = (sh.envs, sh.agents);
        copy_row(&mut self.states, k, e * sh.state_dim, states);
        copy_row(&mut self.frames, k, e * m * sh.frame_len, frames);
        copy_row(&mut self.actions, k, e * m * 2, actions);
        copy_row(&mut self.rewards, k, e, rewards);
        self.episode[k] = episode;
        self.time[k] = time;
        self.head = (k + 1) % self.capacity;
        self.written += 1;
    }

    /// Slot `back` steps before slot `k`, if it belongs to the same episode.
    fn earlier(&self, k: usize, back: usize) -> Option<usize> {
        if back > self.time[k] as usize {
            return None;
        }
        let j = (k + self.capacity - back % self.capacity) % self.capacity;
        (self.episode[j] == self.episode[k]
            && self.time[j] as usize + back == self.time[k] as usize)
            .then_some(j)
    }

    /// The slots holding the η frames of the history at slot `k` (oldest first; `None` before
    /// the episode started).
    fn history_slots(&self, k: usize) -> [Option<usize>; MAX_HISTORY] {
        let mut slots = [None; MAX_HISTORY];
        let eta = self.shape.history;
        for (slot, out) in slots.iter_mut().enumerate().take(eta) {
            *out = self.earlier(k, eta - 1 - slot);
        }
        slots
    }

    /// Writes agent `agent`'s dequantized history from `slots` (see
    /// [`Replay::history_slots`]) for env `env` into `out`.
    fn history_into(&self, slots: &[Option<usize>], env: usize, agent: usize, out: &mut [f32]) {
        let sh = &self.shape;
        let f = sh.frame_len;
        for (slot, (dst, scales)) in out
            .chunks_exact_mut(f)
            .zip(self.scales.chunks_exact(f))
            .enumerate()
            .take(sh.history)
        {
            match slots[slot] {
                Some(j) => {
                    let at = ((j * sh.envs + env) * sh.agents + agent) * f;
                    for ((d, &q), &s) in dst.iter_mut().zip(&self.frames[at..at + f]).zip(scales) {
                        *d = q as f32 * s;
                    }
                }
                None => dst.fill(0.0),
            }
        }
    }

    /// Whether slot `k` has a successor in the same episode (a complete transition).
    fn has_successor(&self, k: usize) -> bool {
        if self.episode[k] == u32::MAX {
            return false;
        }
        let next = (k + 1) % self.capacity;
        next != self.head
            && self.episode[next] == self.episode[k]
            && self.time[next] == self.time[k] + 1
    }

    /// Draws `batch` transitions uniformly into the learner's batch `out` (resized to fit);
    /// `false` if there is nothing to draw. `done` stays 0: episodes end only by the time
    /// limit, which is not a property of the state, so the critic bootstraps through the end.
    pub fn sample(&self, batch: usize, rng: &mut impl RngCore, out: &mut Batch) -> bool {
        if self.is_empty() {
            return false;
        }
        let sh = self.shape;
        let (s_dim, m, h_dim) = (sh.state_dim, sh.agents, sh.history_dim());
        out.s.resize(batch * s_dim, 0.0);
        out.s2.resize(batch * s_dim, 0.0);
        out.h.resize(batch * m * h_dim, 0.0);
        out.h2.resize(batch * m * h_dim, 0.0);
        out.a.resize(batch * m * 2, 0.0);
        out.r.resize(batch, 0.0);
        out.done.clear();
        out.done.resize(batch, 0.0);
        let filled = self.written.min(self.capacity);
        for b in 0..batch {
            // Rejection sampling: almost every slot has a successor.
            let (k, env) = loop {
                let k = (rng.next_u64() % filled as u64) as usize;
                if self.has_successor(k) {
                    break (k, (rng.next_u64() % sh.envs as u64) as usize);
                }
            };
            let k2 = (k + 1) % self.capacity;
            let copy = |dst: &mut [f32], buf: &[f32], slot: usize, width: usize| {
                let at = (slot * sh.envs + env) * width;
                dst.copy_from_slice(&buf[at..at + width]);
            };
            copy(
                &mut out.s[b * s_dim..(b + 1) * s_dim],
                &self.states,
                k,
                s_dim,
            );
            copy(
                &mut out.s2[b * s_dim..(b + 1) * s_dim],
                &self.states,
                k2,
                s_dim,
            );
            copy(
                &mut out.a[b * m * 2..(b + 1) * m * 2],
                &self.actions,
                k,
                m * 2,
            );
            out.r[b] = self.rewards[k * sh.envs + env];
            let (slots, slots2) = (self.history_slots(k), self.history_slots(k2));
            for i in 0..m {
                let at = (b * m + i) * h_dim;
                self.history_into(&slots, env, i, &mut out.h[at..at + h_dim]);
                self.history_into(&slots2, env, i, &mut out.h2[at..at + h_dim]);
            }
        }
        true
    }
}

/// A replay memory's contents, for saving and restoring it whole (checkpoints).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayContents {
    /// `[slots × E × S]` global states.
    pub states: Vec<f32>,
    /// `[slots × E × M × F]` newest frames.
    pub frames: Vec<i8>,
    /// `[slots × E × M × 2]` joint actions.
    pub actions: Vec<f32>,
    /// `[slots × E]` rewards.
    pub rewards: Vec<f32>,
    /// `[slots]` batch-episode of each slot (`u32::MAX`: never written).
    pub episode: Vec<u32>,
    /// `[slots]` step within the episode.
    pub time: Vec<u32>,
    /// Next slot to write.
    pub head: usize,
    /// Slots written in all.
    pub written: usize,
}

impl Replay {
    /// A copy of everything stored (only the slots written so far, so a young memory saves
    /// small).
    pub fn contents(&self) -> ReplayContents {
        let slots = self.written.min(self.capacity);
        let (e, sh) = (self.shape.envs, self.shape);
        ReplayContents {
            states: self.states[..slots * e * sh.state_dim].to_vec(),
            frames: self.frames[..slots * e * sh.agents * sh.frame_len].to_vec(),
            actions: self.actions[..slots * e * sh.agents * 2].to_vec(),
            rewards: self.rewards[..slots * e].to_vec(),
            episode: self.episode[..slots].to_vec(),
            time: self.time[..slots].to_vec(),
            head: self.head,
            written: self.written,
        }
    }

    /// Replaces everything stored with `contents`, saved by [`Replay::contents`] from a memory
    /// of the same shape and capacity.
    pub fn restore(&mut self, contents: ReplayContents) -> Result<(), String> {
        let c = &contents;
        let (e, sh) = (self.shape.envs, self.shape);
        let slots = c.written.min(self.capacity);
        let same = c.states.len() == slots * e * sh.state_dim
            && c.frames.len() == slots * e * sh.agents * sh.frame_len
            && c.actions.len() == slots * e * sh.agents * 2
            && c.rewards.len() == slots * e
            && c.episode.len() == slots
            && c.time.len() == slots
            && c.head < self.capacity
            && (c.written >= self.capacity || c.head == c.written);
        if !same {
            return Err("saved replay memory has a different shape".into());
        }
        let put = |dst: &mut Vec<f32>, src: &[f32]| {
            dst.fill(0.0);
            dst[..src.len()].copy_from_slice(src);
        };
        put(&mut self.states, &c.states);
        put(&mut self.actions, &c.actions);
        put(&mut self.rewards, &c.rewards);
        self.frames.fill(0);
        self.frames[..c.frames.len()].copy_from_slice(&c.frames);
        self.episode.fill(u32::MAX);
        self.episode[..slots].copy_from_slice(&c.episode);
        self.time.fill(u32::MAX);
        self.time[..slots].copy_from_slice(&c.time);
        self.head = c.head;
        self.written = c.written;
        Ok(())
    }
}

fn copy_row<T: Copy + Default>(buf: &mut [T], slot: usize, width: usize, src: &[T]) {
    let dst = &mut buf[slot * width..(slot + 1) * width];
    let n = src.len().min(width);
    dst[..n].copy_from_slice(&src[..n]);
    dst[n..].fill(T::default());
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_xoshiro::rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn shape() -> ReplayShape {
        ReplayShape {
            envs: 2,
            agents: 2,
            state_dim: 1,
            frame_len: 1,
            history: 3,
        }
    }

    /// Frame value encodes (episode, time, env, agent) so histories can be checked exactly.
    fn frame(ep: u32, t: u32, env: usize, agent: usize) -> i8 {
        (ep * 40 + t * 4 + env as u32 * 2 + agent as u32 + 1) as i8
    }

    fn fill(replay: &mut Replay, ep: u32, steps: u32) {
        for t in 0..=steps {
            let states = [
                t as f32 + 100.0 * ep as f32,
                -(1.0 + t as f32 + 100.0 * ep as f32),
            ];
            let frames: Vec<i8> = (0..2)
                .flat_map(|e| (0..2).map(move |a| frame(ep, t, e, a)))
                .collect();
            let actions = [t as f32; 8];
            let rewards = [t as f32, 10.0 + t as f32];
            replay.push(ep, t, &states, &frames, &actions, &rewards);
        }
    }

    #[test]
    fn histories_and_successors_come_from_the_same_episode() {
        let mut replay = Replay::new(shape(), 2 * 50, &[1.0]);
        fill(&mut replay, 0, 4);
        fill(&mut replay, 1, 4);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut out = Batch::default();
        for _ in 0..200 {
            assert!(replay.sample(4, &mut rng, &mut out));
            for b in 0..4 {
                let s = out.s[b];
                let (env, code) = if s >= 0.0 { (0, s) } else { (1, -s - 1.0) };
                let ep = (code / 100.0).floor() as u32;
                let t = (code - 100.0 * ep as f32) as u32;
                let next = if env == 0 { s + 1.0 } else { s - 1.0 };
                assert_eq!(out.s2[b], next, "s' is the next step");
                assert_eq!(out.r[b], t as f32 + 10.0 * env as f32);
                for agent in 0..2 {
                    let h = &out.h[(b * 2 + agent) * 3..(b * 2 + agent + 1) * 3];
                    let h2 = &out.h2[(b * 2 + agent) * 3..(b * 2 + agent + 1) * 3];
                    for slot in 0..3u32 {
                        let back = 2 - slot;
                        let want = if back <= t {
                            frame(ep, t - back, env, agent) as f32
                        } else {
                            0.0
                        };
                        assert_eq!(h[slot as usize], want);
                        let want2 = if back <= t + 1 {
                            frame(ep, t + 1 - back, env, agent) as f32
                        } else {
                            0.0
                        };
                        assert_eq!(h2[slot as usize], want2);
                    }
                }
            }
        }
    }

    #[test]
    fn the_final_state_of_an_episode_is_never_a_start() {
        let mut replay = Replay::new(shape(), 2 * 50, &[1.0]);
        fill(&mut replay, 0, 2);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut out = Batch::default();
        for _ in 0..100 {
            replay.sample(8, &mut rng, &mut out);
            for b in 0..8 {
                assert!(out.r[b] == 0.0 || out.r[b] == 1.0 || out.r[b] >= 10.0);
                assert!(
                    out.r[b] != 2.0 && out.r[b] != 12.0,
                    "sampled the terminal slot"
                );
            }
        }
    }

    #[test]
    fn overwritten_slots_break_transitions_cleanly() {
        // Capacity 3 slots: after 5 pushes only the newest 3 remain, and the slot before the
        // head has no successor.
        let mut replay = Replay::new(shape(), 6, &[1.0]);
        fill(&mut replay, 0, 4);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let mut out = Batch::default();
        for _ in 0..50 {
            replay.sample(4, &mut rng, &mut out);
            for b in 0..4 {
                assert!(
                    [2.0, 3.0, 12.0, 13.0].contains(&out.r[b]),
                    "r = {}",
                    out.r[b]
                );
            }
        }
    }

    #[test]
    fn size_is_as_documented() {
        let sh = ReplayShape {
            envs: 16,
            agents: 8,
            state_dim: 48,
            frame_len: 23,
            history: 10,
        };
        let mb = sh.bytes_per_transition() * 500_000 / 1_000_000;
        assert!((200..240).contains(&mb), "{mb} MB");
    }
}
