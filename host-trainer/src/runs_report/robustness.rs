//! The robustness table: each policy image as int8 firmware on every robot of the Kilobot world
//! (`sim_harness::kilobot::evaluate_acting`) under one changed factor at a time (IR loss,
//! distance noise, motor noise, arena boundary); under each, the float checkpoint in the int8
//! network's place on the same episodes (the firmware otherwise unchanged), and next to it all
//! the float checkpoint and the int8 image in the paper world.
//!
//! The images are the `*.kpol` files of a folder (each may have `<stem>.manifest.json` from
//! `export`, which names the source checkpoint and the agents it was exported for); without
//! any, the report exports every group's best checkpoint with [`crate::export::export`].
//! Every condition runs the same episode seeds, so the rows differ by the factor alone. Each
//! table also carries the off-world grid ([`super::off_world`]): every arena crossed with
//! other turn and forward rates, beside standing-still and random baselines.

use super::cross::{self, LoadedPolicy};
use crate::export::measure::{int8_episodes, StepBar};
use crate::export::{self, ExportOptions};
use crate::train::checkpoint::load_checkpoint_actor;
use crate::train::config::{Task, TrainConfig};
use crate::train::metrics::EvalSummary;
use crate::BadInput;
use indicatif::ProgressBar;
use policy_format::PolicyView;
use serde::Serialize;
use sim_harness::kilobot::eval::check_image;
use sim_harness::kilobot::{evaluate_acting, Acting, Boundary, EpisodeReport, KilobotConfig};
use sim_harness::paper::WorldSpec;
use std::path::{Path, PathBuf};

/// One Kilobot-world setting: the default with one factor changed.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// Which factor (`default`, `IR loss`, `distance noise`, `motor noise`, `arena`).
    pub factor: &'static str,
    /// Its level, e.g. `25 %`.
    pub level: String,
    /// The world.
    pub config: KilobotConfig,
}

/// The robustness conditions: the default (IR loss 5 %, distance σ 3 mm, motor noise low,
/// walled box), then IR loss 0 / 10 / 25 / 50 %, distance σ 0 / 5 / 10 mm, motor noise high
/// (the per-tick speed and heading noise and the per-robot speed and turn spreads doubled),
/// and the torus arena, each from `base` (whose `episode_steps` is kept).
pub fn conditions(base: KilobotConfig) -> Vec<Condition> {
    let mut v = vec![Condition {
        factor: "default",
        level: format!(
            "IR loss {} %, σ {} mm, motor noise low, box",
            100.0 * base.channel.loss_probability,
            base.channel.distance.sigma_mm
        ),
        config: base,
    }];
    for loss in [0.0, 0.10, 0.25, 0.50] {
        let mut c = base;
        c.channel.loss_probability = loss;
        v.push(Condition {
            factor: "IR loss",
            level: format!("{:.0} %", 100.0 * loss),
            config: c,
        });
    }
    for sigma in [0.0, 5.0, 10.0] {
        let mut c = base;
        c.channel.distance.sigma_mm = sigma;
        v.push(Condition {
            factor: "distance noise",
            level: format!("σ {sigma:.0} mm"),
            config: c,
        });
    }
    let mut c = base;
    let m = &mut c.motors;
    m.speed_noise *= 2.0;
    m.heading_noise_rad *= 2.0;
    m.speed_spread *= 2.0;
    m.turn_spread *= 2.0;
    v.push(Condition {
        factor: "motor noise",
        level: "high (noise and spread ×2)".into(),
        config: c,
    });
    let mut c = base;
    c.arena.boundary = Boundary::Torus;
    v.push(Condition {
        factor: "arena",
        level: "torus".into(),
        config: c,
    });
    v
}

/// A policy image to test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolicyImage {
    /// A short name (the file stem, or the group's name when exported here).
    pub name: String,
    /// The image file.
    pub image: PathBuf,
    /// The float checkpoint it came from, when known and present.
    pub checkpoint: Option<PathBuf>,
    /// Agents to run it with (the manifest's, the checkpoint's, or 4).
    pub agents: usize,
    /// Whether the report exported it.
    pub exported: bool,
}

/// Whether `path` is an image of a policy folder: a `.kpol`, or a `.hex` (`x.hex`,
/// `x.combined.hex`) with no `x.kpol` beside it (that would be the same image twice).
fn is_image_file(path: &Path) -> bool {
    let ext = path.extension().and_then(|x| x.to_str()).unwrap_or("");
    if !path.is_file() {
        return false;
    }
    match ext {
        "kpol" => true,
        "hex" => {
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            let base = stem.strip_suffix(".combined").unwrap_or(stem);
            !path.with_file_name(format!("{base}.kpol")).exists()
        }
        _ => false,
    }
}

