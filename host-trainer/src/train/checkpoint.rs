//! Checkpoints: `checkpoint.safetensors` (networks, targets, Adam moments, and the trainer's
//! counters, RNG states and config as JSON in the safetensors metadata), a readable copy of that
//! JSON in `checkpoint.json`, and optionally the replay memory in `replay.safetensors`.
//!
//! # Tensor names (all little-endian; numpy: `safetensors.numpy.load_file`)
//! - `{net}.{l}.weight` F32 `[out, in]` and `{net}.{l}.bias` F32 `[out]` for every layer `l`
//!   (input side first) of `net` ∈ `actor`, `critic`, `actor_target`, `critic_target`. Hidden
//!   layers are followed by ELU, the last is linear: PyTorch's `nn.Linear` layout, so
//!   `actor.{l}.weight` loads into `nn.Sequential(Linear, ELU, ..., Linear)` (indices `2l`).
//!   The actor's input is one agent's history (η frames, oldest first, dequantized), its output
//!   `[a_r, a_phi]` before clamping to `[0, 1] × [−π, π]`.
//! - with `twin_critics`, also `critic2` and `critic2_target` (same layout as `critic`).
//! - `adam.{actor,critic}.{m,v}` F32 `[P]` (and `adam.critic2.*` with twin critics): Adam
//!   moments over the flat parameters (per layer: weight row-major, then bias).
//! - metadata key `host_trainer`: the [`TrainState`] JSON (format `host-trainer-checkpoint-1`).
//!
//! `best.safetensors` has the same format: the learner as it stood at the evaluation with the
//! best headline figure so far (its last `evals` entry is that evaluation).
//!
//! `replay.safetensors` holds `states`, `frames` (I8), `actions`, `rewards`, `episode` and
//! `time` (U32) with metadata `head`, `written` and `episodes` (the checkpoint it belongs to).
//!
//! The files of one checkpoint are staged beside their destinations and renamed into place
//! together, the replay first ([`policy_files::io::Outputs`]), so the checkpoint on disk is
//! always a complete one and a failed write (a full disk) leaves no temporary file; a replay
//! file whose `episodes` differs from the checkpoint's is skipped on resume, and so is a
//! corrupt one, for the previous generation (`replay.prev.safetensors`) or else fresh
//! collection ([`super::replay_file`]).
//!
//! Loading refuses what could not have come from a run: metadata whose config is out of range
//! (`agents = 0`), and weights that are NaN or infinite. Every error names the file.

use super::config::TrainConfig;
use super::metrics::EvalRecord;
use crate::ddpg::GuidedDdpg;
use crate::nn::Mlp;
use crate::replay::Replay;
use crate::BadInput;
use anyhow::Context;
use policy_files::io::Outputs;
use rand_xoshiro::Xoshiro256PlusPlus;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Format tag of [`TrainState`].
pub const FORMAT: &str = "host-trainer-checkpoint-1";
/// Checkpoint file name in a run directory.
pub const CHECKPOINT: &str = "checkpoint.safetensors";
/// The checkpoint whose actor scored best at an evaluation (same format; for export).
pub const BEST: &str = "best.safetensors";
/// The checkpoint before the current one (same format), kept until the next is complete, so
/// a resume can fall back to it (with `replay.prev.safetensors`) when the current one is
/// missing or corrupt.
pub const CHECKPOINT_PREVIOUS: &str = "checkpoint.prev.safetensors";
/// Replay memory file name in a run directory.
pub const REPLAY: &str = "replay.safetensors";
/// The replay file of the checkpoint before, kept until the next checkpoint is complete: a
/// kill between writing the new replay and the new checkpoint leaves the old pair intact.
pub const REPLAY_PREVIOUS: &str = "replay.prev.safetensors";
/// Folder of the kept candidate checkpoints (`robot_selection_candidates`), one file per
/// evaluation, named by [`candidate_file`].
pub const CANDIDATES: &str = "candidates";
const META_KEY: &str = "host_trainer";
/// Largest checkpoint read (the paper preset's networks and Adam moments take about 60 MB).
pub const MAX_CHECKPOINT_BYTES: u64 = 1 << 32;

