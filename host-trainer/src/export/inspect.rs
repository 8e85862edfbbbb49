//! `inspect`: reads a policy image from a `.kpol` or `.hex` file and lays its summary
//! ([`policy_files::summary`]) out as a table.

use crate::BadInput;
pub use policy_files::summary::*;
use std::path::Path;

/// The image bytes of `path`, `.kpol` or Intel HEX alike
/// ([`policy_files::io::read_policy_image`]; FIFOs and devices are refused up front).
/// Unreadable files are [`BadInput`] `FILE: reason`.
pub fn read_image(path: &Path) -> anyhow::Result<Vec<u8>> {
    policy_files::io::read_policy_image(path).map_err(|e| BadInput(e.to_string()).into())
}

/// [`read_image`] then [`summarize`]; every refusal is [`BadInput`] `FILE: reason`.
pub fn inspect_file(path: &Path) -> anyhow::Result<ImageSummary> {
    let bytes = read_image(path)?;
    summarize(&bytes).map_err(|e| BadInput(format!("{}: {e}", path.display())).into())
}

/// The summary as a table for people.
pub fn table(path: &Path, s: &ImageSummary) -> String {
    let o = &s.observation;
    let mut out = format!(
        "{}: valid policy image, format version {}\n",
        path.display(),
        s.format_version
    );
    let mut row = |k: &str, v: String| out.push_str(&format!("  {k:<22} {v}\n"));
    row("task", s.task.into());
    row(
        "observation",
        format!(
            "K = {} bins, η = {} frames of {} ({} inputs), d = {} u = {} mm, σ = {} u",
            o.bins, o.history, o.frame_len, o.input_len, o.comm_radius, o.comm_radius_mm, o.sigma
        ),
    );
    row(
        "actions",
        format!(
            "a_r in [0, {}], a_phi in [-{:.4}, {:.4}]",
            s.action.r_max, s.action.phi_max, s.action.phi_max
        ),
    );
    for (i, l) in s.layers.iter().enumerate() {
        row(
            &format!("layer {i}"),
            format!(
                "{} -> {} {}, zero points {:?}, {} bytes",
                l.inputs, l.outputs, l.activation, l.zero_points, l.blob_bytes
            ),
        );
    }
    row("layout", s.layout.to_string());
    row("bytes", s.bytes.to_string());
    row("MACs per step", s.macs_per_step.to_string());
    if s.macs_per_history != s.macs_per_step {
        row(
            "MACs per history",
            format!("{} (all η frames encoded)", s.macs_per_history),
        );
    }
    let ram = &s.ram_bytes;
    row(
        "RAM for the network",
        format!(
            "{} B: history {} B{}, activations {} B",
            ram.total,
            ram.history,
            if s.layout == "streaming" {
                " (codes and the newest frame)"
            } else {
                ""
            },
            ram.activations
        ),
    );
    row("CRC-32", s.crc32.clone());
    let r = &s.kilobot_region;
    row(
        "Kilobot policy region",
        format!(
            "{} bytes at {}: {}",
            r.capacity,
            r.address,
            if r.fits { "fits" } else { "does NOT fit" }
        ),
    );
    let f = &s.robot_firmware;
    row(
        "robot firmware",
        format!(
            "history {} B, width {}, {} neighbours, {} layers: {}",
            f.history_bytes,
            f.width,
            f.neighbours,
            f.layers,
            match &f.refused {
                None => format!("fits {}", s.robot_builds()),
                Some(why) => format!("does NOT fit ({why})"),
            }
        ),
    );
    out
}
