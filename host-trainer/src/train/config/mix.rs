//! A distribution of worlds for the robot stage ([`WorldMix`], the config's `[robot_worlds]`
//! table): which arenas, turn and forward rates, turning geometries, IR loss and distance noise
//! the robots may meet. The robot stage trains in the robot model with what that model can fold
//! into a paper step (the rates, the legs, the open arena, distance noise), and the selection
//! scores each
//! candidate as firmware in the Kilobot world on held-out draws of the whole mix.

use crate::BadInput;
use serde::{Deserialize, Serialize};
use sim_harness::kilobot::{Boundary, KilobotConfig};
use sim_harness::paper::RobotModel;
use sim_harness::pivot::{LegPivot, PivotRange, PivotSide};
use sim_harness::rng::{stream, unit_f32};

/// An arena a mix may draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ArenaKind {
    /// The walled box.
    Box,
    /// The paper's torus.
    Torus,
    /// The open table.
    Open,
}

impl ArenaKind {
    /// The Kilobot world's boundary.
    pub fn boundary(self) -> Boundary {
        match self {
            ArenaKind::Box => Boundary::Walls,
            ArenaKind::Torus => Boundary::Torus,
            ArenaKind::Open => Boundary::Open,
        }
    }
}

/// The worlds of the robot stage. Ranges are `[lo, hi]`, drawn uniformly (rates per robot,
/// the rest per draw); a missing range keeps the default world's value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldMix {
    /// Arenas, drawn with equal weight (default: the box). The robot model trains each batch
    /// over them: the list's share of `open` entries of its environments are open planes, the
    /// others tori (a name listed twice weighs twice).
    #[serde(default = "default_arenas")]
    pub arenas: Vec<ArenaKind>,
    /// Actual turn rate per robot, °/s (the schedule assumes 45).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turn_rate_deg_s: Option<(f64, f64)>,
    /// Actual forward speed per robot, mm/s (the schedule assumes 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forward_mm_s: Option<(f64, f64)>,
    /// Whether each robot's EEPROM holds its rates (its schedule then uses them).
    #[serde(default)]
    pub rates_stored: bool,
    /// Probability that a receiver drops a message (Kilobot world only; the robot model has
    /// no channel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ir_loss: Option<(f64, f64)>,
    /// Distance-estimate σ at the edge of the IR range, mm; the robot model trains with
    /// two thirds of the upper end, its range-averaged equivalent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_noise_mm: Option<(f64, f64)>,
    /// Which rear leg each robot's turns pivot on, drawn per robot with equal weight
    /// (`inside`: the Kilobot's, `outside`; a side listed twice weighs twice). With this or
    /// either range below, every robot draws its own geometry ([`sim_harness::pivot`]);
    /// a missing one keeps the Kilobot's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pivot_sides: Option<Vec<PivotSide>>,
    /// The pivot leg's angle from the front per robot, degrees (the Kilobot's: 125.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pivot_angle_deg: Option<(f64, f64)>,
    /// The pivot leg's distance from the centre per robot, mm (the Kilobot's: 17).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pivot_radius_mm: Option<(f64, f64)>,
}

fn default_arenas() -> Vec<ArenaKind> {
    vec![ArenaKind::Box]
}

/// Longest leg a mix may name, mm: the legs stand under the 16.5 mm body radius (a little past
/// it leaves room for Kilombo's 17).
const MAX_LEG_RADIUS_MM: f64 = 25.0;

/// The schedule's nominal rates (firmware/src/motion.rs).
const NOMINAL_TURN_DEG_S: f64 = 45.0;
const NOMINAL_FORWARD_MM_S: f64 = 10.0;

impl WorldMix {
    /// Checks the ranges and the arena list.
    pub fn validate(&self) -> anyhow::Result<()> {
        let bad = |what: String| Err(BadInput(format!("config: robot_worlds.{what}")).into());
        if self.arenas.is_empty() {
            return bad("arenas must name at least one of box, torus, open".into());
        }
        let ranges = [
            ("turn_rate_deg_s", self.turn_rate_deg_s, 5.0, 180.0),
            ("forward_mm_s", self.forward_mm_s, 2.0, 25.0),
            ("ir_loss", self.ir_loss, 0.0, 1.0),
            ("distance_noise_mm", self.distance_noise_mm, 0.0, 100.0),
        ];
        for (name, range, min, max) in ranges {
            if let Some((lo, hi)) = range {
                if !(lo >= min && lo <= hi && hi <= max) {
                    return bad(format!("{name} must be [lo, hi] within [{min}, {max}]"));
                }
            }
        }
        if self.pivot_sides.as_ref().is_some_and(|s| s.is_empty()) {
            return bad("pivot_sides must name at least one of inside, outside".into());
        }
        if let Some(range) = self.pivot_range() {
            range
                .validate()
                .map_err(|e| BadInput(format!("config: robot_worlds.pivot: {e}")))?;
            if range.radius.1 > MAX_LEG_RADIUS_MM {
                return bad(format!(
                    "pivot_radius_mm must be [lo, hi] within [0, {MAX_LEG_RADIUS_MM}]"
                ));
            }
        }
        Ok(())
    }

