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
//! Every file is written to a temporary name and renamed, the replay first, so the checkpoint
//! on disk is always a complete one; a replay file whose `episodes` differs from the
//! checkpoint's is ignored on resume (the memory is then refilled by fresh collection).

use super::config::TrainConfig;
use super::metrics::EvalRecord;
use crate::ddpg::GuidedDdpg;
use crate::nn::Mlp;
use crate::replay::{Replay, ReplayContents};
use crate::BadInput;
use anyhow::Context;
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
/// Replay memory file name in a run directory.
pub const REPLAY: &str = "replay.safetensors";
/// The replay file of the checkpoint before, kept until the next checkpoint is complete: a
/// kill between writing the new replay and the new checkpoint leaves the old pair intact.
pub const REPLAY_PREVIOUS: &str = "replay.prev.safetensors";
/// Folder of the kept candidate checkpoints (`robot_selection_candidates`), one file per
/// evaluation, named by [`candidate_file`].
pub const CANDIDATES: &str = "candidates";
const META_KEY: &str = "host_trainer";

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
    Ok(t.data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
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
    let layers = net.layers().to_vec();
    for (l, layer) in layers.iter().enumerate() {
        let w = read_f32(
            st,
            &format!("{name}.{l}.weight"),
            layer.inputs * layer.outputs,
        )?;
        let b = read_f32(st, &format!("{name}.{l}.bias"), layer.outputs)?;
        net.params_mut()[layer.weights.clone()].copy_from_slice(&w);
        net.params_mut()[layer.bias.clone()].copy_from_slice(&b);
    }
    Ok(())
}

/// Writes `bytes` to `path` via a temporary file, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = tmp_path(path);
    {
        use std::io::Write;
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Saves `learner` and `state` into `dir` (and `replay`, when given).
pub fn save(
    dir: &Path,
    learner: &GuidedDdpg,
    state: &TrainState,
    replay: Option<&Replay>,
) -> anyhow::Result<()> {
    if let Some(replay) = replay {
        let (current, previous) = (dir.join(REPLAY), dir.join(REPLAY_PREVIOUS));
        if current.exists() {
            std::fs::rename(&current, &previous)
                .with_context(|| format!("renaming {}", current.display()))?;
        }
        save_replay(&current, replay, state.episodes)?;
    }
    write_checkpoint(&dir.join(CHECKPOINT), learner, state)?;
    write_atomic(
        &dir.join("checkpoint.json"),
        serde_json::to_string_pretty(state)?.as_bytes(),
    )?;
    Ok(())
}

/// Writes one checkpoint file (same format as [`CHECKPOINT`]) at `path`, atomically.
pub fn write_checkpoint(
    path: &Path,
    learner: &GuidedDdpg,
    state: &TrainState,
) -> anyhow::Result<()> {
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
    let bytes = safetensors::tensor::serialize(views, Some(meta))?;
    write_atomic(path, &bytes)
}

/// Reads a checkpoint's [`TrainState`] and its raw bytes (for [`restore`]).
pub fn read(path: &Path) -> anyhow::Result<(TrainState, Vec<u8>)> {
    let bytes = std::fs::read(path).map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
    let (_, meta) = SafeTensors::read_metadata(&bytes)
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
    Ok((state, bytes))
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
    let cfg = &state.config;
    let spec = cfg.world_spec(cfg.agents);
    let ddpg = crate::ddpg::DdpgConfig::from_train(cfg, spec.state_dim(), spec.input_len());
    let mut actor = Mlp::new(
        &ddpg.actor_spec(),
        &mut <Xoshiro256PlusPlus as rand_core::SeedableRng>::seed_from_u64(0),
    );
    load_actor(&bytes, &mut actor)?;
    Ok((state, actor))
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

fn save_replay(path: &Path, replay: &Replay, episodes: u64) -> anyhow::Result<()> {
    let c = replay.contents();
    let frames: &[u8] = bytemuck::cast_slice(&c.frames);
    let views = vec![
        (
            "states",
            TensorView::new(Dtype::F32, vec![c.states.len()], f32_bytes(&c.states))?,
        ),
        (
            "frames",
            TensorView::new(Dtype::I8, vec![c.frames.len()], frames)?,
        ),
        (
            "actions",
            TensorView::new(Dtype::F32, vec![c.actions.len()], f32_bytes(&c.actions))?,
        ),
        (
            "rewards",
            TensorView::new(Dtype::F32, vec![c.rewards.len()], f32_bytes(&c.rewards))?,
        ),
        (
            "episode",
            TensorView::new(
                Dtype::U32,
                vec![c.episode.len()],
                bytemuck::cast_slice(&c.episode),
            )?,
        ),
        (
            "time",
            TensorView::new(
                Dtype::U32,
                vec![c.time.len()],
                bytemuck::cast_slice(&c.time),
            )?,
        ),
    ];
    let meta = HashMap::from([
        ("head".to_string(), c.head.to_string()),
        ("written".to_string(), c.written.to_string()),
        ("episodes".to_string(), episodes.to_string()),
    ]);
    // serialize_to_file writes a sibling temporary file and renames it.
    safetensors::tensor::serialize_to_file(views, Some(meta), path)?;
    Ok(())
}

/// Restores `replay` from `dir`'s replay file that belongs to the checkpoint of `episodes`
/// (the current one, or the previous one when a kill came between the two writes); returns
/// whether one did.
pub fn load_replay(dir: &Path, replay: &mut Replay, episodes: u64) -> anyhow::Result<bool> {
    for name in [REPLAY, REPLAY_PREVIOUS] {
        if load_replay_file(&dir.join(name), replay, episodes)? {
            return Ok(true);
        }
    }
    Ok(false)
}

fn load_replay_file(path: &Path, replay: &mut Replay, episodes: u64) -> anyhow::Result<bool> {
    let Ok(bytes) = std::fs::read(path) else {
        return Ok(false);
    };
    let st = SafeTensors::deserialize(&bytes)?;
    let (_, meta) = SafeTensors::read_metadata(&bytes)?;
    let meta = meta.metadata().clone().unwrap_or_default();
    let num = |k: &str| -> anyhow::Result<u64> {
        Ok(meta.get(k).context("replay metadata")?.parse::<u64>()?)
    };
    if num("episodes")? != episodes {
        return Ok(false);
    }
    let data = |name: &str| -> anyhow::Result<&[u8]> { Ok(st.tensor(name)?.data()) };
    let f32s = |b: &[u8]| -> Vec<f32> {
        b.chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    };
    let u32s = |b: &[u8]| -> Vec<u32> {
        b.chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    };
    let contents = ReplayContents {
        states: f32s(data("states")?),
        frames: data("frames")?.iter().map(|&b| b as i8).collect(),
        actions: f32s(data("actions")?),
        rewards: f32s(data("rewards")?),
        episode: u32s(data("episode")?),
        time: u32s(data("time")?),
        head: num("head")? as usize,
        written: num("written")? as usize,
    };
    replay.restore(contents).map_err(anyhow::Error::msg)?;
    Ok(true)
}
