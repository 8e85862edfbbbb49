//! Kilobot effects inside the paper world: bodies that cannot overlap, turns that pivot on a
//! leg, per-robot motor differences and motion noise, and observations heard while neighbours
//! were still moving. Off by default ([`RobotModel::NONE`]: the paper's world, bit for bit).
//!
//! This module owns the model's settings and its geometry (pivot displacement, body
//! separation, sensing lag); the world module (`paper::world`) calls it from the step and the
//! observation pass.
//! It must not simulate ticks, motors or the IR channel: that is the Kilobot world's job
//! ([`crate::kilobot`]); here every effect is folded into one paper step so training stays fast.
//!
//! # Why
//! A policy trained in the paper world scores a third to a half of its paper-world return as
//! firmware in the Kilobot world. Removing the differences one at a time there (README,
//! export section) attributes the gap to the leg pivot, the 33 mm bodies, stale observations
//! and motor noise. Training with this model on lets the policy learn with them.
//!
//! # The model, per step
//! 1. Agent `i`'s action is scaled by its own multipliers (drawn per episode, `1 + spread·N`,
//!    clamped to `[0.3, 1.7]`: `speed` on `a_r`, `turn_left`/`turn_right` on `a_φ > 0`/`< 0`)
//!    and by per-step noise `1 + motion_noise·N`; the heading gets `heading_noise·N` rad.
//! 2. The turn pivots on a rear leg ([`crate::pivot`]: `pivot_side` of the turn,
//!    `pivot_angle_deg` from the front, `pivot_offset` from the centre; per agent from
//!    `pivot_range` when set), so the centre moves by `R(φ)·l − R(φ + a_φ)·l` with `l` the
//!    leg's body-frame position; then the agent drives `a_r` along its new heading.
//! 3. Bodies: pairs closer than `body_diameter` are pushed apart symmetrically along their
//!    torus offset (Gauss-Seidel sweeps, at most [`SEPARATION_SWEEPS`]), as the Kilobot world
//!    resolves collisions. Initial placements are separated the same way.
//! 4. Observation: with `sensing_lag`, each sender `j` is heard at a uniformly random moment
//!    `λ_j` of the step just taken, so receiver `i` measures the distance between both agents'
//!    positions at that moment (straight-line interpolation of each agent's move); every
//!    measured distance gets `distance_noise·N` (units). Edges, rewards and the critic's state
//!    always use the true positions.
//!
//! 5. Other rates (optional): with `turn_rate_scale` / `speed_scale`, each agent's turn and
//!    forward multipliers are also scaled by a factor drawn uniformly from the range per
//!    episode: its actual rate over the rate its schedule assumes (a Kilobot turning at 13°/s
//!    under the firmware's nominal 45°/s schedule turns `13/45` of each commanded angle).
//! 6. Open arena (optional, `open_arena`): no torus and no walls. Agents start in a square of
//!    the paper's density ([`open_start_side`]: 8 agents per 20 u × 20 u) and may go anywhere;
//!    distances are plain, and the critic's coordinates are squashed
//!    (`[tanh(2v/S), tanh(v/2S)]` per axis, `S` the start side) in place of circle
//!    coordinates. With `open_share` in place of `open_arena`, only that share of a batch's
//!    environments is open ([`env_is_open`], by position in the batch) and the rest keep the
//!    torus, so every update of a training run sees both geometries.
//!
//! The random draws come from the environment's own stream, after the placement draws; with
//! [`RobotModel::NONE`] nothing is drawn, so the paper world is unchanged.

use super::torus::Torus;
use crate::pivot::{LegPivot, PivotRange, PivotSide};
use crate::rng::{normal_f32, WorldRng};

/// Most push-apart sweeps per step (the Kilobot world resolves to 0.01 mm; a few sweeps
/// separate small swarms to well under a millimetre).
pub const SEPARATION_SWEEPS: usize = 8;

