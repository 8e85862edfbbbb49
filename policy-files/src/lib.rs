//! The files a policy image travels in, for every tool that writes or reads them (the
//! trainer's `export` and `inspect`, the build checks in `xtask`): the image as Intel HEX at
//! the Kilobot policy region and merged with a firmware's HEX ([`hex`]), as a `PROGMEM` C
//! header ([`header`]), and its validated summary ([`summary`]); and, for every command, reading
//! the files a user passes and writing outputs all or nothing ([`io`]).
//!
//! This crate owns those file formats. It must not define the image itself (that is
//! `policy-format`), train or quantize (the trainer), or depend on the trainer or the worlds:
//! it stays small enough for any tool to link.

pub mod header;
pub mod hex;
pub mod io;
pub mod summary;