pub use super::replay_file::{load_replay, ReplayRestore};

/// The candidate checkpoint of the evaluation after `episode` episodes.
pub fn candidate_file(episode: u64) -> String {
    format!("episode-{episode:07}.safetensors")
}

/// The candidate checkpoints in `run_dir`, by episode (none when the run kept none).
pub fn candidates(run_dir: &Path) -> anyhow::Result<Vec<(u64, PathBuf)>> {
    let dir = run_dir.join(CANDIDATES);
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("listing {}", dir.display())),
    };
    let mut found = Vec::new();
    for entry in entries {
        let path = entry?.path();
        let episode = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("episode-"))
            .and_then(|n| n.strip_suffix(".safetensors"))
            .and_then(|n| n.parse::<u64>().ok());
        if let Some(episode) = episode {
            found.push((episode, path));
        }
    }
    found.sort();
    Ok(found)
}

/// Everything about a run that is not a tensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// [`FORMAT`].
    pub format: String,
    /// The resolved config.
    pub config: TrainConfig,
    /// Episodes completed.
    pub episodes: u64,
    /// Lockstep batches of episodes completed.
    pub batch_episodes: u64,
    /// Transitions collected.
    pub transitions: u64,
    /// Learner updates applied.
    pub updates: u64,
    /// Adam steps of the actor and the critic.
    pub adam_steps: [u64; 2],
    /// Wall-clock seconds trained (summed over sessions).
    pub wall_s: f64,
    /// Exploration noise and warm-up actions.
    pub noise_rng: Xoshiro256PlusPlus,
    /// Replay sampling.
    pub sample_rng: Xoshiro256PlusPlus,
    /// Every evaluation so far (`metrics.jsonl` is rewritten from these on resume).
    pub evals: Vec<EvalRecord>,
    /// The random policy's headline figure on the evaluation episodes (plot reference).
    pub random_baseline: f64,
}

fn f32_bytes(v: &[f32]) -> &[u8] {
    bytemuck::cast_slice(v)
}

fn read_f32(st: &SafeTensors<'_>, name: &str, len: usize) -> anyhow::Result<Vec<f32>> {
    let t = st
        .tensor(name)
        .map_err(|e| BadInput(format!("checkpoint: tensor {name}: {e}")))?;
    if t.dtype() != Dtype::F32 || t.data().len() != 4 * len {
        return Err(BadInput(format!(
            "checkpoint: tensor {name} is {:?} {:?}, expected F32 with {len} values",
            t.dtype(),
            t.shape()
        ))
        .into());
    }
    let values: Vec<f32> = t
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let bad = values.iter().filter(|v| !v.is_finite()).count();
    if bad > 0 {
        return Err(BadInput(format!(
            "checkpoint: tensor {name} holds {bad} NaN or infinite values of {len}: not a trained network"
        ))
        .into());
    }
    Ok(values)
}

fn net_views<'a>(name: &str, net: &'a Mlp, out: &mut Vec<(String, TensorView<'a>)>) {
    for (l, layer) in net.layers().iter().enumerate() {
        let w = TensorView::new(
            Dtype::F32,
            vec![layer.outputs, layer.inputs],
            f32_bytes(net.weights(l)),
        )
        .expect("weight shape matches");
        let b = TensorView::new(Dtype::F32, vec![layer.outputs], f32_bytes(net.bias(l)))
            .expect("bias shape matches");
        out.push((format!("{name}.{l}.weight"), w));
        out.push((format!("{name}.{l}.bias"), b));
    }
}

fn load_net(st: &SafeTensors<'_>, name: &str, net: &mut Mlp) -> anyhow::Result<()> {
    load_net_widened(st, name, net, None)
}

