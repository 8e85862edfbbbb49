//! One environment of the paper world: agent state as structure-of-arrays, the step (clip,
//! move, wrap), the observation pass (target, neighbours, histogram, frame, history) and the
//! reward. Everything per step runs in preallocated buffers.

use super::cells::CellGrid;
use super::robot_model::{self, AgentTraits};
use super::torus::{wrap_angle, Torus};
use super::{NeighbourSearch, TaskKind, WorldSpec, CELL_LIST_MIN_AGENTS, HISTORY_CAP};
use crate::rng::{stream, unit_f32, WorldRng};
use core::f32::consts::PI;
use firmware::frame::{build_frame, TargetSense};
use firmware::histogram::{units_to_q8, HistogramSpec};
use firmware::history::History;
use firmware::ActionQ;

/// Read-only parameters shared by every environment of a batch.
#[derive(Debug, Clone)]
pub(crate) struct Params {
    pub spec: WorldSpec,
    pub torus: Torus,
    /// Side of the square agents start in (the torus side, or the open arena's start square).
    pub start_side: f32,
    pub hist: HistogramSpec,
    pub radius_q8: u16,
    /// Squared distance beyond which nobody can be in range (a cheap pre-test before sqrt).
    pub cull2: f32,
    /// Squared distance beyond which a pair matters for nothing (range or edge band).
    pub reach2: f32,
    /// Edge band, squared.
    pub lo2: f32,
    pub hi2: f32,
    /// Use the cell list.
    pub use_cells: bool,
    /// Cell side lower bound (the reach).
    pub reach: f32,
    /// `feature_scale` for every element of the actor input.
    pub scales: Vec<f32>,
}

impl Params {
    pub fn new(spec: WorldSpec) -> anyhow::Result<Self> {
        spec.validate()?;
        let radius_q8 = spec.obs.comm_radius_q8;
        // units_to_q8(d) <= radius_q8 needs d * 256 + 0.5 < radius_q8 + 1.
        let cull = (radius_q8 as f32 + 1.0) / 256.0;
        let (lo, hi) = spec.edge_band;
        // Edges are counted in both tasks (a metric for localization).
        let reach = cull.max(hi);
        let use_cells = match spec.search {
            NeighbourSearch::AllPairs => false,
            NeighbourSearch::CellList => true,
            NeighbourSearch::Auto => spec.agents >= CELL_LIST_MIN_AGENTS,
        } && CellGrid::cells_for(spec.side, reach).is_some()
            && !spec.robot.open_arena
            // The robot model measures every pair itself.
            && !spec.robot.alters_observation();
        let open = spec.robot.open_arena;
        let scales = (0..spec.obs.input_len())
            .map(|j| spec.obs.feature_scale(j, &spec.action))
            .collect();
        Ok(Params {
            spec,
            torus: Torus::new(if open {
                robot_model::OPEN_PLANE_SIDE
            } else {
                spec.side
            }),
            start_side: spec.start_square.unwrap_or(if open {
                robot_model::open_start_side(spec.agents)
            } else {
                spec.side
            }),
            hist: HistogramSpec::new(&spec.obs),
            radius_q8,
            cull2: cull * cull,
            reach2: reach * reach,
            lo2: lo * lo,
            hi2: hi * hi,
            use_cells,
            reach,
            scales,
        })
    }

    fn localization(&self) -> bool {
        self.spec.task == TaskKind::Localization
    }

    /// The critic's two numbers for coordinate `v`: circle coordinates on the torus, squashed
    /// ones in the open arena (module docs of [`robot_model`]).
    fn coord(&self, v: f32) -> [f32; 2] {
        if self.spec.robot.open_arena {
            let s = self.start_side;
            [(2.0 * v / s).tanh(), (v / (2.0 * s)).tanh()]
        } else {
            self.torus.circle(v)
        }
    }
}

