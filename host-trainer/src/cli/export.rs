//! `export`: a checkpoint's actor → a calibrated int8 image (`.kpol`) with its report and
//! manifest and export record (`<stem>.report.json`), and on request an Intel HEX for the Kilobot policy region, a firmware+policy HEX
//! and a C header (the steps and files are in [`crate::export`]).

use crate::export::{self, BiasCorrection, ExportOptions};
use crate::train::checkpoint::load_checkpoint_actor;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `export`.
#[derive(Debug, Clone, Args)]
pub struct ExportArgs {
    /// The training checkpoint (`best.safetensors` or `checkpoint.safetensors`).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// The image file; the export record (`<stem>.report.json`), manifest (`<stem>.manifest.json`)
    /// and the optional files go beside it.
    #[arg(long, default_value = "policy.kpol")]
    pub out: PathBuf,
    /// Also write `<stem>.hex`: the image as Intel HEX at the Kilobot policy region (0x4800).
    #[arg(long)]
    pub hex: bool,
    /// Also write `<stem>.h`: the image as a `PROGMEM` C array.
    #[arg(long)]
    pub c_header: bool,
    /// A firmware Intel HEX to merge with the policy into `<stem>.combined.hex` (also writes
    /// `<stem>.hex`); refused when the firmware reaches into the policy region.
    #[arg(long)]
    pub firmware_hex: Option<PathBuf>,
    /// Paper-world episodes whose histories calibrate the activation ranges (default: try
    /// 16, 64 and 256 and keep the image with the best int8 return on `--validation-episodes`
    /// separate episodes).
    #[arg(long)]
    pub calibration_episodes: Option<usize>,
    /// Validation episodes per calibration candidate.
    #[arg(long, default_value_t = export::DEFAULT_VALIDATION_EPISODES)]
    pub validation_episodes: usize,
    /// Whether the int8 biases absorb the mean int8 error each layer shows on the calibration
    /// histories: `search` tries each calibration both ways and keeps what validates best.
    #[arg(long, value_enum, default_value = "search")]
    pub bias_correction: BiasCorrection,
    /// The same as `--bias-correction off`.
    #[arg(long, conflicts_with = "bias_correction")]
    pub no_bias_correction: bool,
    /// Held-out paper-world episodes for the float and int8 returns and the action errors.
    #[arg(long, default_value_t = export::DEFAULT_EVAL_EPISODES)]
    pub eval_episodes: usize,
    /// Kilobot-world episodes of the image as firmware (0: skip).
    #[arg(long, default_value_t = export::DEFAULT_KILOBOT_EPISODES)]
    pub kilobot_episodes: usize,
    /// Seed of the held-out and Kilobot episodes (calibration uses a salted copy).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Agents in both worlds (default: the checkpoint's).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Print the export record as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

impl ExportArgs {
    /// The library options these arguments ask for.
    pub fn options(&self) -> ExportOptions {
        ExportOptions {
            hex: self.hex,
            c_header: self.c_header,
            firmware_hex: self.firmware_hex.clone(),
            calibration_episodes: self
                .calibration_episodes
                .unwrap_or(export::DEFAULT_CALIBRATION_EPISODES),
            calibration_search: match self.calibration_episodes {
                Some(_) => Vec::new(),
                None => export::DEFAULT_CALIBRATION_SEARCH.to_vec(),
            },
            validation_episodes: self.validation_episodes,
            bias_correction: if self.no_bias_correction {
                BiasCorrection::Off
            } else {
                self.bias_correction
            },
            eval_episodes: self.eval_episodes,
            kilobot_episodes: self.kilobot_episodes,
            seed: self.seed,
            agents: self.agents,
            source: Some(self.checkpoint.clone()),
            progress: true,
            ..ExportOptions::new(self.out.clone())
        }
    }
}

/// Runs `export` and prints what it wrote and measured.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    let (cfg, actor) = load_checkpoint_actor(&args.checkpoint)?;
    let report = export::export(&actor, &cfg, &args.options())?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", report.table());
    }
    Ok(())
}