/// Which Kilobot effects the paper world applies (module docs; all in world units).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotModel {
    /// Bodies closer than this (centre to centre) are pushed apart; 0: point agents.
    pub body_diameter: f32,
    /// Distance of the pivot legs from the centre; 0: turns in place.
    pub pivot_offset: f32,
    /// Which rear leg a turn pivots on. Files written before the choice existed meant the
    /// outside one.
    #[serde(default = "outside")]
    pub pivot_side: PivotSide,
    /// The pivot leg's angle from the front, degrees (older files: 90).
    #[serde(default = "lateral")]
    pub pivot_angle_deg: f32,
    /// Per-agent spread of the geometry, drawn each episode (radii in world units); `None`:
    /// every agent on the three fields above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pivot_range: Option<PivotRange>,
    /// Per-episode sd of each agent's speed multiplier.
    pub speed_spread: f32,
    /// Per-episode sd of each agent's left and right turn multipliers.
    pub turn_spread: f32,
    /// Per-step multiplicative sd on `a_r` and `a_φ`.
    pub motion_noise: f32,
    /// Per-step heading noise, radians.
    pub heading_noise: f32,
    /// sd of every measured neighbour distance, world units.
    pub distance_noise: f32,
    /// Neighbours are heard at a random moment of their last move.
    pub sensing_lag: bool,
    /// Per-episode range of each agent's actual turn rate over the schedule's (module docs,
    /// step 5); `None`: 1.
    #[serde(default)]
    pub turn_rate_scale: Option<(f32, f32)>,
    /// The same for the forward speed.
    #[serde(default)]
    pub speed_scale: Option<(f32, f32)>,
    /// No torus: an open plane in every environment (module docs, step 6).
    #[serde(default)]
    pub open_arena: bool,
    /// Without `open_arena`: the share of a batch's environments that are open planes, the
    /// others tori (module docs, step 6); 0: none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub open_share: f32,
}

fn outside() -> PivotSide {
    PivotSide::Outside
}

fn lateral() -> f32 {
    90.0
}

fn is_zero(v: &f32) -> bool {
    *v == 0.0
}

/// Whether environment `env` (its position in the batch) is open under `open_share`: the
/// environments spread evenly, `floor(n · share)` of the first `n` open.
pub fn env_is_open(open_share: f32, env: usize) -> bool {
    let share = open_share.clamp(0.0, 1.0) as f64;
    ((env + 1) as f64 * share).floor() > (env as f64 * share).floor()
}

/// Side of the open arena's start square for `agents` agents, world units: the paper's 20 u
/// graph torus holds 8 agents, so `20 · sqrt(M / 8)` keeps that density.
pub fn open_start_side(agents: usize) -> f32 {
    20.0 * (agents.max(1) as f32 / 8.0).sqrt()
}

/// The open arena is simulated as a torus far larger than any episode can span (its seam
/// 2^19 u from the start, where f32 still resolves 1/16 u): wrapping and folding are then the
/// identity, and the paper world's step runs unchanged.
pub const OPEN_PLANE_SIDE: f32 = 1_048_576.0;

impl Default for RobotModel {
    fn default() -> Self {
        Self::NONE
    }
}

impl RobotModel {
    /// The paper's agents: points that turn in place, move exactly and observe the present.
    pub const NONE: RobotModel = RobotModel {
        body_diameter: 0.0,
        pivot_offset: 0.0,
        pivot_side: PivotSide::Outside,
        pivot_angle_deg: 90.0,
        pivot_range: None,
        speed_spread: 0.0,
        turn_spread: 0.0,
        motion_noise: 0.0,
        heading_noise: 0.0,
        distance_noise: 0.0,
        sensing_lag: false,
        turn_rate_scale: None,
        speed_scale: None,
        open_arena: false,
        open_share: 0.0,
    };

    /// The Kilobot world's defaults at `mm_per_unit` (17.5 at the 70 mm IR range): 33 mm
    /// bodies, turns about the Kilobot's inside rear leg ([`LegPivot::KILOBOT`]), ±10 %
    /// per-robot speed and turn spread, the per-tick
    /// motion noise of a typical step folded into one (3 % on the action, 0.05 rad heading),
    /// the 3 mm distance noise at range averaged over the range (about 2 mm), and lag.
    pub fn kilobot(mm_per_unit: f32) -> Self {
        RobotModel {
            body_diameter: 33.0 / mm_per_unit,
            pivot_offset: (LegPivot::KILOBOT.radius / mm_per_unit as f64) as f32,
            pivot_side: LegPivot::KILOBOT.side,
            pivot_angle_deg: LegPivot::KILOBOT.angle_deg as f32,
            pivot_range: None,
            speed_spread: 0.1,
            turn_spread: 0.1,
            motion_noise: 0.03,
            heading_noise: 0.05,
            distance_noise: 2.0 / mm_per_unit,
            sensing_lag: true,
            turn_rate_scale: None,
            speed_scale: None,
            open_arena: false,
            open_share: 0.0,
        }
    }

    /// The turning geometry every agent has without a `pivot_range`, in world units.
    pub fn pivot(&self) -> LegPivot {
        LegPivot {
            side: self.pivot_side,
            angle_deg: self.pivot_angle_deg as f64,
            radius: self.pivot_offset as f64,
        }
    }