    /// The per-robot turning geometry the mix draws, in mm; `None` when it sets none of the
    /// pivot fields (every robot on the world's own legs).
    pub fn pivot_range(&self) -> Option<PivotRange> {
        if self.pivot_sides.is_none()
            && self.pivot_angle_deg.is_none()
            && self.pivot_radius_mm.is_none()
        {
            return None;
        }
        let k = LegPivot::KILOBOT;
        let inside_share = self.pivot_sides.as_ref().map_or(1.0, |sides| {
            let inside = sides.iter().filter(|&&s| s == PivotSide::Inside).count();
            inside as f64 / sides.len().max(1) as f64
        });
        Some(PivotRange {
            inside_share,
            angle_deg: self.pivot_angle_deg.unwrap_or((k.angle_deg, k.angle_deg)),
            radius: self.pivot_radius_mm.unwrap_or((k.radius, k.radius)),
        })
    }

    /// The share of the list's arenas that are open: the share of each training batch's
    /// environments the robot model makes open planes (the box and the torus both train on
    /// the torus, the robot model having no walls).
    pub fn open_share(&self) -> f32 {
        let open = self
            .arenas
            .iter()
            .filter(|&&a| a == ArenaKind::Open)
            .count();
        open as f32 / self.arenas.len().max(1) as f32
    }

    /// `model` (the robot model at `mm_per_unit`) with the mix's rates, arenas and distance
    /// noise folded in.
    pub fn robot_model(&self, model: RobotModel, mm_per_unit: f32) -> RobotModel {
        let scale =
            |r: Option<(f64, f64)>, n: f64| r.map(|(lo, hi)| ((lo / n) as f32, (hi / n) as f32));
        RobotModel {
            // A robot that knows its rates executes the commanded action (only slower).
            turn_rate_scale: match self.rates_stored {
                true => None,
                false => scale(self.turn_rate_deg_s, NOMINAL_TURN_DEG_S),
            },
            speed_scale: match self.rates_stored {
                true => None,
                false => scale(self.forward_mm_s, NOMINAL_FORWARD_MM_S),
            },
            open_arena: self.open_share() == 1.0,
            open_share: match self.open_share() {
                1.0 => 0.0,
                share => share,
            },
            distance_noise: self
                .distance_noise_mm
                .map_or(model.distance_noise, |(_, hi)| {
                    (2.0 * hi / 3.0) as f32 / mm_per_unit
                }),
            pivot_range: self
                .pivot_range()
                .map(|r| r.scaled(1.0 / mm_per_unit as f64))
                .or(model.pivot_range),
            ..model
        }
    }

