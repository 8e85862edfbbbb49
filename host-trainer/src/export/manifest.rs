//! `policy.manifest.json`: what a person (or a lab's flashing script) needs to know about an
//! exported image without parsing it: format, task, observation and action spec, layers,
//! size, cost, CRC, where it came from (checkpoint path and SHA-256), the export's figures,
//! when and by which tool it was made.

use super::inspect::ImageSummary;
use super::outcome::{ExportFigures, ExportOutcome};
use crate::BadInput;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Tag of this manifest layout.
pub const MANIFEST_FORMAT: &str = "kpol-manifest-1";

/// The checkpoint an image was exported from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Source {
    /// Path as given.
    pub path: PathBuf,
    /// SHA-256 of the file, hex.
    pub sha256: String,
    /// Bytes of the file.
    pub bytes: u64,
}

/// The tool that wrote the image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tool {
    /// `host-trainer`.
    pub name: &'static str,
    /// Its version.
    pub version: &'static str,
}

/// The manifest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub manifest: &'static str,
    /// The image file, as written.
    pub policy_file: PathBuf,
    /// The image (format version, task, specs, layers, bytes, MACs, CRC, fit).
    pub image: ImageSummary,
    /// The source checkpoint (absent when the actor did not come from a file).
    pub source: Option<Source>,
    /// The export's figures and goals.
    pub export: ExportFigures,
    /// When it was made, UTC, RFC 3339.
    pub created: String,
    /// Seconds since the Unix epoch at creation.
    pub created_unix: u64,
    /// Who made it.
    pub tool: Tool,
}

impl Manifest {
    /// The manifest of `report`'s image, made now.
    pub fn new(
        image: ImageSummary,
        source: Option<&Path>,
        report: &ExportOutcome,
    ) -> anyhow::Result<Self> {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        Ok(Manifest {
            manifest: MANIFEST_FORMAT,
            policy_file: report.files.policy.clone(),
            image,
            source: source.map(source_of).transpose()?,
            export: report.figures.clone(),
            created: rfc3339_utc(now),
            created_unix: now,
            tool: Tool {
                name: env!("CARGO_PKG_NAME"),
                version: env!("CARGO_PKG_VERSION"),
            },
        })
    }
}

/// Path, SHA-256 and size of a file.
pub fn source_of(path: &Path) -> anyhow::Result<Source> {
    let bytes = std::fs::read(path).map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
    Ok(Source {
        path: path.to_path_buf(),
        sha256: sha256_hex(&bytes),
        bytes: bytes.len() as u64,
    })
}

/// SHA-256 as lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `secs` since the epoch as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian, UTC).
pub fn rfc3339_utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's days-to-civil.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_and_hashes_are_the_standard_ones() {
        assert_eq!(rfc3339_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339_utc(1_798_761_599), "2026-12-31T23:59:59Z");
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
