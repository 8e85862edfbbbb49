//! Intel HEX (the `ihex` crate): the image at the Kilobot policy region, merged with a
//! firmware's HEX, and read back.
//!
//! Records carry 16 data bytes (as `avr-objcopy -O ihex` writes them); an extended linear
//! address record is written only for data at or above 64 KiB (never, on an ATmega328P).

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
    /// end-of-file records).
    pub fn parse(text: &str) -> Result<Self, HexError> {
        let mut m = Memory::default();
        let mut base = 0u32;
        let lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        for (line, raw) in lines {
            let bad = |reason: String| HexError::Record {
                line: line + 1,
                reason,
            };
            // One record per reader: a reader stops at its first error or end of file.
            let record = Reader::new(raw.trim())
                .next()
                .ok_or_else(|| bad("empty".into()))?
                .map_err(|e| bad(e.to_string()))?;
            match record {
                Record::Data { offset, value } => {
                    for (i, b) in value.into_iter().enumerate() {
                        m.bytes.insert(base + offset as u32 + i as u32, b);
                    }
                }
                Record::ExtendedSegmentAddress(s) => base = (s as u32) << 4,
                Record::ExtendedLinearAddress(u) => base = (u as u32) << 16,
                Record::EndOfFile => break,
                r @ (Record::StartSegmentAddress { .. } | Record::StartLinearAddress(_)) => {
                    m.start.push(r)
                }
            }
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

/// The image bytes stored at the policy region of a HEX file: as many as its header says
/// (12-byte header, metadata, blob, CRC), or the whole contiguous run when the header is
/// cut short (the image parser then says what is wrong).
pub fn decode_region(text: &str) -> Result<Vec<u8>, HexError> {
    let m = Memory::parse(text)?;
    let run = m.run_from(KILOBOT_POLICY_ADDR, KILOBOT_POLICY_CAPACITY as usize);
    if run.is_empty() {
        return Err(HexError::NoPolicy);
    }
    if run.len() >= policy_format::HEADER_LEN {
        let meta = u16::from_le_bytes([run[6], run[7]]) as usize;
        let blob = u32::from_le_bytes([run[8], run[9], run[10], run[11]]) as usize;
        let total = policy_format::HEADER_LEN + meta + blob + policy_format::CRC_LEN;
        if total <= run.len() {
            return Ok(run[..total].to_vec());
        }
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(n: usize) -> Vec<u8> {
        (0..n).map(|i| (i * 37 % 251) as u8).collect()
    }

    /// Every line parses with a valid checksum (the `ihex` reader checks it).
    fn records(text: &str) -> Vec<Record> {
        Reader::new(text)
            .collect::<Result<Vec<_>, _>>()
            .expect("every record is valid")
    }

    #[test]
    fn the_image_hex_parses_back_at_the_policy_address() {
        let img = image(1000);
        let text = image_hex(&img).unwrap();
        let recs = records(&text);
        assert_eq!(recs.last(), Some(&Record::EndOfFile));
        let Record::Data { offset, value } = &recs[0] else {
            panic!("first record is data: {:?}", recs[0]);
        };
        assert_eq!(*offset as u32, KILOBOT_POLICY_ADDR);
        assert_eq!(*offset, 0x4800);
        assert_eq!(value.len(), RECORD_LEN);
        let data = recs.iter().filter(|r| matches!(r, Record::Data { .. }));
        assert_eq!(data.count(), 1000usize.div_ceil(RECORD_LEN));
        let m = Memory::parse(&text).unwrap();
        assert_eq!(m.bytes.len(), img.len());
        assert_eq!(m.run_from(0x4800, usize::MAX), img);
        // Hand-checked checksum of the first record: two's complement of the byte sum.
        let first = text.lines().next().unwrap();
        let bytes: Vec<u8> = (1..first.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&first[i..i + 2], 16).unwrap())
            .collect();
        assert_eq!(bytes.iter().fold(0u8, |s, &b| s.wrapping_add(b)), 0);
    }

    #[test]
    fn images_larger_than_the_region_are_refused() {
        let cap = KILOBOT_POLICY_CAPACITY as usize;
        assert!(image_hex(&image(cap)).is_ok());
        let e = image_hex(&image(cap + 1)).unwrap_err();
        assert_eq!(e, HexError::TooLarge { bytes: cap + 1 });
        assert!(e.to_string().contains("policy region"), "{e}");
        assert!(combine(":00000001FF\n", &image(cap + 1)).is_err());
    }

    #[test]
    fn firmware_and_policy_merge_and_overlap_is_refused() {
        let mut fw = Memory::default();
        fw.insert(0, &image(300));
        let fw_hex = fw.to_hex();
        let img = image(200);
        let merged = Memory::parse(&combine(&fw_hex, &img).unwrap()).unwrap();
        assert_eq!(merged.run_from(0, usize::MAX), image(300));
        assert_eq!(merged.run_from(KILOBOT_POLICY_ADDR, usize::MAX), img);
        assert_eq!(merged.bytes.len(), 500);

        let mut bad = Memory::default();
        bad.insert(KILOBOT_POLICY_ADDR - 4, &image(10));
        let e = combine(&bad.to_hex(), &img).unwrap_err();
        assert_eq!(
            e,
            HexError::Overlap {
                first: KILOBOT_POLICY_ADDR,
                last: KILOBOT_POLICY_ADDR + 5
            }
        );
        assert!(e.to_string().contains("0x4800"), "{e}");
    }

    #[test]
    fn a_corrupted_record_is_refused_with_its_line() {
        let mut text = image_hex(&image(40)).unwrap();
        // Flip one data digit of the second record: its checksum no longer matches.
        let second = text.find('\n').unwrap() + 10;
        let c = text.as_bytes()[second];
        text.replace_range(second..=second, if c == b'0' { "1" } else { "0" });
        match Memory::parse(&text) {
            Err(HexError::Record { line: 2, .. }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn addresses_above_64k_get_an_extended_linear_record() {
        let mut m = Memory::default();
        m.insert(0xFFF8, &image(16));
        let text = m.to_hex();
        assert!(records(&text).contains(&Record::ExtendedLinearAddress(1)));
        assert_eq!(Memory::parse(&text).unwrap(), m);
    }
}
