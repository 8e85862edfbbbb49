//! Settings of the Kilobot world and their defaults, with where each default comes from.
//!
//! This module owns every physical constant of the world (body size, tick rate, speeds, IR
//! figures) and the unit bridge to the paper world, so they live in one place. Nothing here
//! simulates; the other modules read these structs.

use crate::pivot::{LegPivot, PivotRange};
use firmware::ControllerConfig;
use policy_format::{ObservationSpec, TaskKind};
use serde::Serialize;

/// kilo_ticks per second. kilolib's Timer0 runs at about 30.5 Hz; the firmware's motion
/// defaults assume 31, and the world uses the same figure so a schedule lasts what it planned.
pub const TICKS_PER_SECOND: f64 = 31.0;
/// Kilobot body diameter in mm (Rubenstein et al. 2012; kilolib's `estimate_distance` includes it).
pub const BODY_DIAMETER_MM: f64 = 33.0;
/// Kilobot body radius in mm.
pub const BODY_RADIUS_MM: f64 = BODY_DIAMETER_MM / 2.0;
/// Sender id of the localization target beacon (robots use `1..=M`).
pub const BEACON_ID: u16 = 0xFFFF;

/// The paper world's unit in mm: `1 u = comm_radius_mm / comm_radius` (17.5 mm by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Units {
    /// Millimetres per world unit.
    pub mm_per_unit: f64,
}

impl Default for Units {
    fn default() -> Self {
        Units::from_obs(&ObservationSpec::paper(TaskKind::Graph))
    }
}

impl Units {
    /// The bridge an image's observation spec defines (`comm_radius_mm / (comm_radius_q8/256)`).
    pub fn from_obs(obs: &ObservationSpec) -> Self {
        let radius_u = obs.comm_radius_q8 as f64 / 256.0;
        let mm_per_unit = if radius_u > 0.0 {
            obs.comm_radius_mm as f64 / radius_u
        } else {
            17.5
        };
        Units { mm_per_unit }
    }

    /// Millimetres to world units.
    pub fn to_units(&self, mm: f64) -> f64 {
        mm / self.mm_per_unit
    }

    /// World units to millimetres.
    pub fn to_mm(&self, units: f64) -> f64 {
        units * self.mm_per_unit
    }
}

/// What happens at the arena's edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Boundary {
    /// A walled box: robots are stopped by the walls (the real setup).
    Walls,
    /// The paper's torus: positions and distances wrap.
    Torus,
    /// An open table: no walls and no wrap, so a robot can leave the group for good. The
    /// arena's side is only the square the robots start in.
    Open,
}

impl Boundary {
    /// The name the command lines and reports use: `box`, `torus` or `open`.
    pub fn name(self) -> &'static str {
        match self {
            Boundary::Walls => "box",
            Boundary::Torus => "torus",
            Boundary::Open => "open",
        }
    }
}

/// The arena.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArenaConfig {
    /// Walls (default) or torus.
    pub boundary: Boundary,
    /// Side of the square arena in mm (open: of the start square); `None` is the paper's side
    /// for the task scaled by the unit bridge: 20 u = 350 mm for the graph task, 30 u = 525 mm
    /// for localization; in the open arena, the square that holds the swarm at the paper's
    /// density (8 robots per 350 mm × 350 mm, [`super::layout::side_for_density`]).
    pub side_mm: Option<f64>,
}

impl Default for ArenaConfig {
    fn default() -> Self {
        ArenaConfig {
            boundary: Boundary::Walls,
            side_mm: None,
        }
    }
}

/// The paper's arena side for a task, in world units.
pub fn paper_side_units(task: TaskKind) -> f64 {
    match task {
        TaskKind::Graph => 20.0,
        TaskKind::Localization => 30.0,
    }
}

impl ArenaConfig {
    /// The side in mm for `task` and a swarm of `agents` robots under `units`.
    pub fn side_for(&self, task: TaskKind, units: &Units, agents: usize) -> f64 {
        self.side_mm.unwrap_or_else(|| match self.boundary {
            Boundary::Open => super::layout::side_for_density(agents, super::layout::PAPER_DENSITY),
            Boundary::Walls | Boundary::Torus => units.to_mm(paper_side_units(task)),
        })
    }
}

