//! CRC-32 of an image. The `crc` crate's table-free variant, so the robot spends no SRAM on a
//! table (an ordinary `static` table would be copied into the AVR's 2 KB of RAM at start-up).

use crate::ImageStore;

/// The CRC used by images: CRC-32/ISO-HDLC (zlib's, `crc32fast`'s, Python's `zlib.crc32`).
pub type Crc32 = crc::Crc<u32, crc::NoTable>;

/// The image CRC algorithm, table-free.
pub const IMAGE_CRC: Crc32 = crc::Crc::<u32, crc::NoTable>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32 of `len` bytes of `store` starting at `offset`, read in small chunks.
pub fn crc32_of_store<S: ImageStore + ?Sized>(store: &S, offset: usize, len: usize) -> u32 {
    let mut digest = IMAGE_CRC.digest();
    let mut chunk = [0u8; 16];
    let mut done = 0;
    while done < len {
        let n = core::cmp::min(chunk.len(), len - done);
        store.read(offset + done, &mut chunk[..n]);
        digest.update(&chunk[..n]);
        done += n;
    }
    digest.finalize()
}
