//! `firmware-vs-float` (alias `fitl`): the firmware-in-the-loop gate a lab's CI runs on a
//! policy image ([`crate::firmware_vs_float`]). Exit 1 when the firmware's return falls more
//! than `--max-loss` percent below the float one's ([`GateFailed`]); bad input (a checkpoint
//! that is not the image's source included) exits 2.

use crate::firmware_vs_float::{measure, FirmwareVsFloatRequest};
use crate::GateFailed;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `firmware-vs-float`.
#[derive(Debug, Clone, Args)]
pub struct FirmwareVsFloatArgs {
    /// The policy image (`.kpol`, or a `.hex` holding one at the Kilobot policy region).
    #[arg(long)]
    pub policy: PathBuf,
    /// Its float checkpoint (default: the source its `<stem>.manifest.json` names, by its
    /// path or its file name beside the image). Refused when its SHA-256 is not the source's.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Compare with a checkpoint that is not the image's source (or that no manifest vouches
    /// for): the figures then say nothing about the quantization.
    #[arg(long)]
    pub allow_foreign_checkpoint: bool,
    /// Robots (default: the agents the manifest says it was exported for, else the
    /// checkpoint's).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Kilobot-world episodes of each (about 2.5 % paired standard error at 100).
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Episode `k` of both runs is built from stream `k` of this seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Largest allowed loss of the firmware's return against the float one's, percent.
    #[arg(long, default_value_t = 5.0)]
    pub max_loss: f64,
    /// Print one JSON object on stdout (no progress bar).
    #[arg(long)]
    pub json: bool,
}

impl FirmwareVsFloatArgs {
    /// The library request these arguments ask for.
    pub fn request(&self) -> FirmwareVsFloatRequest {
        FirmwareVsFloatRequest {
            policy: self.policy.clone(),
            checkpoint: self.checkpoint.clone(),
            allow_foreign_checkpoint: self.allow_foreign_checkpoint,
            agents: self.agents,
            episodes: self.episodes,
            seed: self.seed,
            max_loss: self.max_loss,
            progress: !self.json,
        }
    }
}

/// Runs `firmware-vs-float`: prints the figures, and fails when the firmware loses more than
/// allowed.
pub fn run(args: &FirmwareVsFloatArgs) -> anyhow::Result<()> {
    let r = measure(&args.request())?;
    let pct = |v: Option<f64>| v.map_or("—".into(), |v| format!("{:.1} %", 100.0 * v));
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        if r.checkpoint_is_source == Some(false) {
            eprintln!(
                "warning: {} is not the checkpoint the image's manifest names as its source (--allow-foreign-checkpoint)",
                r.checkpoint.display()
            );
        }
        println!(
            "{} on {} robots of the Kilobot world, {} episodes from seed {}:",
            r.policy.display(),
            r.agents,
            r.firmware.episodes,
            r.firmware.seed
        );
        println!(
            "  firmware (int8)        {:.2} ± {:.2}",
            r.firmware.mean_return, r.firmware.std_return
        );
        println!(
            "  float in its place     {:.2} ± {:.2}  ({})",
            r.float.mean_return,
            r.float.std_return,
            r.checkpoint.display()
        );
        println!(
            "  firmware / float       {} (firmware − float {:+.2} ± {:.2} per episode, paired)",
            pct(r.firmware_to_float),
            r.firmware_minus_float,
            r.paired_standard_error
        );
        println!(
            "  {}  at most {} % below float",
            if r.pass { "PASS" } else { "FAIL" },
            r.max_loss_percent
        );
    }
    if !r.pass {
        return Err(GateFailed(format!(
            "the firmware scores {} of the float checkpoint, more than {} % below it",
            pct(r.firmware_to_float),
            r.max_loss_percent
        ))
        .into());
    }
    Ok(())
}