/// Per-step scratch of one environment.
#[derive(Debug, Clone)]
struct Scratch {
    /// All pairs: squared distances of one agent to the later ones.
    d2: Vec<f32>,
    /// Cell list: in-range distances (Q8.8) per sorted slot.
    cell_near: Vec<Vec<u16>>,
    /// The frame being built.
    frame: Vec<i8>,
    /// All pairs: in-range distances of agent i at `i * M..`, `pair_len[i]` of them.
    pair_near: Vec<u16>,
    pair_len: Vec<u32>,
    /// A neighbour in range of agent (all pairs) or slot (cell list) i sees the target.
    pair_b: Vec<bool>,
}

/// One environment.
#[derive(Debug, Clone)]
pub(crate) struct World {
    rng: WorldRng,
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub phi: Vec<f32>,
    /// `l^i`, latched.
    pub localized: Vec<bool>,
    /// The agent is in range of the target now.
    pub sees: Vec<bool>,
    /// Distance to the target, Q8.8 (meaningful where `sees`).
    target_q8: Vec<u16>,
    pub target: [f32; 2],
    /// Executed action of the last step, frame encoding.
    pub prev: Vec<ActionQ>,
    pub histories: Vec<History<HISTORY_CAP>>,
    /// Robot model: each agent's motor multipliers this episode.
    traits: Vec<AgentTraits>,
    /// Robot model: positions before the last step (where the sensing lag interpolates from).
    x_prev: Vec<f32>,
    y_prev: Vec<f32>,
    /// Robot model: the moment of its last move each agent was heard at.
    lambda: Vec<f32>,
    grid: Option<CellGrid>,
    scratch: Scratch,
    /// Stepped with the batch's open-arena parameters (a mixed batch; `robot_model` step 6).
    pub open: bool,
    pub reward: f32,
    pub edges: u32,
    pub localized_count: u32,
}

impl World {
    /// Environment `env_index` of run `seed`, not yet reset.
    pub fn new(p: &Params, seed: u64, env_index: u64) -> Self {
        let m = p.spec.agents;
        let history = History::new(p.spec.obs.frame_len(), p.spec.obs.history as usize)
            .expect("validated spec fits the history capacity");
        let grid = if p.use_cells {
            CellGrid::new(p.spec.side, p.reach, m)
        } else {
            None
        };
        let grid_none = grid.is_none();
        World {
            rng: stream(seed, env_index),
            x: vec![0.0; m],
            y: vec![0.0; m],
            phi: vec![0.0; m],
            localized: vec![false; m],
            sees: vec![false; m],
            target_q8: vec![0; m],
            target: [0.0; 2],
            prev: vec![ActionQ::default(); m],
            histories: vec![history; m],
            traits: vec![AgentTraits::NOMINAL; m],
            x_prev: vec![0.0; m],
            y_prev: vec![0.0; m],
            lambda: vec![0.0; m],
            grid,
            scratch: Scratch {
                d2: vec![0.0; m],
                cell_near: if grid_none {
                    Vec::new()
                } else {
                    vec![Vec::new(); m]
                },
                frame: vec![0; p.spec.obs.frame_len()],
                pair_near: if grid_none || p.spec.robot.alters_observation() {
                    vec![0; m * m]
                } else {
                    Vec::new()
                },
                pair_len: vec![0; m],
                pair_b: vec![false; m],
            },
            open: false,
            reward: 0.0,
            edges: 0,
            localized_count: 0,
        }
    }

    /// Reseeds the environment's stream.
    pub fn reseed(&mut self, seed: u64, env_index: u64) {
        self.rng = stream(seed, env_index);
    }

