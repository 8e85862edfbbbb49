//! `inspect FILE`: validates a policy image (`.kpol`, or a `.hex` holding one at the Kilobot
//! policy region) and summarises it. A refused file is one line, `error: FILE: reason`, and
//! exit status 2 (a [`crate::BadInput`]).

use crate::export::inspect::{inspect_file, table};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `inspect`.
#[derive(Debug, Clone, Args)]
pub struct InspectArgs {
    /// The image (`.kpol`) or an Intel HEX file with the image at 0x4800.
    pub file: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `inspect` and prints the summary.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    let summary = inspect_file(&args.file)?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", table(&args.file, &summary));
    }
    Ok(())
}
