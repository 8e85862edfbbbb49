//! Firmware against float, the gate a lab's CI runs on a policy image (`firmware-vs-float`):
//! the image runs as firmware on every robot of the Kilobot world, then its float checkpoint
//! runs in the int8 network's place on the same episodes, with the rest of the firmware
//! unchanged (`sim_harness::kilobot::evaluate_acting`). [`measure`] says whether the firmware's
//! return stays within `max_loss` percent of the float one's; bad input (an unreadable image, a
//! checkpoint that does not fit it) is a [`BadInput`].

use crate::export::kilobot_for;
use crate::export::measure::StepBar;
use crate::export::outcome::{paired, ratio, KilobotFigures};
use crate::runs_report::cross;
use crate::train::checkpoint::load_checkpoint_actor;
use crate::train::config::Task;
use crate::BadInput;
use policy_format::PolicyView;
use serde::Serialize;
use sim_harness::kilobot::eval::check_image;
use sim_harness::kilobot::{evaluate_acting, Acting, EvalError, KilobotConfig};
use std::path::{Path, PathBuf};

/// What to compare.
#[derive(Debug, Clone, PartialEq)]
pub struct FirmwareVsFloatRequest {
    /// The policy image (`.kpol`).
    pub policy: PathBuf,
    /// Its float checkpoint (default: the source its `<stem>.manifest.json` names, else
    /// `<stem>.safetensors` beside the image).
    pub checkpoint: Option<PathBuf>,
    /// Robots (default: the agents the manifest says it was exported for, else the
    /// checkpoint's).
    pub agents: Option<usize>,
    /// Kilobot-world episodes of each.
    pub episodes: usize,
    /// Episode `k` of both runs is built from stream `k` of this seed.
    pub seed: u64,
    /// Largest allowed loss of the firmware's return against the float one's, percent.
    pub max_loss: f64,
    /// Report progress on stderr ([`crate::progress`]).
    pub progress: bool,
}

/// What the comparison measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FirmwareVsFloatReport {
    /// The image.
    pub policy: PathBuf,
    /// The float checkpoint.
    pub checkpoint: PathBuf,
    /// Whether the checkpoint is the one the image's manifest names as its source (by
    /// SHA-256; absent without a manifest).
    pub checkpoint_is_source: Option<bool>,
    /// Task.
    pub task: Task,
    /// Robots.
    pub agents: usize,
    /// The firmware (int8 network).
    pub firmware: KilobotFigures,
    /// The float checkpoint in its place, same episodes.
    pub float: KilobotFigures,
    /// `firmware.mean_return / float.mean_return` (absent unless the float return is positive).
    pub firmware_to_float: Option<f64>,
    /// Mean per-episode firmware − float return.
    pub firmware_minus_float: f64,
    /// Its standard error (episodes are paired by seed).
    pub paired_standard_error: f64,
    /// The allowed loss, percent.
    pub max_loss_percent: f64,
    /// Whether the firmware kept at least `100 − max_loss` percent of the float return.
    pub pass: bool,
}

fn bad(path: &Path, e: &dyn std::fmt::Display) -> anyhow::Error {
    BadInput(format!("{}: {e}", path.display())).into()
}

/// The manifest beside `image` (`<stem>.manifest.json`), if it parses.
fn manifest(image: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(image.with_extension("manifest.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// `--checkpoint`, else the manifest's source if it exists, else `<stem>.safetensors`.
fn checkpoint_for(args: &FirmwareVsFloatRequest, manifest: Option<&serde_json::Value>) -> PathBuf {
    if let Some(c) = &args.checkpoint {
        return c.clone();
    }
    manifest
        .and_then(|m| m.pointer("/source/path"))
        .and_then(|v| v.as_str())
        .map(PathBuf::from)
        .filter(|p| p.is_file())
        .unwrap_or_else(|| args.policy.with_extension("safetensors"))
}

/// Measures the image against its checkpoint (no printing).
pub fn measure(args: &FirmwareVsFloatRequest) -> anyhow::Result<FirmwareVsFloatReport> {
    if args.episodes == 0 || args.agents == Some(0) {
        return Err(BadInput("episodes and agents must be at least 1".into()).into());
    }
    if !(0.0..=100.0).contains(&args.max_loss) {
        return Err(BadInput(format!("--max-loss {} is not a percentage", args.max_loss)).into());
    }
    let bytes = std::fs::read(&args.policy).map_err(|e| bad(&args.policy, &e))?;
    let view = PolicyView::parse(bytes.as_slice()).map_err(|e| bad(&args.policy, &e))?;
    let kind = view.meta().task;
    check_image(&bytes, kind).map_err(|e| bad(&args.policy, &e))?;
    let manifest = manifest(&args.policy);
    let checkpoint = checkpoint_for(args, manifest.as_ref());
    let (config, actor) = load_checkpoint_actor(&checkpoint).map_err(|e| bad(&checkpoint, &e))?;
    let checkpoint_is_source = manifest
        .as_ref()
        .and_then(|m| m.pointer("/source/sha256")?.as_str().map(str::to_owned))
        .map(|sha| {
            std::fs::read(&checkpoint).is_ok_and(|b| crate::export::manifest::sha256_hex(&b) == sha)
        });
    if config.task.kind() != kind {
        let e = format!("a {:?} checkpoint for a {kind:?} image", config.task.kind());
        return Err(bad(&checkpoint, &e));
    }
    let agents = args
        .agents
        .or_else(|| {
            let a = manifest.as_ref()?.pointer("/export/agents")?.as_u64()?;
            usize::try_from(a).ok()
        })
        .unwrap_or(config.agents);
    let spec = cross::spec(&config, agents);
    let world = kilobot_for(KilobotConfig::default(), &spec)?;
    let mlp = actor.to_float_mlp();
    let bar = crate::progress::bar(
        2 * args.episodes as u64 * world.episode_steps as u64,
        "firmware-vs-float {bar:30} {pos}/{len} swarm steps [{elapsed_precise}, eta {eta}]",
        args.progress,
    )?;
    let run = (agents, args.episodes, args.seed);
    let kilobot = |acting| {
        evaluate_acting(&bytes, acting, &world, kind, run, &mut StepBar(&bar)).map_err(
            |e| match e {
                EvalError::Actor(e) => bad(&checkpoint, &e),
                e => anyhow::anyhow!("Kilobot world: {e}"),
            },
        )
    };
    let (firmware, firmware_episodes) = kilobot(Acting::Firmware)?;
    let (float, float_episodes) = kilobot(Acting::Float(&mlp))?;
    bar.finish_and_clear();
    let returns = |e: &[sim_harness::kilobot::EpisodeReport]| e.iter().map(|r| r.ret).collect();
    let (a, b): (Vec<f64>, Vec<f64>) = (returns(&float_episodes), returns(&firmware_episodes));
    let (firmware_minus_float, paired_standard_error) = paired(&a, &b);
    let firmware_to_float = ratio(firmware.mean_return, float.mean_return);
    let floor = float.mean_return - args.max_loss / 100.0 * float.mean_return.abs();
    Ok(FirmwareVsFloatReport {
        policy: args.policy.clone(),
        checkpoint,
        checkpoint_is_source,
        task: Task::from_kind(kind),
        agents,
        pass: firmware.mean_return >= floor,
        firmware: KilobotFigures::from_report(&firmware),
        float: KilobotFigures::from_report(&float),
        firmware_to_float,
        firmware_minus_float,
        paired_standard_error,
        max_loss_percent: args.max_loss,
    })
}