    /// Whether every effect is off.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// Whether the observation pass differs from the true distances.
    pub fn alters_observation(&self) -> bool {
        self.sensing_lag || self.distance_noise > 0.0
    }

    /// Checks the settings.
    pub fn validate(&self) -> anyhow::Result<()> {
        let values = [
            self.body_diameter,
            self.pivot_offset,
            self.speed_spread,
            self.turn_spread,
            self.motion_noise,
            self.heading_noise,
            self.distance_noise,
        ];
        anyhow::ensure!(
            values.iter().all(|v| v.is_finite() && *v >= 0.0),
            "robot model values must be finite and >= 0"
        );
        anyhow::ensure!(
            (0.0..=1.0).contains(&self.open_share),
            "robot model open_share must be within [0, 1]"
        );
        self.pivot()
            .validate()
            .map_err(|e| anyhow::anyhow!("robot model pivot: {e}"))?;
        if let Some(range) = &self.pivot_range {
            range
                .validate()
                .map_err(|e| anyhow::anyhow!("robot model pivot_range: {e}"))?;
        }
        for (name, range) in [
            ("turn_rate_scale", self.turn_rate_scale),
            ("speed_scale", self.speed_scale),
        ] {
            if let Some((lo, hi)) = range {
                anyhow::ensure!(
                    lo > 0.0 && hi >= lo && hi.is_finite(),
                    "robot model {name} must be a range 0 < lo <= hi"
                );
            }
        }
        Ok(())
    }
}

/// One agent's motor multipliers for an episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentTraits {
    /// On `a_r`.
    pub speed: f32,
    /// On `a_φ > 0`.
    pub turn_left: f32,
    /// On `a_φ < 0`.
    pub turn_right: f32,
    /// Body-frame position of the leg a counter-clockwise turn pivots on ([`LegPivot`]).
    pub leg_ccw: [f32; 2],
    /// The same for a clockwise turn.
    pub leg_cw: [f32; 2],
}

impl AgentTraits {
    /// The nominal agent, turning in place.
    pub const NOMINAL: AgentTraits = AgentTraits {
        speed: 1.0,
        turn_left: 1.0,
        turn_right: 1.0,
        leg_ccw: [0.0; 2],
        leg_cw: [0.0; 2],
    };

    /// `self` turning about the leg `pivot`.
    pub fn on_legs(self, pivot: &LegPivot) -> Self {
        let f32s = |[x, y]: [f64; 2]| [x as f32, y as f32];
        AgentTraits {
            leg_ccw: f32s(pivot.body_offset(true)),
            leg_cw: f32s(pivot.body_offset(false)),
            ..self
        }
    }

    /// Draws an agent for `model` (no draws when both spreads are zero and no rate range is
    /// set).
    pub fn draw(model: &RobotModel, rng: &mut WorldRng) -> Self {
        let mut t = if model.speed_spread == 0.0 && model.turn_spread == 0.0 {
            Self::NOMINAL
        } else {
            let mut mult = |sd: f32| (1.0 + sd * normal_f32(rng)).clamp(0.3, 1.7);
            AgentTraits {
                speed: mult(model.speed_spread),
                turn_left: mult(model.turn_spread),
                turn_right: mult(model.turn_spread),
                ..Self::NOMINAL
            }
        };
        let mut scale = |(lo, hi): (f32, f32)| lo + (hi - lo) * crate::rng::unit_f32(rng);
        if let Some(range) = model.turn_rate_scale {
            let k = scale(range);
            t.turn_left *= k;
            t.turn_right *= k;
        }
        if let Some(range) = model.speed_scale {
            t.speed *= scale(range);
        }
        // Drawn last, so a model without a range draws exactly what it drew before.
        let pivot = match model.pivot_range {
            Some(range) => range.draw(rng),
            None => model.pivot(),
        };
        t.on_legs(&pivot)
    }
}

/// The executed `(a_r, a_φ, heading jitter)` for a commanded, already clipped action.
pub fn executed(
    model: &RobotModel,
    traits: &AgentTraits,
    a_r: f32,
    a_phi: f32,
    rng: &mut WorldRng,
) -> (f32, f32, f32) {
    let turn = if a_phi >= 0.0 {
        traits.turn_left
    } else {
        traits.turn_right
    };
    let (mut r, mut p) = (a_r * traits.speed, a_phi * turn);
    if model.motion_noise > 0.0 {
        r *= (1.0 + model.motion_noise * normal_f32(rng)).max(0.0);
        p *= (1.0 + model.motion_noise * normal_f32(rng)).max(0.0);
    }
    let jitter = if model.heading_noise > 0.0 {
        model.heading_noise * normal_f32(rng)
    } else {
        0.0
    };
    (r, p, jitter)
}