    /// Draws a new episode: positions uniform on the torus (open arena: in the start square),
    /// headings uniform in `[-π, π)`, then (localization) the target; clears histories and
    /// pushes the first frame.
    pub fn reset(&mut self, p: &Params) {
        let side = p.start_side;
        for i in 0..p.spec.agents {
            self.x[i] = p.torus.wrap((unit_f32(&mut self.rng) - 0.5) * side);
            self.y[i] = p.torus.wrap((unit_f32(&mut self.rng) - 0.5) * side);
            self.phi[i] = wrap_angle((unit_f32(&mut self.rng) * 2.0 - 1.0) * PI);
        }
        robot_model::separate_bodies(
            &p.torus,
            &mut self.x,
            &mut self.y,
            p.spec.robot.body_diameter,
        );
        if p.localization() {
            self.target = [
                p.torus.wrap((unit_f32(&mut self.rng) - 0.5) * side),
                p.torus.wrap((unit_f32(&mut self.rng) - 0.5) * side),
            ];
        }
        for t in &mut self.traits {
            *t = AgentTraits::draw(&p.spec.robot, &mut self.rng);
        }
        self.restart(p);
    }

    /// Starts an episode from the current positions: zero latches, histories and previous
    /// actions, then observes (frame 0).
    pub fn restart(&mut self, p: &Params) {
        self.localized.fill(false);
        self.prev.fill(ActionQ::default());
        for h in &mut self.histories {
            h.clear();
        }
        self.x_prev.copy_from_slice(&self.x);
        self.y_prev.copy_from_slice(&self.y);
        self.observe(p);
        self.reward = 0.0;
    }

    /// Executes `actions` (`[a_r, a_phi]` per agent), observes, and computes the reward.
    pub fn step(&mut self, p: &Params, actions: &[f32]) {
        let (r_max, phi_max) = (p.spec.action.r_max(), p.spec.action.phi_max());
        let model = &p.spec.robot;
        let robot = !model.is_none();
        if robot {
            self.x_prev.copy_from_slice(&self.x);
            self.y_prev.copy_from_slice(&self.y);
        }
        let mut effort = 0.0f32;
        for (i, a) in actions.chunks_exact(2).take(p.spec.agents).enumerate() {
            let ar = clip(a[0], 0.0, r_max);
            let ap = clip(a[1], -phi_max, phi_max);
            // The action as commanded is what the robot records and is penalised for.
            self.prev[i] = ActionQ::from_real(ar, ap, &p.spec.action);
            effort += (ar * ar + ap * ap).sqrt();
            let (r, turn, jitter, (px, py)) = if robot {
                let (r, turn, jitter) =
                    robot_model::executed(model, &self.traits[i], ar, ap, &mut self.rng);
                let pivot = robot_model::pivot_displacement(self.phi[i], turn, &self.traits[i]);
                (r, turn, jitter, pivot)
            } else {
                (ar, ap, 0.0, (0.0, 0.0))
            };
            let phi = wrap_angle(self.phi[i] + turn + jitter);
            let (s, c) = phi.sin_cos();
            self.phi[i] = phi;
            self.x[i] = p.torus.wrap(self.x[i] + px + r * c);
            self.y[i] = p.torus.wrap(self.y[i] + py + r * s);
        }
        robot_model::separate_bodies(&p.torus, &mut self.x, &mut self.y, model.body_diameter);
        self.observe(p);
        let gain = match p.spec.task {
            TaskKind::Graph => self.edges as f32,
            TaskKind::Localization => self.localized_count as f32,
        };
        self.reward = gain - p.spec.action_penalty * effort;
    }

