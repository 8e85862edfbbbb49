//! `blend --from A --to B --weight W --out C`: the actor `(1 − W)·A + W·B`, the rest of `B`
//! ([`crate::blend`]). Prints what it wrote; bad input is one line and exit status 2.

use crate::blend::{blend, BlendRequest};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `blend`.
#[derive(Debug, Clone, Args)]
pub struct BlendArgs {
    /// The checkpoint at weight 0, typically a fine-tune's start.
    #[arg(long)]
    pub from: PathBuf,
    /// The checkpoint at weight 1, typically the fine-tune; the blend keeps its config and
    /// critics.
    #[arg(long)]
    pub to: PathBuf,
    /// The share of --to in the actor, in [0, 1].
    #[arg(long)]
    pub weight: f32,
    /// The blended checkpoint (written all or nothing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `blend`.
pub fn run(args: &BlendArgs) -> anyhow::Result<()> {
    let outcome = blend(&BlendRequest {
        from: args.from.clone(),
        to: args.to.clone(),
        weight: args.weight,
        out: args.out.clone(),
    })?;
    let r = &outcome.record;
    println!(
        "blended {} actor values: {:.3} × {} + {:.3} × {}",
        outcome.blended_values,
        1.0 - r.weight,
        r.from,
        r.weight,
        r.to
    );
    println!(
        "  config, critics      from {} ({} task, {} agents, episode {})",
        r.to,
        outcome.state.config.task.name(),
        outcome.state.config.agents,
        outcome.state.episodes
    );
    println!("  wrote                {}", args.out.display());
    Ok(())
}