/// The two vibration motors and how PWM duties move the body.
///
/// Per tick, with `e = max(0, 1 - |duty - optimum| / duty_tolerance)` the effectiveness of a
/// running motor (linear around the robot's best duty, zero far from it):
/// - both motors on: forward at `forward_speed · speed · (e_l + e_r)/2`, plus a yaw drift
///   `turn_rate · (e_l - e_r)/2` when the two motors are unequally effective;
/// - left motor only: counter-clockwise at `turn_rate · turn_left · e`, right only: clockwise,
///   each about the leg `pivot` names ([`crate::pivot`]: by default the rear leg on the inside
///   of the turn, 125.5° from the front and 17 mm out, as Kilombo turns its robots);
/// - a motor started from rest needs a spin-up kick (duty ≥ `spinup_duty`) before it moves, as
///   kilolib's `spinup_motors()` provides; at the kick's 255 the effectiveness is ~0, so the kick
///   itself moves the robot very little, which is what the firmware's schedule assumes.
///
/// Each moving tick the speed is scaled by `1 + speed_noise·N(0,1)` and the heading gets
/// `heading_noise_rad·N(0,1)`. Per robot, multipliers `speed`, `turn_left`, `turn_right` are
/// drawn as `1 + spread·N(0,1)` (clamped to [0.3, 1.7]) and the best duties as the stored
/// calibration plus `calibration_error_duty·N(0,1)`.
///
/// Robots whose actual rates are not the nominal ones: with `turn_rate_range_deg_s` and
/// `forward_speed_range_mm_s`, each robot's rates are drawn uniformly from the ranges (after
/// the multipliers, from the same stream; nothing is drawn without them) and its multipliers
/// scaled by `rate / nominal`. The firmware still plans for the nominal 45°/s and 10 mm/s,
/// unless `rates_stored`: then each robot's EEPROM holds the rates a calibration run would
/// measure on it, and the firmware's schedule uses them ([`firmware::motion::StoredRates`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MotorModel {
    /// Forward speed at the calibrated duties, mm/s (kilolib docs and the paper: about 1 cm/s).
    pub forward_speed_mm_s: f64,
    /// Turn rate at the calibrated duties, degrees/s (kilolib docs and the paper: about 45°/s).
    pub turn_rate_deg_s: f64,
    /// The leg a one-motor turn pivots on, radius in mm (default [`LegPivot::KILOBOT`]).
    pub pivot: LegPivot,
    /// Per-robot spread of that geometry, radii in mm (default `None`: every robot on
    /// `pivot`).
    pub pivot_range: Option<PivotRange>,
    /// PWM distance from the best duty at which a motor stops moving the robot (default 40).
    pub duty_tolerance: f64,
    /// Smallest duty that starts a motor from rest (kilolib kicks at 255; default 200).
    pub spinup_duty: u8,
    /// Whether a motor needs the kick to start (default true).
    pub require_spinup: bool,
    /// Per-robot spread of the forward speed multiplier (sd, default 0.1: calibrated Kilobots
    /// still differ by about ±10-20 % in speed).
    pub speed_spread: f64,
    /// Per-robot spread of the left and right turn-rate multipliers (sd, default 0.1).
    pub turn_spread: f64,
    /// Per-robot sd of the best duty around the stored calibration, PWM steps (default 0:
    /// calibration is perfect; raise it to model stale EEPROM values).
    pub calibration_error_duty: f64,
    /// Per-tick multiplicative speed noise (sd, default 0.1).
    pub speed_noise: f64,
    /// Per-tick heading noise while moving, radians (sd, default 0.01: about 0.3 rad of
    /// drift over a full 180-tick step).
    pub heading_noise_rad: f64,
    /// Per-robot actual turn rate range, °/s (default `None`: every robot at
    /// `turn_rate_deg_s` times its multipliers).
    pub turn_rate_range_deg_s: Option<(f64, f64)>,
    /// Per-robot actual forward speed range, mm/s (default `None`).
    pub forward_speed_range_mm_s: Option<(f64, f64)>,
    /// Whether each robot's EEPROM holds its measured rates (default false: blank cells).
    pub rates_stored: bool,
    /// Whether each robot measures its own turn rate before the episode (default false):
    /// the world runs the firmware's self-calibration for it
    /// ([`run_calibration`](super::calibrate::run_calibration)) and its EEPROM's turn cell
    /// holds what that measured (blank when it failed); the forward cell is as
    /// `rates_stored` says.
    pub self_calibrated: bool,
}