    /// The observation pass on the current state: target sensing and latching, neighbour
    /// search, edge count, and one frame pushed into every agent's history.
    fn observe(&mut self, p: &Params) {
        let loc = p.localization();
        if loc {
            let [tx, ty] = self.target;
            let mut count = 0;
            for i in 0..p.spec.agents {
                let d2 = p.torus.dist2(self.x[i], self.y[i], tx, ty);
                let q = if d2 <= p.cull2 {
                    units_to_q8(d2.sqrt())
                } else {
                    u16::MAX
                };
                let sees = q <= p.radius_q8;
                self.sees[i] = sees;
                self.target_q8[i] = q;
                self.localized[i] |= sees;
                count += self.localized[i] as u32;
            }
            self.localized_count = count;
        }
        let World {
            x,
            y,
            sees,
            localized,
            target_q8,
            prev,
            histories,
            grid,
            scratch,
            rng,
            x_prev,
            y_prev,
            lambda,
            ..
        } = self;
        let mut edges = 0u32;
        let mut emit = |i: usize, near: &[u16], b: bool, frame: &mut [i8]| {
            let sense = TargetSense {
                localized: localized[i],
                target_q8: sees[i].then_some(target_q8[i]),
                neighbour_sees: b,
            };
            build_frame(
                &p.spec.obs,
                &p.hist,
                near.iter().copied(),
                loc.then_some(&sense),
                prev[i],
                frame,
            );
            histories[i].push(frame);
        };
        let Scratch {
            d2,
            pair_near,
            pair_len,
            pair_b,
            cell_near,
            frame,
        } = scratch;
        match grid {
            Some(g) => {
                // Pairs come by sorted slot; the per-slot lists are mapped back to agents.
                g.build(x, y, sees);
                for l in cell_near.iter_mut() {
                    l.clear();
                }
                pair_b.fill(false);
                let ss = g.sorted_sees();
                g.for_each_pair(&p.torus, p.reach2, |a, b, v| {
                    let (edge, q) = classify(p, v);
                    edges += edge as u32;
                    if let Some(q) = q {
                        cell_near[a].push(q);
                        cell_near[b].push(q);
                        pair_b[a] |= ss[b];
                        pair_b[b] |= ss[a];
                    }
                });
                for (slot, &i) in g.sorted_idx().iter().enumerate() {
                    emit(i as usize, &cell_near[slot], pair_b[slot], frame);
                }
            }
            None => {
                // Each pair once: distances of i to every j > i, in-range distances recorded
                // for both sides.
                let m = p.spec.agents;
                pair_len.fill(0);
                pair_b.fill(false);
                for i in 0..m {
                    let (xi, yi) = (x[i], y[i]);
                    let row = &mut d2[..m - i - 1];
                    for ((d, &xj), &yj) in row.iter_mut().zip(&x[i + 1..]).zip(&y[i + 1..]) {
                        *d = p.torus.dist2(xi, yi, xj, yj);
                    }
                    for (k, &v) in row.iter().enumerate() {
                        if v > p.reach2 {
                            continue;
                        }
                        let (edge, q) = classify(p, v);
                        edges += edge as u32;
                        if let Some(q) = q {
                            let j = i + 1 + k;
                            pair_near[i * m + pair_len[i] as usize] = q;
                            pair_len[i] += 1;
                            pair_near[j * m + pair_len[j] as usize] = q;
                            pair_len[j] += 1;
                            pair_b[i] |= sees[j];
                            pair_b[j] |= sees[i];
                        }
                    }
                }
                if p.spec.robot.alters_observation() {
                    robot_model::observe_measured(
                        &p.spec.robot,
                        &p.torus,
                        p.radius_q8,
                        (x, y),
                        (x_prev, y_prev),
                        sees,
                        rng,
                        lambda,
                        (pair_near, pair_len, pair_b),
                    );
                }
                for i in 0..m {
                    let near = &pair_near[i * m..i * m + pair_len[i] as usize];
                    emit(i, near, pair_b[i], frame);
                }
            }
        }
        self.edges = edges;
    }