/// [`load_net`], where `widen = Some((at, count))` says the net's first layer has `count`
/// more inputs than the checkpoint's, starting at input `at`: their weights start at zero.
fn load_net_widened(
    st: &SafeTensors<'_>,
    name: &str,
    net: &mut Mlp,
    widen: Option<(usize, usize)>,
) -> anyhow::Result<()> {
    let layers = net.layers().to_vec();
    for (l, layer) in layers.iter().enumerate() {
        let (at, count) = widen.filter(|_| l == 0).unwrap_or((0, 0));
        let stored = layer.inputs.checked_sub(count).ok_or_else(|| {
            BadInput(format!(
                "checkpoint: {name} has {} inputs, fewer than the {count} added",
                layer.inputs
            ))
        })?;
        let w = read_f32(st, &format!("{name}.{l}.weight"), stored * layer.outputs)?;
        let w: Vec<f32> = if count == 0 {
            w
        } else {
            w.chunks_exact(stored)
                .flat_map(|row| {
                    let (head, tail) = row.split_at(at.min(stored));
                    head.iter()
                        .copied()
                        .chain(std::iter::repeat_n(0.0, count))
                        .chain(tail.iter().copied())
                })
                .collect()
        };
        let b = read_f32(st, &format!("{name}.{l}.bias"), layer.outputs)?;
        net.params_mut()[layer.weights.clone()].copy_from_slice(&w);
        net.params_mut()[layer.bias.clone()].copy_from_slice(&b);
    }
    Ok(())
}

/// Writes `bytes` to `path` all or nothing ([`policy_files::io::write_atomic`]); the error
/// names the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    Ok(policy_files::io::write_atomic(path, bytes)?)
}

/// Saves `learner` and `state` into `dir` (and `replay`, when given): every file staged first,
/// then the current replay file becomes the previous generation and the new files are
/// renamed into place, so a failed write leaves the last checkpoint as it was.
pub fn save(
    dir: &Path,
    learner: &GuidedDdpg,
    state: &TrainState,
    replay: Option<&Replay>,
) -> anyhow::Result<()> {
    let mut out = Outputs::new();
    if let Some(replay) = replay {
        out.write(
            &dir.join(REPLAY),
            &super::replay_file::replay_bytes(replay, state.episodes)?,
        )?;
    }
    out.write(&dir.join(CHECKPOINT), &checkpoint_bytes(learner, state)?)?;
    out.write(
        &dir.join("checkpoint.json"),
        serde_json::to_string_pretty(state)?.as_bytes(),
    )?;
    let mut generations = vec![(CHECKPOINT, CHECKPOINT_PREVIOUS)];
    if replay.is_some() {
        generations.push((REPLAY, REPLAY_PREVIOUS));
    }
    for (name, prev) in generations {
        let (current, previous) = (dir.join(name), dir.join(prev));
        if current.exists() {
            std::fs::rename(&current, &previous).map_err(|e| {
                anyhow::anyhow!(
                    "{}: renaming to {}: {e}",
                    current.display(),
                    previous.display()
                )
            })?;
        }
    }
    out.commit()?;
    Ok(())
}

/// Writes one checkpoint file (same format as [`CHECKPOINT`]) at `path`, atomically.
pub fn write_checkpoint(
    path: &Path,
    learner: &GuidedDdpg,
    state: &TrainState,
) -> anyhow::Result<()> {
    write_atomic(path, &checkpoint_bytes(learner, state)?)
}

/// The bytes of one checkpoint file.
fn checkpoint_bytes(learner: &GuidedDdpg, state: &TrainState) -> anyhow::Result<Vec<u8>> {
    let mut views = Vec::new();
    net_views("actor", learner.actor(), &mut views);
    net_views("critic", learner.critic(), &mut views);
    net_views("actor_target", learner.actor_target(), &mut views);
    net_views("critic_target", learner.critic_target(), &mut views);
    let (aopt, copt) = learner.optimisers();
    let mut optimisers = vec![("actor", aopt), ("critic", copt)];
    if let Some((critic2, target2, opt2)) = learner.twin() {
        net_views("critic2", critic2, &mut views);
        net_views("critic2_target", target2, &mut views);
        optimisers.push(("critic2", opt2));
    }
    for (name, opt) in optimisers {
        let (m, v) = opt.moments();
        for (k, x) in [("m", m), ("v", v)] {
            views.push((
                format!("adam.{name}.{k}"),
                TensorView::new(Dtype::F32, vec![x.len()], f32_bytes(x))?,
            ));
        }
    }
    let json = serde_json::to_string(state)?;
    let meta = HashMap::from([(META_KEY.to_string(), json.clone())]);
    Ok(safetensors::tensor::serialize(views, Some(meta))?)
}