impl Default for MotorModel {
    fn default() -> Self {
        MotorModel {
            forward_speed_mm_s: 10.0,
            turn_rate_deg_s: 45.0,
            pivot: LegPivot::KILOBOT,
            pivot_range: None,
            duty_tolerance: 40.0,
            spinup_duty: 200,
            require_spinup: true,
            speed_spread: 0.1,
            turn_spread: 0.1,
            calibration_error_duty: 0.0,
            speed_noise: 0.1,
            heading_noise_rad: 0.01,
            turn_rate_range_deg_s: None,
            forward_speed_range_mm_s: None,
            rates_stored: false,
            self_calibrated: false,
        }
    }
}

impl MotorModel {
    /// No spread and no noise: every robot moves exactly as the firmware plans.
    pub fn ideal() -> Self {
        MotorModel {
            speed_spread: 0.0,
            turn_spread: 0.0,
            calibration_error_duty: 0.0,
            speed_noise: 0.0,
            heading_noise_rad: 0.0,
            ..MotorModel::default()
        }
    }
}

/// Distance estimates: `d' = α(d − 2r) + 2r + N(0, σ(d))` (Kilombo's model), rounded to whole
/// mm and clamped to `0..=255` as kilolib's `estimate_distance` returns a `uint8_t`.
/// `σ(d) = sigma_mm · (f + (1 − f)·t)` with `t = (d − 2r)/(range − 2r)` clamped to [0, 1] and
/// `f = sigma_contact_fraction`: the estimate gets worse with distance (the IR signal weakens
/// and kilolib switches from the high-gain to the low-gain reading).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DistanceNoise {
    /// Gain α on the gap beyond the bodies (Kilombo's `distanceCoefficient`, default 1).
    pub alpha: f64,
    /// Per-receiver sd of α (a robot's distance calibration error; default 0).
    pub alpha_spread: f64,
    /// σ at the edge of the IR range, mm (default 3: Rubenstein et al. report distance
    /// sensing good to about ±2 mm at short range).
    pub sigma_mm: f64,
    /// σ at contact as a fraction of `sigma_mm` (default 0.25).
    pub sigma_contact_fraction: f64,
}

impl Default for DistanceNoise {
    fn default() -> Self {
        DistanceNoise {
            alpha: 1.0,
            alpha_spread: 0.0,
            sigma_mm: 3.0,
            sigma_contact_fraction: 0.25,
        }
    }
}

/// The IR channel.
///
/// Every emitter (robot or beacon) attempts a broadcast every `tx_period_ticks`, starting at a
/// random phase. Contention follows ARGoS-kilobot's medium: an attempting sender with `k` other
/// attempting senders within range in the same tick succeeds with probability `1/(k+1)`; a
/// successful sender waits a full period, a failed one retries `retry_ticks` later (ARGoS: the
/// next step; kilolib's carrier sense backs off and retries). A successful broadcast reaches
/// every robot within `range_mm` (centre to centre); each reception is lost independently with
/// `loss_probability` (ARGoS's `message_drop_prob`), otherwise gets a distance estimate
/// ([`DistanceNoise`]) and, with `corruption_probability`, one flipped bit in its 12 bytes,
/// which the firmware's CRC check rejects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelConfig {
    /// IR range in mm, centre to centre (default 70: the paper, Kilombo's `commsRadius`).
    pub range_mm: f64,
    /// Ticks between broadcasts (default 16: kilolib's 0.5 s tx period; Kilombo uses 15).
    pub tx_period_ticks: u32,
    /// Ticks until a sender that lost contention retries (default 1, as ARGoS).
    pub retry_ticks: u32,
    /// Whether contention is simulated (default true).
    pub contention: bool,
    /// Probability that a receiver in range drops a message (default 0.05).
    pub loss_probability: f64,
    /// Probability that a received message has one bit flipped (default 0.01).
    pub corruption_probability: f64,
    /// Distance estimate model.
    pub distance: DistanceNoise,
}

