//! The policy image: the one file format that carries a trained, quantized actor from the
//! host trainer onto a robot.
//!
//! This crate owns the byte layout of an image, its metadata types, the CRC that protects it,
//! and a validated, zero-copy view ([`PolicyView`]) that reads weights in place from any
//! [`ImageStore`] (a `&[u8]` on the host, program memory on the robot). With the `std` feature
//! it also owns the writer ([`PolicyImage`]), the quantizer ([`quant`]) and the float reference
//! path that the int8 path is tested against.
//!
//! It must not do inference (that is the `firmware` crate's), allocate or use floats in the
//! no_std reading path, or panic on any input bytes.
//!
//! # Layout (format versions 1 and 2)
//! ```text
//! offset  size  field
//! 0       4     magic  b"KPOL"
//! 4       2     format version, u16 LE
//! 6       2     metadata length M, u16 LE
//! 8       4     blob length B, u32 LE
//! 12      M     postcard(ImageMeta); version 2 only: the actor layout, one byte (0 dense,
//!               1 streaming); then 12 bytes of postcard(LayerScales) per layer
//! 12+M    B     blob: per layer, in order: weights [out*in] i8 row-major per output channel,
//!               bias [out] i32 LE, multiplier [out] i32 LE, shift [out] i8,
//!               and for ELU layers a 256-entry i8 lookup table
//! 12+M+B  4     CRC-32 (ISO-HDLC, the zlib one) over every byte before it, u32 LE
//! ```
//! The blob is raw little-endian arrays rather than postcard varints so that weights can be
//! read in place, from flash, with fixed offsets.
//!
//! A streaming actor ([`ActorLayout::Streaming`]) has the same layer records; only their
//! shapes differ: layer 0 is the frame encoder (`frame_len` inputs, `C` outputs) and layer 1
//! reads `history * C` inputs, the codes of the η frames, oldest first.
//!
//! # Versioning rule
//! Any change to the bytes a version-1 reader would see (field order, a new metadata field,
//! blob order, the meaning of a number) bumps [`FORMAT_VERSION`]. A reader accepts exactly the
//! versions it lists in [`SUPPORTED_VERSIONS`]; the golden-image test keeps old images readable
//! as long as their version is listed.
//!
//! Compatibility of versions 1 and 2: version 2 adds the layout byte and nothing else. The
//! writer writes each image as the oldest version that describes it, so a dense actor is a
//! version 1 image, byte for byte what earlier writers made; only a streaming actor is
//! version 2. Readers accept both; a version 1 reader refuses a version 2 image
//! (`UnsupportedVersion`: motors off) rather than misreading it.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod checksum;
mod error;
mod meta;
mod store;
mod view;
mod wire;
#[cfg(feature = "std")]
#[doc(hidden)]
pub use wire::decode_meta_for_tests;

#[cfg(feature = "std")]
pub mod quant;
#[cfg(feature = "std")]
mod writer;

pub use checksum::{crc32_of_store, Crc32};
pub use error::{FormatError, Limit};
pub use meta::{
    ActionSpec, Activation, ActorLayout, ImageMeta, LayerDesc, LayerScales, ObservationSpec,
    TaskKind, MAX_LAYERS, MAX_META_LEN, SCALES_LEN,
};
pub use store::ImageStore;
pub use view::{Capacity, LayerRef, PolicyView};
#[cfg(feature = "std")]
pub use writer::{LayerData, PolicyImage};

/// The four bytes every image starts with.
pub const MAGIC: [u8; 4] = *b"KPOL";
/// The newest version this crate writes (an image is written as the oldest version that can
/// describe it, [`ActorLayout::min_version`]: a dense actor is still version 1, byte for byte).
pub const FORMAT_VERSION: u16 = 2;
/// The versions this crate reads: with the `streaming` feature (on with `std`) version 2 as
/// well; a reader without it (`libkilopolicy.a`) refuses version 2 images.
#[cfg(feature = "streaming")]
pub const SUPPORTED_VERSIONS: &[u16] = &[1, 2];
/// The versions this crate reads: with the `streaming` feature (on with `std`) version 2 as
/// well; a reader without it (`libkilopolicy.a`) refuses version 2 images.
#[cfg(not(feature = "streaming"))]
pub const SUPPORTED_VERSIONS: &[u16] = &[1];
/// Bytes before the metadata.
pub const HEADER_LEN: usize = 12;
/// Bytes of the trailing CRC.
pub const CRC_LEN: usize = 4;
/// Hidden layer widths of the default robot actor (the trainer's `firmware` preset and the
/// robot's benchmark image): the largest ELU actor over the paper's 230-element history whose
/// image, with the firmware, fits a Kilobot's flash budget and whose control step fits the
/// cycle budget (see `cargo xtask avr-report`).
pub const FIRMWARE_ACTOR_HIDDEN: [usize; 2] = [32, 16];

/// Codes per frame of the firmware-size streaming actor's frame encoder: with 7 the graph
/// image is 48 % of the dense one (8 would make it 52 %). The trainer's default, the robot
/// bench's built-in streaming image and `avr-report` all use this one value.
pub const FIRMWARE_STREAMING_CODE_WIDTH: usize = 7;

/// Entries of an ELU lookup table (one per int8 value).
pub const LUT_LEN: usize = 256;

/// Where a Kilobot keeps its policy: a fixed flash region between the firmware's code and
/// kilolib's bootloader at 0x7000. The robot firmware is built once, its code ends below
/// [`KILOBOT_POLICY_ADDR`], and any image of at most [`KILOBOT_POLICY_CAPACITY`] bytes is
/// flashed at that address (the exporter's `--hex`). 10 KB holds the default actor of either
/// task (graph ≈ 8.9 KB, localization ≈ 9.9 KB); the firmware gets the 18 KB below it.
pub const KILOBOT_POLICY_ADDR: u32 = 0x4800;
/// Bytes of the Kilobot policy region (up to the bootloader at 0x7000).
pub const KILOBOT_POLICY_CAPACITY: u32 = 0x7000 - KILOBOT_POLICY_ADDR;
