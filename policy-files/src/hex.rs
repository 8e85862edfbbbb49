//! Intel HEX (the `ihex` crate): the image at the Kilobot policy region, merged with a
//! firmware's HEX, and read back.
//!
//! Records carry 16 data bytes (as `avr-objcopy -O ihex` writes them); an extended linear
//! address record is written only for data at or above 64 KiB (never, on an ATmega328P).
//!
//! Reading is strict, because a HEX that is cut short or carries stray records would
//! otherwise flash a robot with something else than what was checked: every file needs valid
//! checksums, no byte written twice, and an end-of-file record with nothing but blank lines
//! after it ([`Memory::parse`], for a firmware's HEX). A policy HEX ([`decode_region`]) also
//! holds data only in the policy region, as one run from its start, and nothing after the
//! image its header describes.

use ihex::{Reader, Record};
use policy_format::{KILOBOT_POLICY_ADDR, KILOBOT_POLICY_CAPACITY};
use std::collections::BTreeMap;

/// Data bytes per record.
pub const RECORD_LEN: usize = 16;

/// Why a HEX file was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HexError {
    /// A record does not parse (bad checksum, characters, length), with its line.
    Record {
        /// 1-based line of the record.
        line: usize,
        /// The parser's reason.
        reason: String,
    },
    /// The image is larger than the Kilobot policy region.
    TooLarge {
        /// Image bytes.
        bytes: usize,
    },
    /// The firmware's data reaches into the policy region.
    Overlap {
        /// First firmware address inside the region.
        first: u32,
        /// Last firmware address inside the region.
        last: u32,
    },
    /// No data at the policy region.
    NoPolicy,
    /// The file ends without an end-of-file record (cut short).
    NoEndOfFile,
    /// A record follows the end-of-file record.
    AfterEndOfFile {
        /// 1-based line of the first such record.
        line: usize,
    },
    /// Two records write the same address.
    Rewritten {
        /// 1-based line of the second record.
        line: usize,
        /// The address written twice.
        address: u32,
    },
    /// A policy HEX has data outside the policy region.
    OutsideRegion {
        /// First such address.
        first: u32,
        /// Last such address.
        last: u32,
    },
    /// A policy HEX has data after the image (past its CRC, or after a gap).
    AfterImage {
        /// Bytes of the image its header describes (or of the first run when it is cut short).
        image: usize,
        /// First address after the image that holds data.
        first: u32,
    },
}

impl std::fmt::Display for HexError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (start, end) = region();
        match self {
            HexError::Record { line, reason } => write!(f, "line {line}: bad HEX record: {reason}"),
            HexError::TooLarge { bytes } => write!(
                f,
                "the image is {bytes} bytes but the Kilobot policy region ({start:#06x}..{end:#06x}) holds {KILOBOT_POLICY_CAPACITY}: export a smaller actor (e.g. the firmware preset)"
            ),
            HexError::Overlap { first, last } => write!(
                f,
                "the firmware has data at {first:#06x}..={last:#06x}, inside the policy region {start:#06x}..{end:#06x}: the firmware must end below {start:#06x}"
            ),
            HexError::NoPolicy => write!(f, "no data at the policy region {start:#06x}"),
            HexError::NoEndOfFile => write!(
                f,
                "no end-of-file record (:00000001FF): the file is cut short"
            ),
            HexError::AfterEndOfFile { line } => {
                write!(f, "line {line}: a record after the end-of-file record")
            }
            HexError::Rewritten { line, address } => write!(
                f,
                "line {line}: address {address:#06x} is written by an earlier record too"
            ),
            HexError::OutsideRegion { first, last } => write!(
                f,
                "data at {first:#06x}..={last:#06x}, outside the policy region {start:#06x}..{end:#06x}: a policy HEX holds only the image (a firmware HEX is not a policy)"
            ),
            HexError::AfterImage { image, first } => write!(
                f,
                "data at {first:#06x}, after the {image}-byte image at {start:#06x}: a policy HEX holds nothing after its image"
            ),
        }
    }
}

impl std::error::Error for HexError {}

/// The policy region `[start, end)`.
pub fn region() -> (u32, u32) {
    (
        KILOBOT_POLICY_ADDR,
        KILOBOT_POLICY_ADDR + KILOBOT_POLICY_CAPACITY,
    )
}

/// A sparse memory image: address → byte, plus start-address records to keep.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Memory {
    /// Every byte with data.
    pub bytes: BTreeMap<u32, u8>,
    /// Start segment / start linear address records (kept as they were).
    pub start: Vec<Record>,
}

impl Memory {
    /// Parses an Intel HEX text (data, extended segment/linear address, start address and
    /// end-of-file records): valid checksums, no address written twice, and an end-of-file
    /// record followed by nothing but blank lines. Data may lie anywhere (a firmware's HEX).
    pub fn parse(text: &str) -> Result<Self, HexError> {
        let mut m = Memory::default();
        let mut base = 0u32;
        let mut ended = false;
        let lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        for (line, raw) in lines {
            let line = line + 1;
            if ended {
                return Err(HexError::AfterEndOfFile { line });
            }
            let bad = |reason: String| HexError::Record { line, reason };
            // One record per reader: a reader stops at its first error or end of file.
            let record = Reader::new(raw.trim())
                .next()
                .ok_or_else(|| bad("empty".into()))?
                .map_err(|e| bad(e.to_string()))?;
            match record {
                Record::Data { offset, value } => {
                    for (i, b) in value.into_iter().enumerate() {
                        // Wraps as a 32-bit address would; past 4 GiB nothing is flashable.
                        let address = base.wrapping_add(offset as u32 + i as u32);
                        if m.bytes.insert(address, b).is_some() {
                            return Err(HexError::Rewritten { line, address });
                        }
                    }
                }
                Record::ExtendedSegmentAddress(s) => base = (s as u32) << 4,
                Record::ExtendedLinearAddress(u) => base = (u as u32) << 16,
                Record::EndOfFile => ended = true,
                r @ (Record::StartSegmentAddress { .. } | Record::StartLinearAddress(_)) => {
                    m.start.push(r)
                }
            }
        }
        if !ended {
            return Err(HexError::NoEndOfFile);
        }
        Ok(m)
    }