impl Default for ChannelConfig {
    fn default() -> Self {
        ChannelConfig {
            range_mm: 70.0,
            tx_period_ticks: 16,
            retry_ticks: 1,
            contention: true,
            loss_probability: 0.05,
            corruption_probability: 0.01,
            distance: DistanceNoise::default(),
        }
    }
}

impl ChannelConfig {
    /// No contention, no loss, no corruption, exact distances (rounded to mm).
    pub fn ideal() -> Self {
        ChannelConfig {
            contention: false,
            loss_probability: 0.0,
            corruption_probability: 0.0,
            distance: DistanceNoise {
                alpha: 1.0,
                alpha_spread: 0.0,
                sigma_mm: 0.0,
                sigma_contact_fraction: 0.25,
            },
            ..ChannelConfig::default()
        }
    }
}

/// Collision handling: Gauss-Seidel push-apart of overlapping discs plus wall clamping, repeated
/// until no pair overlaps by more than `tolerance_mm` (Kilombo pushes colliding bots apart by
/// 1 mm per step; this resolves fully every tick instead).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CollisionConfig {
    /// Most push-apart sweeps per tick (default 200).
    pub iterations: u32,
    /// Overlap accepted after resolution, mm (default 0.01).
    pub tolerance_mm: f64,
    /// Two bodies closer than `33 mm + margin` count as touching for the collision count
    /// (default 0.5 mm); a collision is a pair that starts touching.
    pub contact_margin_mm: f64,
}

impl Default for CollisionConfig {
    fn default() -> Self {
        CollisionConfig {
            iterations: 200,
            tolerance_mm: 0.01,
            contact_margin_mm: 0.5,
        }
    }
}

/// The localization target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BeaconConfig {
    /// Whether the beacon is a fixed 33 mm body (a Kilobot sitting still and broadcasting
    /// `FLAG_TARGET_BEACON`; default true) or a point emitter robots can drive over.
    pub is_body: bool,
}

impl Default for BeaconConfig {
    fn default() -> Self {
        BeaconConfig { is_body: true }
    }
}

/// Everything the Kilobot world needs besides the policy image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KilobotConfig {
    /// The arena.
    pub arena: ArenaConfig,
    /// Motors and body motion.
    pub motors: MotorModel,
    /// The IR channel.
    pub channel: ChannelConfig,
    /// Collision handling.
    pub collision: CollisionConfig,
    /// The localization target.
    pub beacon: BeaconConfig,
    /// The robots' firmware settings; `robot_id` and `seed` are set per robot by the world.
    pub controller: ControllerConfig,
    /// Control steps per episode (the paper's T = 500).
    pub episode_steps: u32,
}

impl Default for KilobotConfig {
    fn default() -> Self {
        KilobotConfig {
            arena: ArenaConfig::default(),
            motors: MotorModel::default(),
            channel: ChannelConfig::default(),
            collision: CollisionConfig::default(),
            beacon: BeaconConfig::default(),
            controller: ControllerConfig::default(),
            episode_steps: 500,
        }
    }
}

impl KilobotConfig {
    /// The realistic defaults with a noise-free, loss-free channel and noise-free motors (for
    /// comparisons with the paper world and tests).
    pub fn ideal() -> Self {
        KilobotConfig {
            motors: MotorModel::ideal(),
            channel: ChannelConfig::ideal(),
            ..KilobotConfig::default()
        }
    }
}
