//! kilolib's 12-byte IR message and this project's payload inside it.
//!
//! Layout (packed, as kilolib's `message_t`): `data[9]`, `type` (u8), `crc` (u16 LE), where the
//! CRC is avr-libc's `_crc_ccitt_update` (CRC-16/MCRF4XX: reflected 0x1021, init 0xFFFF) over
//! the first 10 bytes. Payload: `data[0..2]` sender id (u16 LE), `data[2]` flags, rest zero.

/// Bytes of a kilolib message.
pub const MESSAGE_LEN: usize = 12;
/// kilolib's `NORMAL` message type; user types are below 0x80.
pub const MSG_TYPE_NORMAL: u8 = 0;

/// The sender has latched "target found".
pub const FLAG_LOCALIZED: u8 = 1 << 0;
/// The sender currently has the target within its range.
pub const FLAG_SEES_TARGET: u8 = 1 << 1;
/// The sender is the target beacon, not a swarm member.
pub const FLAG_TARGET_BEACON: u8 = 1 << 2;

/// A raw kilolib message (12 packed bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KiloMessage(pub [u8; MESSAGE_LEN]);

/// What a swarm message says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Payload {
    /// Sender id.
    pub sender: u16,
    /// `FLAG_*` bits.
    pub flags: u8,
}

/// kilolib's message CRC over the first 10 bytes: avr-libc's `_crc_ccitt_update` byte step
/// (CRC-16/MCRF4XX) written out, a dozen instructions per byte and no table; the tests hold it
/// equal to the documented algorithm and to `crc::CRC_16_MCRF4XX`.
pub fn message_crc(bytes: &[u8; MESSAGE_LEN]) -> u16 {
    let mut crc = 0xFFFFu16;
    for &b in bytes.iter().take(MESSAGE_LEN - 2) {
        let mut d = b ^ (crc as u8);
        d ^= d << 4;
        crc = ((d as u16) << 8 | (crc >> 8)) ^ ((d >> 4) as u16) ^ ((d as u16) << 3);
    }
    crc
}

impl KiloMessage {
    /// Encodes a payload as a `NORMAL` message with a valid CRC.
    // Always inlined: the controller has it inline, and a second caller (the calibrator)
    // would otherwise move it out of line, costing the kilolib library flash.
    #[inline(always)]
    pub fn encode(payload: Payload) -> Self {
        let mut b = [0u8; MESSAGE_LEN];
        b[..2].copy_from_slice(&payload.sender.to_le_bytes());
        b[2] = payload.flags;
        b[9] = MSG_TYPE_NORMAL;
        let crc = message_crc(&b);
        b[10..].copy_from_slice(&crc.to_le_bytes());
        KiloMessage(b)
    }

    /// Decodes a message; `None` for a bad CRC or a type this project does not use, which the
    /// robot ignores (as kilolib drops corrupted messages).
    #[inline(always)]
    pub fn decode(&self) -> Option<Payload> {
        let b = &self.0;
        let stored = u16::from_le_bytes([b[10], b[11]]);
        if stored != message_crc(b) || b[9] != MSG_TYPE_NORMAL {
            return None;
        }
        Some(Payload {
            sender: u16::from_le_bytes([b[0], b[1]]),
            flags: b[2],
        })
    }
}