/// How far the centre moves when an agent heading `phi` turns by `turn` about its pivot leg
/// (module docs, step 2): `R(φ)·l − R(φ + turn)·l`, `l` the leg for that sense of turn.
pub fn pivot_displacement(phi: f32, turn: f32, traits: &AgentTraits) -> (f32, f32) {
    let [lx, ly] = if turn >= 0.0 {
        traits.leg_ccw
    } else {
        traits.leg_cw
    };
    if turn == 0.0 || (lx == 0.0 && ly == 0.0) {
        return (0.0, 0.0);
    }
    let (s0, c0) = phi.sin_cos();
    let (s1, c1) = (phi + turn).sin_cos();
    let (ds, dc) = (s0 - s1, c0 - c1);
    (lx * dc - ly * ds, lx * ds + ly * dc)
}

/// Pushes apart every pair closer than `diameter` on `torus` (module docs, step 3); returns
/// the sweeps it took (0 when nothing overlapped).
pub fn separate_bodies(torus: &Torus, x: &mut [f32], y: &mut [f32], diameter: f32) -> usize {
    if diameter <= 0.0 {
        return 0;
    }
    let d2_min = diameter * diameter;
    let m = x.len();
    for sweep in 0..SEPARATION_SWEEPS {
        let mut moved = false;
        for i in 0..m {
            for j in i + 1..m {
                let (dx, dy) = (torus.fold(x[j], x[i]), torus.fold(y[j], y[i]));
                let d2 = dx * dx + dy * dy;
                if d2 >= d2_min {
                    continue;
                }
                let d = d2.sqrt();
                // Coincident centres: separate along x (deterministic).
                let (ux, uy) = if d > 1e-6 {
                    (dx / d, dy / d)
                } else {
                    (1.0, 0.0)
                };
                let push = (diameter - d) * 0.5 + 1e-4;
                x[i] = torus.wrap(x[i] - ux * push);
                y[i] = torus.wrap(y[i] - uy * push);
                x[j] = torus.wrap(x[j] + ux * push);
                y[j] = torus.wrap(y[j] + uy * push);
                moved = true;
            }
        }
        if !moved {
            return sweep;
        }
    }
    SEPARATION_SWEEPS
}