    /// Writes the critic's global state (layout in the module documentation).
    pub fn write_state(&self, p: &Params, out: &mut [f32]) {
        let loc = p.localization();
        let per = if loc { 7 } else { 6 };
        for (i, o) in out.chunks_exact_mut(per).take(p.spec.agents).enumerate() {
            let [cx, sx] = p.coord(self.x[i]);
            let [cy, sy] = p.coord(self.y[i]);
            let (sp, cp) = self.phi[i].sin_cos();
            o[..6].copy_from_slice(&[cx, sx, cy, sy, cp, sp]);
            if loc {
                o[6] = self.localized[i] as u8 as f32;
            }
        }
        if loc {
            let at = per * p.spec.agents;
            let [cx, sx] = p.coord(self.target[0]);
            let [cy, sy] = p.coord(self.target[1]);
            out[at..at + 4].copy_from_slice(&[cx, sx, cy, sy]);
        }
        if p.spec.critic_state != super::CriticState::Poses {
            let m = p.spec.agents;
            let inv_d = 256.0 / p.spec.obs.comm_radius_q8 as f32;
            let mut at = per * m + if loc { 4 } else { 0 };
            for i in 0..m {
                for j in i + 1..m {
                    let d2 = p.torus.dist2(self.x[i], self.y[i], self.x[j], self.y[j]);
                    out[at] = d2.sqrt() * inv_d;
                    at += 1;
                }
            }
            if loc {
                for i in 0..m {
                    let d2 = p
                        .torus
                        .dist2(self.x[i], self.y[i], self.target[0], self.target[1]);
                    out[at] = d2.sqrt() * inv_d;
                    at += 1;
                }
            }
            if p.spec.critic_state == super::CriticState::PosesDistancesAndMotors {
                for (o, t) in out[at..].chunks_exact_mut(3).zip(&self.traits) {
                    o.copy_from_slice(&[t.turn_left, t.turn_right, t.speed]);
                }
            }
        }
    }

    /// Sensing groups: the connected components of the graph whose links are the pairs
    /// within the comm radius (who observes whom). 1: the swarm has gathered; each group
    /// beyond that is one no member of the others can sense.
    pub fn sensing_groups(&self, p: &Params) -> u32 {
        let m = p.spec.agents;
        let r = p.radius_q8 as f32 / 256.0;
        let mut parent: Vec<u32> = (0..m as u32).collect();
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                parent[i as usize] = parent[parent[i as usize] as usize];
                i = parent[i as usize];
            }
            i
        }
        let mut groups = m as u32;
        for i in 0..m {
            for j in i + 1..m {
                if p.torus.dist2(self.x[i], self.y[i], self.x[j], self.y[j]) <= r * r {
                    let (a, b) = (root(&mut parent, i as u32), root(&mut parent, j as u32));
                    if a != b {
                        parent[a as usize] = b;
                        groups -= 1;
                    }
                }
            }
        }
        groups
    }

    /// Writes every agent's history, dequantized, oldest frame first (`M × input_len`).
    pub fn write_histories_f32(&self, p: &Params, out: &mut [f32]) {
        let n = p.scales.len();
        for (h, row) in self.histories.iter().zip(out.chunks_exact_mut(n)) {
            let (older, newer) = h.as_slices();
            let (ro, rn) = row.split_at_mut(older.len());
            let (so, sn) = p.scales.split_at(older.len());
            for ((o, &q), &s) in ro.iter_mut().zip(older).zip(so) {
                *o = q as f32 * s;
            }
            for ((o, &q), &s) in rn.iter_mut().zip(newer).zip(sn) {
                *o = q as f32 * s;
            }
        }
    }

    /// Writes every agent's history as int8, oldest frame first (`M × input_len`).
    pub fn write_histories_i8(&self, p: &Params, out: &mut [i8]) {
        let n = p.scales.len();
        for (h, row) in self.histories.iter().zip(out.chunks_exact_mut(n)) {
            h.copy_to(row);
        }
    }
}

/// Clamps into `[lo, hi]`, mapping NaN to 0 (clamped).
#[inline]
fn clip(v: f32, lo: f32, hi: f32) -> f32 {
    if v.is_nan() {
        0.0f32.clamp(lo, hi)
    } else {
        v.clamp(lo, hi)
    }
}

/// What a pair at squared torus distance `v` (within reach) contributes: whether it is an
/// edge, and its distance in Q8.8 if it is in range. The one definition both searches use.
#[inline(always)]
fn classify(p: &Params, v: f32) -> (bool, Option<u16>) {
    let edge = v >= p.lo2 && v <= p.hi2;
    if v <= p.cull2 {
        let q = units_to_q8(v.sqrt());
        (edge, (q <= p.radius_q8).then_some(q))
    } else {
        (edge, None)
    }
}
