//! CRC-32 of an image. The `crc` crate's table-free variant, so the robot spends no SRAM on a
//! table (an ordinary `static` table would be copied into the AVR's 2 KB of RAM at start-up).

use crate::ImageStore;

/// The CRC used by images: CRC-32/ISO-HDLC (zlib's, `crc32fast`'s, Python's `zlib.crc32`).
pub type Crc32 = crc::Crc<u32, crc::NoTable>;

/// The image CRC algorithm, table-free.
#[cfg_attr(not(feature = "std"), allow(dead_code))]
pub const IMAGE_CRC: Crc32 = crc::Crc::<u32, crc::NoTable>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32 of `len` bytes of `store` starting at `offset`, bit by bit (reflected polynomial
/// 0xEDB88320, init and final xor all ones: the same function as `IMAGE_CRC`, written out so
/// the robot's copy is a few dozen instructions and needs no table).
pub fn crc32_of_store<S: ImageStore + ?Sized>(store: &S, offset: usize, len: usize) -> u32 {
    let mut crc = !0u32;
    for i in 0..len {
        crc ^= store.byte(offset + i) as u32;
        for _ in 0..8u8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}