    /// Draw `k` of the mix from `seed`: `base` with an arena, the rate ranges (drawn per robot
    /// by the world), an IR loss and a distance noise.
    pub fn draw(&self, base: KilobotConfig, seed: u64, k: u64) -> KilobotConfig {
        let mut rng = stream(seed, k);
        let mut pick = |(lo, hi): (f64, f64)| lo + (hi - lo) * unit_f32(&mut rng) as f64;
        let mut c = base;
        let arena = (pick((0.0, self.arenas.len() as f64)) as usize).min(self.arenas.len() - 1);
        c.arena.boundary = self.arenas[arena].boundary();
        c.motors.turn_rate_range_deg_s = self.turn_rate_deg_s;
        c.motors.forward_speed_range_mm_s = self.forward_mm_s;
        c.motors.rates_stored = self.rates_stored;
        c.motors.pivot_range = self.pivot_range().or(c.motors.pivot_range);
        if let Some(r) = self.ir_loss {
            c.channel.loss_probability = pick(r);
        }
        if let Some(r) = self.distance_noise_mm {
            c.channel.distance.sigma_mm = pick(r);
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mix() -> WorldMix {
        toml::from_str(
            "arenas = [\"box\", \"open\"]\nturn_rate_deg_s = [13.0, 45.0]\n\
             forward_mm_s = [5.0, 12.0]\nir_loss = [0.05, 0.25]\ndistance_noise_mm = [3.0, 6.0]",
        )
        .unwrap()
    }

    #[test]
    fn a_mix_parses_validates_and_folds_into_the_robot_model() {
        let m = mix();
        assert!(m.validate().is_ok());
        let model = m.robot_model(RobotModel::kilobot(17.5), 17.5);
        assert!(!model.open_arena && model.open_share == 0.5);
        let all_open = WorldMix {
            arenas: vec![ArenaKind::Open],
            ..m.clone()
        };
        let model_open = all_open.robot_model(RobotModel::NONE, 17.5);
        assert!(model_open.open_arena && model_open.open_share == 0.0);
        let boxed = WorldMix {
            arenas: vec![ArenaKind::Box, ArenaKind::Torus],
            ..m.clone()
        };
        let model_box = boxed.robot_model(RobotModel::NONE, 17.5);
        assert!(!model_box.open_arena && model_box.open_share == 0.0);
        assert_eq!(model.turn_rate_scale, Some((13.0 / 45.0, 1.0)));
        assert_eq!(model.speed_scale, Some((0.5, 1.2)));
        assert!((model.distance_noise - 4.0 / 17.5).abs() < 1e-6);
        assert!(model.validate().is_ok());
        let stored = WorldMix {
            rates_stored: true,
            ..m.clone()
        };
        assert_eq!(
            stored.robot_model(RobotModel::NONE, 17.5).turn_rate_scale,
            None
        );
        for bad in [
            WorldMix {
                arenas: vec![],
                ..m.clone()
            },
            WorldMix {
                turn_rate_deg_s: Some((45.0, 13.0)),
                ..m.clone()
            },
            WorldMix {
                ir_loss: Some((0.0, 1.5)),
                ..m.clone()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        assert!(toml::from_str::<WorldMix>("arenas = [\"moon\"]").is_err());
    }

    #[test]
    fn a_run_config_carries_its_mix_into_the_robot_stage_and_through_toml() {
        use crate::train::config::{Preset, Task, TrainConfig, TrainWorld};
        let cfg = TrainConfig {
            robot_worlds: Some(mix()),
            ..TrainConfig::preset(Preset::Firmware, Task::Graph, 4)
        };
        let back: TrainConfig = toml::from_str(&cfg.to_toml().unwrap()).unwrap();
        assert_eq!(back, cfg);
        assert!(cfg.validate().is_ok());
        // The paper-world stage ignores the mix; the robot stage trains in it.
        assert_eq!(cfg.world_spec(4).robot, RobotModel::NONE);
        let stage = cfg
            .robot_stage(std::path::Path::new("best.safetensors"))
            .unwrap();
        assert_eq!(stage.world, TrainWorld::RobotModel);
        let robot = stage.world_spec(4).robot;
        assert!(robot.open_share == 0.5 && robot.turn_rate_scale.is_some());
        let bad = TrainConfig {
            robot_worlds: Some(WorldMix {
                forward_mm_s: Some((0.0, 12.0)),
                ..mix()
            }),
            ..cfg
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn draws_cover_the_mix_and_repeat_from_their_seed() {
        let m = mix();
        let base = KilobotConfig::default();
        let draws: Vec<KilobotConfig> = (0..40).map(|k| m.draw(base, 9, k)).collect();
        assert_eq!(
            draws,
            (0..40).map(|k| m.draw(base, 9, k)).collect::<Vec<_>>()
        );
        let open = draws
            .iter()
            .filter(|c| c.arena.boundary == Boundary::Open)
            .count();
        assert!((8..=32).contains(&open), "{open} of 40 open");
        for c in &draws {
            assert!((0.05..=0.25).contains(&c.channel.loss_probability));
            assert!((3.0..=6.0).contains(&c.channel.distance.sigma_mm));
            assert_eq!(c.motors.turn_rate_range_deg_s, Some((13.0, 45.0)));
            assert_ne!(c.arena.boundary, Boundary::Torus);
        }
    }

    #[test]
    fn a_mix_of_legs_reaches_both_worlds_and_refuses_impossible_legs() {
        let m: WorldMix = toml::from_str(
            "pivot_sides = [\"inside\", \"outside\"]\npivot_angle_deg = [90.0, 125.5]\n\
             pivot_radius_mm = [15.0, 17.0]",
        )
        .unwrap();
        assert!(m.validate().is_ok());
        assert_eq!(m.pivot_range(), Some(PivotRange::KILOBOT_AND_LATERAL));
        assert_eq!(
            mix().pivot_range(),
            None,
            "no pivot field: the world's own legs"
        );
        let model = m.robot_model(RobotModel::kilobot(17.5), 17.5);
        let range = model.pivot_range.expect("the robot model draws legs");
        assert!((range.radius.1 - 17.0 / 17.5).abs() < 1e-12);
        assert!(model.validate().is_ok());
        let drawn = m.draw(KilobotConfig::default(), 3, 0);
        assert_eq!(
            drawn.motors.pivot_range,
            Some(PivotRange::KILOBOT_AND_LATERAL)
        );
        // Only the angle: the Kilobot's inside leg at its radius, the angle spread.
        let angle_only: WorldMix = toml::from_str("pivot_angle_deg = [100.0, 125.5]").unwrap();
        let r = angle_only.pivot_range().unwrap();
        assert_eq!((r.inside_share, r.radius), (1.0, (17.0, 17.0)));
        for bad in [
            "pivot_sides = []",
            "pivot_angle_deg = [125.5, 90.0]",
            "pivot_angle_deg = [0.0, 190.0]",
            "pivot_radius_mm = [-1.0, 17.0]",
            "pivot_radius_mm = [15.0, 90.0]",
        ] {
            let m: WorldMix = toml::from_str(bad).unwrap();
            assert!(m.validate().is_err(), "{bad}");
        }
        assert!(toml::from_str::<WorldMix>("pivot_sides = [\"middle\"]").is_err());
    }
}
