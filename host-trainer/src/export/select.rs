//! Which of a run's candidate checkpoints the robot gets.
//!
//! A run with `robot_selection_candidates > 0` keeps the checkpoints of its best evaluations
//! (`RUN/candidates/`). Its evaluations rank them in the world it trained in; the robot stage
//! trains in the robot model, which is close to the Kilobot world the firmware runs in but
//! not the same (no asynchrony, no IR channel, no walls). So [`select_for_robot`] runs every
//! candidate the way it will run on the robot: calibrated and quantized as `export` does (one
//! calibration, [`super::DEFAULT_CALIBRATION_EPISODES`] episodes by default, biases corrected), its
//! image as firmware on every robot of the Kilobot world, on validation episodes of their own
//! salted seed (disjoint from the export's held-out and Kilobot episodes, so the export's
//! figures stay unbiased). The highest mean return wins; the earlier candidate among equals.
//! A run with `[robot_worlds]` scores each candidate over held-out draws of that mix
//! ([`crate::train::config::mix::WorldMix::draw`]) instead of the default world alone, and
//! also in the default box on its own: a candidate more than [`BOX_GUARD`] below the starting
//! point (episode 0) there is refused, so a mix cannot buy its other worlds with the box.

use super::measure::{self, Bars};
use super::{export_world, kilobot_for, quantize_actor, CALIBRATION_SALT, SAMPLE_HISTORIES};
use crate::train::checkpoint::load_checkpoint_state_actor;
use crate::train::config::mix::WorldMix;
use crate::train::policy::{input_mask, ActorPolicy};

use serde::Serialize;
use sim_harness::kilobot::{Acting, KilobotConfig};
use std::path::PathBuf;

/// Mixed into the run's seed for the selection's Kilobot-world episodes.
pub const SELECTION_SALT: u64 = 0x5E1E_C700_0000_0000;
/// Kilobot-world episodes per candidate: enough that the mean returns tell candidates apart
/// by more than their standard errors.
pub const DEFAULT_SELECTION_EPISODES: usize = 100;

/// One candidate of the selection.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateTrial {
    /// The evaluation it was saved at (episodes trained; 0 for the robot stage's starting
    /// point, the paper-world run's best checkpoint).
    pub episode: u64,
    /// Its checkpoint.
    pub checkpoint: PathBuf,
    /// That evaluation's headline figure, in the world it was trained in.
    pub run_eval: f64,
    /// Its firmware's mean return on the selection episodes of the Kilobot world.
    pub kilobot_return: f64,
    /// With a mix: its mean return on the same number of episodes of the default box.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub box_return: Option<f64>,
    /// Refused for losing more than [`BOX_GUARD`] of the starting point's box return.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub refused: bool,
}

/// The share of the starting point's default-box return a mix's candidate must keep there.
/// 3 % of slack below the 5 % the shipped images may lose, for the selection episodes'
/// own noise against the held-out ones.
pub const BOX_GUARD: f64 = 0.97;

/// Marks the trials whose `box_return` is below [`BOX_GUARD`] of the starting point's (the
/// trial of episode 0; nothing is refused without it, and it is never refused itself).
pub fn refuse_box_losses(trials: &mut [CandidateTrial]) {
    let start = trials
        .iter()
        .find(|t| t.episode == 0)
        .and_then(|t| t.box_return);
    for t in trials.iter_mut() {
        t.refused = match (start, t.box_return) {
            (Some(s), Some(b)) if t.episode != 0 => b < s - (1.0 - BOX_GUARD) * s.abs(),
            _ => false,
        };
    }
}

/// What [`select_for_robot`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Selection {
    /// Kilobot-world episodes per candidate.
    pub episodes: usize,
    /// Their seed (`run seed ^ SELECTION_SALT`).
    pub seed: u64,
    /// Every candidate, by episode.
    pub trials: Vec<CandidateTrial>,
    /// The index in `trials` of the chosen one.
    pub chosen: usize,
}

impl Selection {
    /// The chosen candidate.
    pub fn choice(&self) -> &CandidateTrial {
        &self.trials[self.chosen]
    }
}

/// The index of the highest `kilobot_return` among the trials not refused (the first among
/// equals); `None` for none.
pub fn best_trial(trials: &[CandidateTrial]) -> Option<usize> {
    (0..trials.len())
        .filter(|&i| !trials[i].refused)
        .fold(None, |best, i| match best {
            Some(b) if trials[b].kilobot_return >= trials[i].kilobot_return => Some(b),
            _ => Some(i),
        })
}

/// Held-out draws of a run's `[robot_worlds]` the selection scores each candidate on.
pub const SELECTION_DRAWS: usize = 10;

/// The selection's worlds as (world, episodes, seed): with a mix, [`SELECTION_DRAWS`]
/// held-out draws (their own seeds, from the selection seed) sharing `episodes`; else `base`
/// alone.
fn selection_worlds(
    mix: Option<&WorldMix>,
    base: KilobotConfig,
    episodes: usize,
    seed: u64,
) -> Vec<(KilobotConfig, usize, u64)> {
    let Some(mix) = mix else {
        return vec![(base, episodes, seed)];
    };
    let draws = SELECTION_DRAWS.min(episodes).max(1);
    (0..draws)
        .map(|k| {
            let n = episodes / draws + usize::from(k < episodes % draws);
            let world = mix.draw(base, seed, k as u64);
            (world, n, seed.wrapping_add(k as u64))
        })
        .collect()
}