/// The images of `dir` (`*.kpol`, and `*.hex` without a `.kpol` beside them; sorted), with
/// their manifests' source checkpoints. A manifest that does not parse is an error; a source
/// that is missing or not the one the manifest hashed leaves the image without a float
/// column, with a note.
pub fn find_images(dir: &Path, notes: &mut Vec<String>) -> anyhow::Result<Vec<PolicyImage>> {
    let bad = |e: &dyn std::fmt::Display| BadInput(format!("{}: {e}", dir.display()));
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| bad(&e))?
        .map(|e| e.map(|e| e.path()).map_err(|e| bad(&e)))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .filter(|p| is_image_file(p))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for image in files {
        let m = crate::firmware_vs_float::manifest_source(&image)?;
        let checkpoint = match &m {
            None => None,
            Some(m) => match m.locate(&image) {
                Some(p) if m.is_source(&p)? => Some(p),
                Some(p) => {
                    notes.push(format!(
                        "{}: {} is not the source its manifest hashed; no float column",
                        image.display(),
                        p.display()
                    ));
                    None
                }
                None => {
                    notes.push(format!(
                        "{}: source checkpoint {} not found; no float column",
                        image.display(),
                        m.path.display()
                    ));
                    None
                }
            },
        };
        let agents = m
            .as_ref()
            .and_then(|m| m.agents)
            .or_else(|| {
                let c = checkpoint.as_deref()?;
                Some(crate::train::checkpoint::read(c).ok()?.0.config.agents)
            })
            .unwrap_or(4);
        let name = image
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        out.push(PolicyImage {
            name,
            image,
            checkpoint,
            agents,
            exported: false,
        });
    }
    Ok(out)
}

/// Exports every policy into `dir/<group>.kpol` (with its manifest and report; no Kilobot
/// episodes: the table measures those), `paper_episodes` held-out episodes from `seed`.
pub fn export_images(
    policies: &[LoadedPolicy],
    dir: &Path,
    (paper_episodes, seed): (usize, u64),
    progress: bool,
) -> anyhow::Result<Vec<PolicyImage>> {
    let mut out = Vec::new();
    for p in policies {
        let image = dir.join(format!("{}.kpol", p.group));
        let opts = ExportOptions {
            eval_episodes: paper_episodes.max(1),
            kilobot_episodes: 0,
            seed,
            source: Some(p.checkpoint.clone()),
            progress,
            ..ExportOptions::new(image.clone())
        };
        export::export(&p.actor, &p.config, &opts)?;
        out.push(PolicyImage {
            name: p.group.clone(),
            image,
            checkpoint: Some(p.checkpoint.clone()),
            agents: p.config.agents,
            exported: true,
        });
    }
    Ok(out)
}

/// One condition's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustnessRow {
    /// Factor changed.
    pub factor: &'static str,
    /// Its level.
    pub level: String,
    /// Mean return of the int8 firmware (the paper's reward in world units).
    pub mean_return: f64,
    /// Its standard deviation over episodes.
    pub std_return: f64,
    /// The float checkpoint in the int8 network's place, same episodes (mean, σ); absent
    /// when the checkpoint is not known.
    pub float_return: Option<(f64, f64)>,
    /// Graph: mean edges over the last 100 control steps; localization: fraction localized
    /// at the end.
    pub headline: f64,
    /// Body contacts started per episode.
    pub collisions_per_episode: f64,
    /// Episodes the tick cap ended.
    pub truncated_episodes: usize,
}

/// One image's table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustnessTable {
    /// The image.
    pub policy: PolicyImage,
    /// Task.
    pub task: Task,
    /// Robots.
    pub agents: usize,
    /// Kilobot episodes per condition.
    pub episodes: usize,
    /// Control steps per episode.
    pub episode_steps: u32,
    /// Seed (the same episode seeds in every condition).
    pub seed: u64,
    /// The float checkpoint in the paper world (absent when the checkpoint is not known).
    pub float_paper: Option<EvalSummary>,
    /// The int8 image in the paper world (absent with a float column missing).
    pub int8_paper: Option<EvalSummary>,
    /// Paper-world episodes of those two.
    pub paper_episodes: usize,
    /// One row per condition.
    pub rows: Vec<RobustnessRow>,
    /// The off-world grid: arenas × rates, with baselines.
    pub grid: Vec<super::off_world::GridRow>,
}

/// The horizon and checkpoint config of an image (the paper's 500 steps without one).
fn checkpoint_config(image: &PolicyImage) -> anyhow::Result<Option<TrainConfig>> {
    match &image.checkpoint {
        Some(c) => Ok(Some(load_checkpoint_actor(c)?.0)),
        None => Ok(None),
    }
}