    /// Places `bytes` at `address`.
    pub fn insert(&mut self, address: u32, bytes: &[u8]) {
        for (i, &b) in bytes.iter().enumerate() {
            self.bytes.insert(address + i as u32, b);
        }
    }

    /// The contiguous bytes from `address` on (up to `max`).
    pub fn run_from(&self, address: u32, max: usize) -> Vec<u8> {
        let mut out = Vec::new();
        for (i, (&a, &b)) in self.bytes.range(address..).enumerate() {
            if a != address + i as u32 || out.len() >= max {
                break;
            }
            out.push(b);
        }
        out
    }

    /// As Intel HEX: runs of consecutive bytes in records of up to [`RECORD_LEN`] that never
    /// cross a 64 KiB boundary, then the start records and end of file.
    pub fn to_hex(&self) -> String {
        let mut records = Vec::new();
        let mut upper = 0u16;
        let mut pending: Option<(u32, Vec<u8>)> = None;
        let flush = |p: Option<(u32, Vec<u8>)>, records: &mut Vec<Record>, upper: &mut u16| {
            if let Some((at, value)) = p {
                let hi = (at >> 16) as u16;
                if hi != *upper {
                    records.push(Record::ExtendedLinearAddress(hi));
                    *upper = hi;
                }
                records.push(Record::Data {
                    offset: at as u16,
                    value,
                });
            }
        };
        for (&a, &b) in &self.bytes {
            let extend = match &pending {
                Some((at, v)) => {
                    a == at + v.len() as u32 && v.len() < RECORD_LEN && a & 0xFFFF != 0
                }
                None => false,
            };
            if extend {
                if let Some((_, v)) = &mut pending {
                    v.push(b);
                }
            } else {
                flush(pending.take(), &mut records, &mut upper);
                pending = Some((a, vec![b]));
            }
        }
        flush(pending.take(), &mut records, &mut upper);
        records.extend(self.start.iter().cloned());
        records.push(Record::EndOfFile);
        ihex::create_object_file_representation(&records)
            .expect("records of at most 16 bytes and one end of file always write")
    }
}

/// The image as Intel HEX at [`KILOBOT_POLICY_ADDR`], or [`HexError::TooLarge`].
pub fn image_hex(image: &[u8]) -> Result<String, HexError> {
    check_size(image)?;
    let mut m = Memory::default();
    m.insert(KILOBOT_POLICY_ADDR, image);
    Ok(m.to_hex())
}

fn check_size(image: &[u8]) -> Result<(), HexError> {
    if image.len() > KILOBOT_POLICY_CAPACITY as usize {
        return Err(HexError::TooLarge { bytes: image.len() });
    }
    Ok(())
}

/// A firmware's HEX with the image added at the policy region; refuses firmware data inside
/// the region (the whole region, not just the image's bytes: a later, larger image must not
/// overwrite firmware either).
pub fn combine(firmware_hex: &str, image: &[u8]) -> Result<String, HexError> {
    check_size(image)?;
    let mut m = Memory::parse(firmware_hex)?;
    let (start, end) = region();
    let inside: Vec<u32> = m.bytes.range(start..end).map(|(&a, _)| a).collect();
    if let (Some(&first), Some(&last)) = (inside.first(), inside.last()) {
        return Err(HexError::Overlap { first, last });
    }
    m.insert(start, image);
    Ok(m.to_hex())
}

/// The image bytes of a policy HEX file (as `export` writes `policy.hex`): a strict
/// [`Memory::parse`], then data only in the policy region, as one run from its start, no
/// longer than the image its header describes (12-byte header, metadata, blob, CRC). A run
/// shorter than its header says is returned whole, so the image parser says what is missing.
pub fn decode_region(text: &str) -> Result<Vec<u8>, HexError> {
    let m = Memory::parse(text)?;
    let (start, end) = region();
    let outside = || m.bytes.keys().filter(|&&a| a < start || a >= end);
    if let (Some(&first), Some(&last)) = (outside().next(), outside().next_back()) {
        return Err(HexError::OutsideRegion { first, last });
    }
    let run = m.run_from(start, KILOBOT_POLICY_CAPACITY as usize);
    if run.is_empty() {
        return Err(HexError::NoPolicy);
    }
    let mut image = run.len();
    if run.len() >= policy_format::HEADER_LEN {
        let meta = u16::from_le_bytes([run[6], run[7]]) as usize;
        let blob = u32::from_le_bytes([run[8], run[9], run[10], run[11]]) as usize;
        let total =
            (policy_format::HEADER_LEN + meta + policy_format::CRC_LEN).saturating_add(blob);
        image = image.min(total);
    }
    let image_end = start + image as u32;
    if let Some((&first, _)) = m.bytes.range(image_end..).next() {
        return Err(HexError::AfterImage { image, first });
    }
    Ok(run[..image].to_vec())
}

#[cfg(test)]
mod tests;
