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
    /// Its float checkpoint (default: the source its `<stem>.manifest.json` names, found as
    /// the manifest gives its path or by that file name beside the image, and checked by its
    /// SHA-256).
    pub checkpoint: Option<PathBuf>,
    /// Compare even when the checkpoint is not the image's source (its SHA-256 differs from
    /// the manifest's, or there is no manifest to tell): the result then measures another
    /// network, not the quantization.
    pub allow_foreign_checkpoint: bool,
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

/// What the manifest beside an image (`<stem>.manifest.json`) says about its source.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestSource {
    /// The manifest file.
    pub manifest: PathBuf,
    /// The source checkpoint's path as written at export.
    pub path: PathBuf,
    /// Its SHA-256 (lower-case hex).
    pub sha256: String,
    /// The agents the image was exported for (absent in the manifest: the checkpoint's).
    pub agents: Option<usize>,
}

impl ManifestSource {
    /// Where the source is: the path as the manifest gives it (relative to where export ran),
    /// else the same file name beside `image` (where a shipped folder keeps it).
    pub fn locate(&self, image: &Path) -> Option<PathBuf> {
        let beside = self.path.file_name().map(|n| image.with_file_name(n));
        std::iter::once(self.path.clone())
            .chain(beside)
            .find(|p| p.is_file())
    }

    /// Whether `checkpoint`'s SHA-256 is the source's.
    pub fn is_source(&self, checkpoint: &Path) -> anyhow::Result<bool> {
        let bytes = policy_files::io::read_input(
            checkpoint,
            crate::train::checkpoint::MAX_CHECKPOINT_BYTES,
        )
        .map_err(|e| BadInput(e.to_string()))?;
        Ok(crate::export::manifest::sha256_hex(&bytes) == self.sha256)
    }
}

/// Reads the manifest beside `image`: `Ok(None)` when there is none, an error naming the
/// manifest when it does not parse or lacks its source's path and SHA-256, or names agents
/// out of range.
pub fn manifest_source(image: &Path) -> anyhow::Result<Option<ManifestSource>> {
    let manifest = image.with_extension("manifest.json");
    if !manifest.exists() {
        return Ok(None);
    }
    let text =
        policy_files::io::read_input_text(&manifest, policy_files::io::MAX_POLICY_FILE_BYTES)
            .map_err(|e| BadInput(e.to_string()))?;
    parse_manifest_source(&manifest, &text).map(Some)
}

/// The source of the manifest `text` (read from `manifest`, named in every error).
pub fn parse_manifest_source(manifest: &Path, text: &str) -> anyhow::Result<ManifestSource> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(manifest, &e))?;
    let field = |pointer: &str| v.pointer(pointer).and_then(|x| x.as_str());
    let path = field("/source/path").ok_or_else(|| bad(manifest, &"names no source.path"))?;
    let sha256 = field("/source/sha256")
        .filter(|s| s.len() == 64 && s.bytes().all(|b| b.is_ascii_hexdigit()))
        .ok_or_else(|| bad(manifest, &"names no source.sha256 (64 hex digits)"))?;
    let agents = match v.pointer("/export/agents") {
        None => None,
        Some(a) => {
            let n = a
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .ok_or_else(|| bad(manifest, &format!("export.agents = {a}: not a count")))?;
            crate::limits::check_agents("export.agents", n).map_err(|e| bad(manifest, &e))?;
            Some(n)
        }
    };
    Ok(ManifestSource {
        manifest: manifest.to_path_buf(),
        path: PathBuf::from(path),
        sha256: sha256.to_ascii_lowercase(),
        agents,
    })
}

/// The checkpoint to compare with, and whether it is the image's source (by SHA-256; `None`
/// without a manifest). A checkpoint that is not the source, or that no manifest vouches
/// for, is refused unless `allow_foreign_checkpoint`.
fn checkpoint_for(
    args: &FirmwareVsFloatRequest,
    manifest: Option<&ManifestSource>,
) -> anyhow::Result<(PathBuf, Option<bool>)> {
    let allow = "pass --allow-foreign-checkpoint to compare anyway";
    let Some(m) = manifest else {
        let Some(c) = &args.checkpoint else {
            return Err(BadInput(format!(
                "{}: no manifest beside the image ({}) names its checkpoint: give --checkpoint",
                args.policy.display(),
                args.policy.with_extension("manifest.json").display()
            ))
            .into());
        };
        if !args.allow_foreign_checkpoint {
            return Err(BadInput(format!(
                "{}: no manifest beside the image ({}) to confirm that {} is its source: {allow}",
                args.policy.display(),
                args.policy.with_extension("manifest.json").display(),
                c.display()
            ))
            .into());
        }
        return Ok((c.clone(), None));
    };
    let checkpoint = match &args.checkpoint {
        Some(c) => c.clone(),
        None => m.locate(&args.policy).ok_or_else(|| {
            BadInput(format!(
                "{}: its source {} does not exist (nor beside the image): give --checkpoint",
                m.manifest.display(),
                m.path.display()
            ))
        })?,
    };
    let is_source = m.is_source(&checkpoint)?;
    if !is_source && !args.allow_foreign_checkpoint {
        return Err(BadInput(format!(
            "{}: not the image's source (its SHA-256 differs from the one {} gives for {}): {allow}",
            checkpoint.display(),
            m.manifest.display(),
            m.path.display()
        ))
        .into());
    }
    Ok((checkpoint, Some(is_source)))
}

/// Measures the image against its checkpoint (no printing).
pub fn measure(args: &FirmwareVsFloatRequest) -> anyhow::Result<FirmwareVsFloatReport> {
    crate::limits::check_count("--episodes", args.episodes, crate::limits::MAX_EPISODES)?;
    if let Some(agents) = args.agents {
        crate::limits::check_agents("--agents", agents)?;
    }
    if !(0.0..=100.0).contains(&args.max_loss) {
        return Err(BadInput(format!(
            "--max-loss {}: not a percentage in [0, 100]",
            args.max_loss
        ))
        .into());
    }
    let bytes =
        policy_files::io::read_policy_image(&args.policy).map_err(|e| BadInput(e.to_string()))?;
    let view = PolicyView::parse(bytes.as_slice()).map_err(|e| bad(&args.policy, &e))?;
    let kind = view.meta().task;
    check_image(&bytes, kind).map_err(|e| bad(&args.policy, &e))?;
    let manifest = manifest_source(&args.policy)?;
    let (checkpoint, checkpoint_is_source) = checkpoint_for(args, manifest.as_ref())?;
    let (config, actor) = load_checkpoint_actor(&checkpoint)?;
    if config.task.kind() != kind {
        let e = format!("a {:?} checkpoint for a {kind:?} image", config.task.kind());
        return Err(bad(&checkpoint, &e));
    }
    let agents = args
        .agents
        .or(manifest.as_ref().and_then(|m| m.agents))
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
