//! The replay memory on disk (`replay.safetensors` and the generation before it,
//! `replay.prev.safetensors`; the tensors are listed in [`super::checkpoint`]). Resume tries
//! the current file, then the previous one, and says for each why it was not taken.

use super::checkpoint::{REPLAY, REPLAY_PREVIOUS};
use crate::replay::{Replay, ReplayContents};
use anyhow::Context;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Largest replay file read (the paper's 500,000 transitions of 16 agents fit well below).
const MAX_REPLAY_FILE_BYTES: u64 = 1 << 36;

/// What resuming did with the replay files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayRestore {
    /// The file the memory came from (`None`: the memory starts empty).
    pub from: Option<PathBuf>,
    /// Why each file tried before it (or every file) was not taken, one line each.
    pub skipped: Vec<String>,
}

/// The replay file's bytes for the checkpoint of `episodes` episodes.
pub fn replay_bytes(replay: &Replay, episodes: u64) -> anyhow::Result<Vec<u8>> {
    let c = replay.contents();
    let f32_bytes = |v: &[f32]| -> Vec<u8> { bytemuck::cast_slice(v).to_vec() };
    let frames: Vec<u8> = bytemuck::cast_slice(&c.frames).to_vec();
    let (states, actions, rewards) = (
        f32_bytes(&c.states),
        f32_bytes(&c.actions),
        f32_bytes(&c.rewards),
    );
    let episode: &[u8] = bytemuck::cast_slice(&c.episode);
    let time: &[u8] = bytemuck::cast_slice(&c.time);
    let views = vec![
        (
            "states",
            TensorView::new(Dtype::F32, vec![c.states.len()], &states)?,
        ),
        (
            "frames",
            TensorView::new(Dtype::I8, vec![c.frames.len()], &frames)?,
        ),
        (
            "actions",
            TensorView::new(Dtype::F32, vec![c.actions.len()], &actions)?,
        ),
        (
            "rewards",
            TensorView::new(Dtype::F32, vec![c.rewards.len()], &rewards)?,
        ),
        (
            "episode",
            TensorView::new(Dtype::U32, vec![c.episode.len()], episode)?,
        ),
        (
            "time",
            TensorView::new(Dtype::U32, vec![c.time.len()], time)?,
        ),
    ];
    let meta = HashMap::from([
        ("head".to_string(), c.head.to_string()),
        ("written".to_string(), c.written.to_string()),
        ("episodes".to_string(), episodes.to_string()),
    ]);
    Ok(safetensors::tensor::serialize(views, Some(meta))?)
}

/// Restores `replay` from `dir`'s replay file that belongs to the checkpoint of `episodes`:
/// the current one, else the previous one (a kill between the two writes, or a current file
/// that is corrupt). A missing, corrupt or foreign file is skipped with its reason.
pub fn load_replay(dir: &Path, replay: &mut Replay, episodes: u64) -> ReplayRestore {
    let mut skipped = Vec::new();
    for name in [REPLAY, REPLAY_PREVIOUS] {
        let path = dir.join(name);
        match load_replay_file(&path, replay, episodes) {
            Ok(()) => {
                return ReplayRestore {
                    from: Some(path),
                    skipped,
                }
            }
            Err(e) => skipped.push(format!("{}: {}", path.display(), one_line(&e))),
        }
    }
    ReplayRestore {
        from: None,
        skipped,
    }
}

fn one_line(e: &anyhow::Error) -> String {
    crate::train::config::one_line(&format!("{e:#}"))
}

fn load_replay_file(path: &Path, replay: &mut Replay, episodes: u64) -> anyhow::Result<()> {
    if !path.exists() {
        anyhow::bail!("missing");
    }
    let bytes = policy_files::io::read_input(path, MAX_REPLAY_FILE_BYTES)?;
    let st = SafeTensors::deserialize(&bytes).context("not a safetensors file")?;
    let (_, meta) = SafeTensors::read_metadata(&bytes).context("not a safetensors file")?;
    let meta = meta.metadata().clone().unwrap_or_default();
    let num = |k: &str| -> anyhow::Result<u64> {
        meta.get(k)
            .with_context(|| format!("no {k} in its metadata"))?
            .parse::<u64>()
            .with_context(|| format!("metadata {k}"))
    };
    let saved = num("episodes")?;
    if saved != episodes {
        anyhow::bail!("belongs to the checkpoint of episode {saved}, not {episodes}");
    }
    let data = |name: &str| -> anyhow::Result<&[u8]> {
        Ok(st
            .tensor(name)
            .with_context(|| format!("tensor {name}"))?
            .data())
    };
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
        head: usize::try_from(num("head")?)?,
        written: usize::try_from(num("written")?)?,
    };
    replay.restore(contents).map_err(anyhow::Error::msg)?;
    Ok(())
}