/// Reads a checkpoint's [`TrainState`] and its raw bytes (for [`restore`]); every error
/// names `path`.
pub fn read(path: &Path) -> anyhow::Result<(TrainState, Vec<u8>)> {
    let bytes = policy_files::io::read_input(path, MAX_CHECKPOINT_BYTES)
        .map_err(|e| BadInput(e.to_string()))?;
    let state = parse_state(&bytes, path)?;
    Ok((state, bytes))
}

/// The [`TrainState`] in the metadata of checkpoint `bytes` (read from `path`, which every
/// error names), refused unless its format is [`FORMAT`] and its config is one that can train
/// ([`TrainConfig::validate`]). The tensors are not checked here; loading them checks their
/// shapes and values. Any bytes give `Ok` or a [`BadInput`], never a panic (a fuzz target).
pub fn parse_state(bytes: &[u8], path: &Path) -> anyhow::Result<TrainState> {
    let (_, meta) = SafeTensors::read_metadata(bytes)
        .map_err(|e| BadInput(format!("{}: not a safetensors file: {e}", path.display())))?;
    let json = meta
        .metadata()
        .as_ref()
        .and_then(|m| m.get(META_KEY))
        .ok_or_else(|| BadInput(format!("{}: no {META_KEY} metadata", path.display())))?;
    let state: TrainState = serde_json::from_str(json)
        .map_err(|e| BadInput(format!("{}: bad metadata: {e}", path.display())))?;
    if state.format != FORMAT {
        return Err(BadInput(format!(
            "{}: format {:?}, expected {FORMAT:?}",
            path.display(),
            state.format
        ))
        .into());
    }
    state.config.validate().map_err(|e| {
        BadInput(format!(
            "{}: its metadata does not describe a run: {e}",
            path.display()
        ))
    })?;
    Ok(state)
}

/// `e` about the checkpoint at `path`, with the file named (a [`BadInput`]).
pub fn in_file(path: &Path, e: &anyhow::Error) -> anyhow::Error {
    let text = e.to_string();
    let text = text.strip_prefix("checkpoint: ").unwrap_or(&text);
    BadInput(format!("{}: {text}", path.display())).into()
}

/// Loads only the actor of a checkpoint (evaluation).
pub fn load_actor(bytes: &[u8], actor: &mut Mlp) -> anyhow::Result<()> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| BadInput(format!("checkpoint: {e}")))?;
    load_net(&st, "actor", actor)
}

/// A checkpoint's config and actor.
pub fn load_checkpoint_actor(path: &Path) -> anyhow::Result<(TrainConfig, Mlp)> {
    let (state, actor) = load_checkpoint_state_actor(path)?;
    Ok((state.config, actor))
}

/// A checkpoint's whole trainer state (config, counters, evaluations) and its actor.
pub fn load_checkpoint_state_actor(path: &Path) -> anyhow::Result<(TrainState, Mlp)> {
    let (state, bytes) = read(path)?;
    let actor = actor_of(&state, &bytes).map_err(|e| in_file(path, &e))?;
    Ok((state, actor))
}

/// The actor of checkpoint `bytes`, whose metadata is `state`: shaped by its config, every
/// value checked finite.
pub fn actor_of(state: &TrainState, bytes: &[u8]) -> anyhow::Result<Mlp> {
    let cfg = &state.config;
    let spec = cfg.world_spec(cfg.agents);
    let ddpg = crate::ddpg::DdpgConfig::from_train(cfg, spec.state_dim(), spec.input_len());
    let mut actor = Mlp::new(
        &ddpg.actor_spec(),
        &mut <Xoshiro256PlusPlus as rand_core::SeedableRng>::seed_from_u64(0),
    );
    load_actor(bytes, &mut actor)?;
    Ok(actor)
}