/// Where `sensing_lag` and `distance_noise` put each agent's neighbours: fills, for every
/// agent `i`, `near[i * m..][..len[i]]` with the measured in-range distances (Q8.8) and
/// `b[i]` with whether one of those neighbours sees the target now (module docs, step 4).
/// `lambda` is scratch of `m` values. All pairs: the model is for robot-sized swarms.
#[allow(clippy::too_many_arguments)]
pub(crate) fn observe_measured(
    model: &RobotModel,
    torus: &Torus,
    radius_q8: u16,
    (x, y): (&[f32], &[f32]),
    (x_prev, y_prev): (&[f32], &[f32]),
    sees: &[bool],
    rng: &mut WorldRng,
    lambda: &mut [f32],
    (near, len, b): (&mut [u16], &mut [u32], &mut [bool]),
) {
    let m = x.len();
    for l in lambda.iter_mut() {
        *l = if model.sensing_lag {
            crate::rng::unit_f32(rng)
        } else {
            1.0
        };
    }
    // Position of agent `k` at fraction `t` of its last move.
    let at = |k: usize, t: f32| {
        (
            x_prev[k] + t * torus.fold(x[k], x_prev[k]),
            y_prev[k] + t * torus.fold(y[k], y_prev[k]),
        )
    };
    len.fill(0);
    b.fill(false);
    for i in 0..m {
        for j in 0..m {
            if i == j {
                continue;
            }
            // `i` hears `j`'s message sent at `lambda[j]`.
            let t = lambda[j];
            let ((xi, yi), (xj, yj)) = (at(i, t), at(j, t));
            let mut d = torus.dist2(xi, yi, xj, yj).sqrt();
            if model.distance_noise > 0.0 {
                d = (d + model.distance_noise * normal_f32(rng)).max(0.0);
            }
            let q = firmware::histogram::units_to_q8(d);
            if q <= radius_q8 {
                near[i * m + len[i] as usize] = q;
                len[i] += 1;
                b[i] |= sees[j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;

    fn on(pivot: LegPivot) -> AgentTraits {
        AgentTraits::NOMINAL.on_legs(&pivot)
    }

    #[test]
    fn pivot_on_the_outside_leg_moves_the_centre_around_it() {
        // Heading +x, right leg at (0, -o). A quarter turn counter-clockwise about it swings
        // the centre from (0, 0) to (-o, -o).
        let o = 0.857;
        let t = on(LegPivot::LATERAL_OUTSIDE.scaled(o as f64 / 15.0));
        let (dx, dy) = pivot_displacement(0.0, core::f32::consts::FRAC_PI_2, &t);
        assert!((dx + o).abs() < 1e-5 && (dy + o).abs() < 1e-5, "{dx} {dy}");
        // Clockwise about the left leg (0, +o): to (-o, o).
        let (dx, dy) = pivot_displacement(0.0, -core::f32::consts::FRAC_PI_2, &t);
        assert!((dx + o).abs() < 1e-5 && (dy - o).abs() < 1e-5, "{dx} {dy}");
        // A half turn puts the centre two offsets to the side, at the same distance from
        // the leg.
        let (dx, dy) = pivot_displacement(0.3, core::f32::consts::PI, &t);
        assert!(((dx * dx + dy * dy).sqrt() - 2.0 * o).abs() < 1e-4);
        assert_eq!(pivot_displacement(1.0, 0.0, &t), (0.0, 0.0));
        assert_eq!(
            pivot_displacement(1.0, 2.0, &AgentTraits::NOMINAL),
            (0.0, 0.0)
        );
    }

    #[test]
    fn pivot_on_the_inside_rear_leg_keeps_the_centre_on_its_circle() {
        // The Kilobot's geometry in world units: turning left about the left rear leg.
        let k = LegPivot::KILOBOT.scaled(1.0 / 17.5);
        let t = on(k);
        let [lx, ly] = t.leg_ccw;
        assert!(lx < 0.0 && ly > 0.0);
        for turn in [0.3f32, 1.0, 3.0, -0.7, -2.5] {
            let phi = 0.4f32;
            let (dx, dy) = pivot_displacement(phi, turn, &t);
            let [lx, ly] = if turn > 0.0 { t.leg_ccw } else { t.leg_cw };
            // The leg, in the world, before the turn; the new centre keeps its distance.
            let (s, c) = phi.sin_cos();
            let (px, py) = (c * lx - s * ly, s * lx + c * ly);
            let r = ((dx - px).powi(2) + (dy - py).powi(2)).sqrt();
            assert!((r - k.radius as f32).abs() < 1e-5, "{turn}: {r}");
        }
        // A small left turn moves the centre forward and to the left: the leg is behind it
        // on the left (under the lateral rule the centre moves back).
        let (dx, dy) = pivot_displacement(0.0, 0.1, &t);
        assert!(dx > 0.0 && dy > 0.0, "{dx} {dy}");
        let lateral = on(LegPivot::LATERAL_OUTSIDE.scaled(1.0 / 17.5));
        let (dx, _) = pivot_displacement(0.0, 0.1, &lateral);
        assert!(dx < 0.0, "{dx}");
    }

    #[test]
    fn separation_leaves_no_pair_overlapping_even_across_the_seam() {
        let torus = Torus::new(20.0);
        let mut x = vec![9.9, -9.9, 0.0, 0.1, 0.1, 5.0];
        let mut y = vec![0.0, 0.0, 0.0, 0.0, 0.05, 5.0];
        let diameter = 1.886;
        let sweeps = separate_bodies(&torus, &mut x, &mut y, diameter);
        assert!(sweeps >= 1);
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let d = torus.dist2(x[i], y[i], x[j], y[j]).sqrt();
                assert!(d >= diameter - 0.02, "pair {i},{j} at {d}");
            }
        }
        // Far apart: untouched.
        let (mut x, mut y) = (vec![0.0, 5.0], vec![0.0, 0.0]);
        assert_eq!(separate_bodies(&torus, &mut x, &mut y, diameter), 0);
        assert_eq!((x, y), (vec![0.0, 5.0], vec![0.0, 0.0]));
    }

    #[test]
    fn the_none_model_draws_nothing_and_changes_nothing() {
        let mut rng = stream(3, 0);
        let before = rng.clone();
        let t = AgentTraits::draw(&RobotModel::NONE, &mut rng);
        assert_eq!(t, AgentTraits::NOMINAL);
        assert_eq!(
            executed(&RobotModel::NONE, &t, 0.7, -1.2, &mut rng),
            (0.7, -1.2, 0.0)
        );
        assert_eq!(format!("{rng:?}"), format!("{before:?}"));
        assert!(RobotModel::NONE.is_none() && !RobotModel::NONE.alters_observation());
        assert!(RobotModel::kilobot(17.5).validate().is_ok());
        let bad = RobotModel {
            body_diameter: f32::NAN,
            ..RobotModel::NONE
        };
        assert!(bad.validate().is_err());
    }
}
