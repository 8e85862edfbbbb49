//! Weight-space blends of two checkpoints of one lineage: the actor `(1 − w)·from + w·to`,
//! element by element, and everything else (critics, Adam moments, config, counters) from
//! `to`.
//!
//! # Why
//! A fine-tune over a distribution of worlds gains off its training world and can lose a
//! little on it. Interpolating the start's and the fine-tune's weights (WiSE-FT: Wortsman et
//! al., "Robust fine-tuning of zero-shot models", CVPR 2022) keeps most of both when the two
//! are one network apart by a fine-tune: the blend's return on the start's world comes back
//! toward the start's while the fine-tune's robustness stays. Both must have the same actor
//! shapes; nothing checks they share a lineage, and a blend of unrelated networks is noise.
//!
//! The blend is a checkpoint in the usual format ([`crate::train::checkpoint`]): it exports,
//! evaluates and fine-tunes like any other. Its metadata records both inputs' SHA-256 and the
//! weight ([`BlendRecord`]), so an image exported from it can be traced back.
//!
//! This module owns the arithmetic and the record. It must not train, evaluate or export.

use crate::export::manifest::sha256_hex;
use crate::train::checkpoint::{self, TrainState};
use crate::BadInput;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Where a blended checkpoint came from (in its metadata, beside the [`TrainState`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlendRecord {
    /// The checkpoint at weight 0, as given.
    pub from: String,
    /// Its SHA-256 (hex).
    pub from_sha256: String,
    /// The checkpoint at weight 1, as given; the blend's config and critics are its.
    pub to: String,
    /// Its SHA-256 (hex).
    pub to_sha256: String,
    /// `w` in `(1 − w)·from + w·to`.
    pub weight: f32,
}

/// Metadata key of the [`BlendRecord`].
pub const BLEND_KEY: &str = "host_trainer_blend";

/// One `blend` request.
#[derive(Debug, Clone)]
pub struct BlendRequest {
    /// The checkpoint at weight 0 (typically the start of a fine-tune).
    pub from: PathBuf,
    /// The checkpoint at weight 1 (typically the fine-tune).
    pub to: PathBuf,
    /// The weight of `to`, in `[0, 1]`.
    pub weight: f32,
    /// Where the blended checkpoint goes (written all or nothing).
    pub out: PathBuf,
}

/// What [`blend`] wrote.
#[derive(Debug, Clone)]
pub struct BlendOutcome {
    /// The record in the new checkpoint's metadata.
    pub record: BlendRecord,
    /// Actor values blended (actor and actor target).
    pub blended_values: usize,
    /// The new checkpoint's [`TrainState`] (`to`'s).
    pub state: TrainState,
}

/// Whether tensor `name` is one the blend interpolates: the actor and its target.
pub fn is_actor_tensor(name: &str) -> bool {
    name.starts_with("actor.") || name.starts_with("actor_target.")
}

/// Blends `from` and `to` into `out` (module docs). Bad input (an unreadable file, a weight
/// outside `[0, 1]`, actors of different shapes) is a [`BadInput`] naming the file or flag,
/// and writes nothing.
pub fn blend(req: &BlendRequest) -> anyhow::Result<BlendOutcome> {
    if !(req.weight.is_finite() && (0.0..=1.0).contains(&req.weight)) {
        return Err(BadInput(format!(
            "--weight: {} is not within [0, 1] (the share of --to in the blend)",
            req.weight
        ))
        .into());
    }
    // The same refusals as every checkpoint reader: format, a config that can train, an
    // actor of the config's shapes with every value finite.
    let read = |path: &Path| -> anyhow::Result<(TrainState, Vec<u8>)> {
        let (state, bytes) = checkpoint::read(path)?;
        checkpoint::actor_of(&state, &bytes).map_err(|e| checkpoint::in_file(path, &e))?;
        Ok((state, bytes))
    };
    let (_, from_bytes) = read(&req.from)?;
    let (state, to_bytes) = read(&req.to)?;
    let bad = |path: &Path, what: String| BadInput(format!("{}: {what}", path.display()));
    let from = SafeTensors::deserialize(&from_bytes).map_err(|e| bad(&req.from, e.to_string()))?;
    let to = SafeTensors::deserialize(&to_bytes).map_err(|e| bad(&req.to, e.to_string()))?;

    let mut names: Vec<String> = to.names().into_iter().map(str::to_string).collect();
    names.sort();
    let mut blended: Vec<(String, Vec<u8>)> = Vec::new();
    let mut blended_values = 0;
    for name in names.iter().filter(|n| is_actor_tensor(n)) {
        let b = to.tensor(name).map_err(|e| bad(&req.to, e.to_string()))?;
        let a = from.tensor(name).map_err(|_| {
            bad(
                &req.from,
                format!("has no tensor {name}: not an actor of the same shape as --to's"),
            )
        })?;
        if a.dtype() != Dtype::F32 || b.dtype() != Dtype::F32 || a.shape() != b.shape() {
            return Err(bad(
                &req.from,
                format!(
                    "tensor {name} is {:?} {:?}, --to's is {:?} {:?}: the actors must have the same shapes",
                    a.dtype(),
                    a.shape(),
                    b.dtype(),
                    b.shape()
                ),
            )
            .into());
        }
        let w = req.weight;
        let values: Vec<u8> = a
            .data()
            .chunks_exact(4)
            .zip(b.data().chunks_exact(4))
            .flat_map(|(x, y)| {
                let x = f32::from_le_bytes([x[0], x[1], x[2], x[3]]);
                let y = f32::from_le_bytes([y[0], y[1], y[2], y[3]]);
                ((1.0 - w) * x + w * y).to_le_bytes()
            })
            .collect();
        blended_values += values.len() / 4;
        blended.push((name.clone(), values));
    }
    if let Some(extra) = from
        .names()
        .into_iter()
        .find(|n| is_actor_tensor(n) && to.tensor(n).is_err())
    {
        return Err(bad(
            &req.to,
            format!("has no tensor {extra}: not an actor of the same shape as --from's"),
        )
        .into());
    }

    let record = BlendRecord {
        from: req.from.display().to_string(),
        from_sha256: sha256_hex(&from_bytes),
        to: req.to.display().to_string(),
        to_sha256: sha256_hex(&to_bytes),
        weight: req.weight,
    };
    let mut views: Vec<(String, TensorView<'_>)> = Vec::new();
    for (name, values) in &blended {
        let shape = to.tensor(name).expect("listed above").shape().to_vec();
        views.push((name.clone(), TensorView::new(Dtype::F32, shape, values)?));
    }
    for name in names.iter().filter(|n| !is_actor_tensor(n)) {
        views.push((name.clone(), to.tensor(name).expect("listed above")));
    }
    let (_, meta) =
        SafeTensors::read_metadata(&to_bytes).map_err(|e| bad(&req.to, e.to_string()))?;
    let mut metadata: HashMap<String, String> = meta.metadata().clone().unwrap_or_default();
    metadata.insert(BLEND_KEY.to_string(), serde_json::to_string(&record)?);
    let bytes = safetensors::tensor::serialize(views, Some(metadata))?;
    checkpoint::write_atomic(&req.out, &bytes)?;
    Ok(BlendOutcome {
        record,
        blended_values,
        state,
    })
}

/// The [`BlendRecord`] in checkpoint `bytes`, if it is a blend.
pub fn blend_record(bytes: &[u8]) -> Option<BlendRecord> {
    let (_, meta) = SafeTensors::read_metadata(bytes).ok()?;
    let json = meta.metadata().as_ref()?.get(BLEND_KEY)?;
    serde_json::from_str(json).ok()
}

#[cfg(test)]
mod tests;