/// Control steps of one Kilobot episode of `image` (its run's horizon, or 500).
pub fn episode_steps(image: &PolicyImage) -> anyhow::Result<u32> {
    let horizon = checkpoint_config(image)?.map_or(500, |c| c.horizon);
    Ok(u32::try_from(horizon)?)
}

/// Runs every condition on `image`: `episodes` Kilobot episodes each of the firmware and (with
/// a known checkpoint) of the float checkpoint in its place, and `paper_episodes` paper-world
/// episodes of the float checkpoint and the int8 image; with `off_world`, the off-world grid
/// too, `episodes` per actor and cell.
pub fn evaluate(
    image: &PolicyImage,
    (episodes, paper_episodes, seed): (usize, usize, u64),
    off_world: bool,
    bar: &ProgressBar,
) -> anyhow::Result<RobustnessTable> {
    let bytes =
        policy_files::io::read_policy_image(&image.image).map_err(|e| BadInput(e.to_string()))?;
    let view = PolicyView::parse(bytes.as_slice())
        .map_err(|e| BadInput(format!("{}: {e}", image.image.display())))?;
    let meta = view.meta().clone();
    let task = Task::from_kind(meta.task);
    check_image(&bytes, meta.task)
        .map_err(|e| BadInput(format!("{}: {e}", image.image.display())))?;
    let steps = episode_steps(image)?;
    let (mut float_paper, mut int8_paper, mut float_mlp) = (None, None, None);
    if let Some(ckpt) = &image.checkpoint {
        let (config, actor) = load_checkpoint_actor(ckpt)?;
        let loaded = LoadedPolicy {
            group: image.name.clone(),
            checkpoint: ckpt.clone(),
            config,
            actor,
        };
        let hidden = ProgressBar::hidden();
        let float = loaded.run(image.agents, paper_episodes, seed, &hidden)?;
        float_paper = Some(EvalSummary::from_report(task, &float));
        let spec = WorldSpec {
            obs: meta.obs,
            action: meta.action,
            ..cross::spec(&loaded.config, image.agents)
        };
        let int8 = int8_episodes(spec, &view, (paper_episodes, seed), &hidden)?;
        int8_paper = Some(EvalSummary::from_report(task, &int8));
        float_mlp = Some(loaded.actor.to_float_mlp());
    }
    let base = KilobotConfig {
        episode_steps: steps,
        ..KilobotConfig::default()
    };
    let grid = if off_world {
        let run = (image.agents, episodes, seed);
        super::off_world::evaluate_grid(&bytes, task, base, run, bar)
            .map_err(|e| anyhow::anyhow!("{}: {e}", image.image.display()))?
    } else {
        Vec::new()
    };
    let mut rows = Vec::new();
    for c in conditions(base) {
        let run = (image.agents, episodes, seed);
        let kilobot = |acting| {
            evaluate_acting(&bytes, acting, &c.config, meta.task, run, &mut StepBar(bar))
                .map_err(|e| anyhow::anyhow!("{}: Kilobot world: {e}", image.image.display()))
        };
        let (r, per_episode) = kilobot(Acting::Firmware)?;
        let float_return = match &float_mlp {
            Some(mlp) => {
                let (f, _) = kilobot(Acting::Float(mlp))?;
                Some((f.mean_return, f.std_return))
            }
            None => None,
        };
        rows.push(RobustnessRow {
            factor: c.factor,
            level: c.level,
            mean_return: r.mean_return,
            std_return: r.std_return,
            float_return,
            headline: headline(task, &per_episode),
            collisions_per_episode: r.collisions as f64 / r.episodes.max(1) as f64,
            truncated_episodes: r.truncated_episodes,
        });
    }
    Ok(RobustnessTable {
        policy: image.clone(),
        task,
        agents: image.agents,
        episodes,
        episode_steps: steps,
        seed,
        float_paper,
        int8_paper,
        paper_episodes,
        rows,
        grid,
    })
}

/// The headline figure of Kilobot episodes, as the paper world's [`EvalSummary::headline`]:
/// mean edges over the last 100 control steps (graph), or the fraction localized at the end.
pub fn headline(task: Task, episodes: &[EpisodeReport]) -> f64 {
    let n = episodes.len().max(1) as f64;
    match task {
        Task::Graph => {
            episodes
                .iter()
                .map(|e| {
                    let tail = &e.state_at[e.state_at.len().saturating_sub(100)..];
                    tail.iter().sum::<f64>() / tail.len().max(1) as f64
                })
                .sum::<f64>()
                / n
        }
        Task::Localization => episodes.iter().map(|e| e.localized_fraction).sum::<f64>() / n,
    }
}