/// Loads only the actor and its target from a checkpoint into `learner`, leaving the critics
/// fresh: the start of a run on another swarm size (the actor reads one agent's history,
/// whatever M is; the critic reads all M agents' state and actions).
pub fn warm_start_actor(bytes: &[u8], learner: &mut GuidedDdpg) -> anyhow::Result<()> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| BadInput(format!("checkpoint: {e}")))?;
    let parts = learner.parts_mut();
    load_net(&st, "actor", parts.actor)?;
    load_net(&st, "actor_target", parts.actor_target)?;
    Ok(())
}

/// Restores every network and optimiser of `learner` (built from the same config) from
/// checkpoint bytes.
pub fn restore(bytes: &[u8], state: &TrainState, learner: &mut GuidedDdpg) -> anyhow::Result<()> {
    warm_start(bytes, learner)?;
    let st = SafeTensors::deserialize(bytes).map_err(|e| BadInput(format!("checkpoint: {e}")))?;
    let parts = learner.parts_mut();
    let mut optimisers = vec![
        ("actor", parts.actor_opt, state.adam_steps[0]),
        ("critic", parts.critic_opt, state.adam_steps[1]),
    ];
    if let Some((_, _, opt2)) = parts.twin {
        // The twin steps with the critic, so it has taken as many steps.
        optimisers.push(("critic2", opt2, state.adam_steps[1]));
    }
    for (name, opt, steps) in optimisers {
        let len = opt.moments().0.len();
        let m = read_f32(&st, &format!("adam.{name}.m"), len)?;
        let v = read_f32(&st, &format!("adam.{name}.v"), len)?;
        opt.restore(&m, &v, steps).map_err(BadInput)?;
    }
    learner.set_updates(state.updates);
    Ok(())
}

/// [`warm_start`] into critics whose state has `count` more values, from index `at`, than the
/// checkpoint's (a `critic_motors` run from a checkpoint without): the new inputs start with
/// zero weights, so the critics compute exactly what the checkpoint's did until they learn to
/// use them.
pub fn warm_start_widened(
    bytes: &[u8],
    learner: &mut GuidedDdpg,
    at: usize,
    count: usize,
) -> anyhow::Result<()> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| BadInput(format!("checkpoint: {e}")))?;
    let parts = learner.parts_mut();
    let widen = Some((at, count));
    load_net(&st, "actor", parts.actor)?;
    load_net(&st, "actor_target", parts.actor_target)?;
    load_net_widened(&st, "critic", parts.critic, widen)?;
    load_net_widened(&st, "critic_target", parts.critic_target, widen)?;
    if let Some((critic2, target2, _)) = parts.twin {
        if st.names().iter().any(|n| n.starts_with("critic2.")) {
            load_net_widened(&st, "critic2", critic2, widen)?;
            load_net_widened(&st, "critic2_target", target2, widen)?;
        }
    }
    Ok(())
}

/// Loads the four networks of a checkpoint (six with twin critics, when it has them) into
/// `learner` (built for the same shapes) and leaves its optimisers and counters fresh: the
/// start of a fine-tuning run.
pub fn warm_start(bytes: &[u8], learner: &mut GuidedDdpg) -> anyhow::Result<()> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| BadInput(format!("checkpoint: {e}")))?;
    let parts = learner.parts_mut();
    load_net(&st, "actor", parts.actor)?;
    load_net(&st, "critic", parts.critic)?;
    load_net(&st, "actor_target", parts.actor_target)?;
    load_net(&st, "critic_target", parts.critic_target)?;
    if let Some((critic2, target2, _)) = parts.twin {
        // A checkpoint trained with one critic leaves the second one fresh.
        if st.names().iter().any(|n| n.starts_with("critic2.")) {
            load_net(&st, "critic2", critic2)?;
            load_net(&st, "critic2_target", target2)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