/// Measures every candidate of `candidates` (`(episode, checkpoint)`, as
/// [`crate::train::checkpoint::candidates`] lists them), each calibrated on `calibration_episodes` paper-world
/// episodes, on `episodes` Kilobot-world episodes of seed `seed ^ SELECTION_SALT` (over the
/// stage's `mix` when it has one, the same for every candidate: the starting point's own
/// config may hold none) and picks the best; `None` when there are no candidates.
pub fn select_for_robot(
    candidates: &[(u64, PathBuf)],
    seed: u64,
    (calibration_episodes, episodes): (usize, usize),
    mix: Option<&WorldMix>,
    progress: bool,
) -> anyhow::Result<Option<Selection>> {
    anyhow::ensure!(
        episodes > 0 && calibration_episodes > 0,
        "the selection needs at least one calibration and one Kilobot episode"
    );
    if candidates.is_empty() {
        return Ok(None);
    }
    let bar = crate::progress::bar(
        candidates.len() as u64,
        "select on the Kilobot world {bar:30} {pos}/{len} candidates [{elapsed_precise}]",
        progress,
    )?;
    let quiet = Bars::new(false);
    let selection_seed = seed ^ SELECTION_SALT;
    let mut trials = Vec::with_capacity(candidates.len());
    for (episode, path) in candidates {
        let (state, actor) = load_checkpoint_state_actor(path)?;
        let cfg = &state.config;
        let spec = export_world(cfg, cfg.agents);
        let mut policy = ActorPolicy::new(actor.clone(), input_mask(&spec.obs, cfg.observation));
        let calibration = (calibration_episodes, cfg.seed ^ CALIBRATION_SALT);
        let (_, histories) = measure::float_episodes(
            spec,
            &mut policy,
            calibration,
            SAMPLE_HISTORIES,
            &quiet.paper("calibrate", spec, calibration.0)?,
        )?;
        let image = quantize_actor(&actor, &spec, &histories, true)?;
        let kilobot = kilobot_for(KilobotConfig::default(), &spec)?;
        let mut sum = 0.0;
        for (world, n, seed) in selection_worlds(mix, kilobot, episodes, selection_seed) {
            let figures = measure::kilobot_episodes(
                &image,
                Acting::Firmware,
                &world,
                spec,
                (n, seed),
                &quiet.kilobot("select", n, world.episode_steps)?,
            )?;
            sum += figures.mean_return * n as f64;
        }
        let box_return = match mix {
            Some(_) => Some(
                measure::kilobot_episodes(
                    &image,
                    Acting::Firmware,
                    &kilobot,
                    spec,
                    (episodes, selection_seed),
                    &quiet.kilobot("select", episodes, kilobot.episode_steps)?,
                )?
                .mean_return,
            ),
            None => None,
        };
        trials.push(CandidateTrial {
            episode: *episode,
            checkpoint: path.clone(),
            run_eval: state.evals.last().map_or(f64::NAN, |r| r.eval.headline()),
            kilobot_return: sum / episodes as f64,
            box_return,
            refused: false,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    refuse_box_losses(&mut trials);
    let chosen = best_trial(&trials).expect("the starting point or some candidate stands");
    Ok(Some(Selection {
        episodes,
        seed: selection_seed,
        trials,
        chosen,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mix_shares_the_selection_episodes_over_held_out_draws() {
        let base = KilobotConfig::default();
        assert_eq!(selection_worlds(None, base, 25, 7), vec![(base, 25, 7)]);
        let mixed: WorldMix = toml::from_str("arenas = [\"open\", \"box\"]").unwrap();
        let mixed = Some(&mixed);
        let worlds = selection_worlds(mixed, base, 25, 7);
        assert_eq!(worlds.len(), SELECTION_DRAWS);
        assert_eq!(worlds.iter().map(|w| w.1).sum::<usize>(), 25);
        let seeds: std::collections::BTreeSet<u64> = worlds.iter().map(|w| w.2).collect();
        assert_eq!(seeds.len(), SELECTION_DRAWS);
        assert!(worlds
            .iter()
            .any(|w| w.0.arena.boundary != base.arena.boundary));
        assert_eq!(selection_worlds(mixed, base, 3, 7).len(), 3);
    }

    #[test]
    fn a_candidate_that_loses_the_box_is_refused_however_well_it_does_in_the_mix() {
        let trial = |episode, kilobot_return, box_return| CandidateTrial {
            episode,
            checkpoint: Default::default(),
            run_eval: 0.0,
            kilobot_return,
            box_return,
            refused: false,
        };
        let mut trials = vec![
            trial(0, 800.0, Some(1000.0)),
            trial(20, 1100.0, Some(960.0)),
            trial(40, 1000.0, Some(975.0)),
            trial(60, 900.0, Some(1200.0)),
        ];
        refuse_box_losses(&mut trials);
        assert_eq!(
            trials.iter().map(|t| t.refused).collect::<Vec<_>>(),
            [false, true, false, false]
        );
        assert_eq!(best_trial(&trials), Some(2));
        // Everything refused but the starting point: it stays.
        trials[2].box_return = Some(900.0);
        trials[3].box_return = Some(10.0);
        refuse_box_losses(&mut trials);
        assert_eq!(best_trial(&trials), Some(0));
        // No starting point or no box figures: nothing is refused.
        let mut plain = vec![trial(20, 1.0, None), trial(40, 2.0, Some(0.0))];
        refuse_box_losses(&mut plain);
        assert!(plain.iter().all(|t| !t.refused));
    }
}
