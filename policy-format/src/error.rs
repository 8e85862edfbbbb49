//! Why an image was refused.

/// Every way an image can be refused. Reading never panics; it returns one of these.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormatError {
    /// The first four bytes are not [`crate::MAGIC`].
    BadMagic,
    /// The image's version is not one this reader supports.
    UnsupportedVersion {
        /// Version stored in the image.
        found: u16,
        /// Newest version this reader supports.
        supported: u16,
    },
    /// The image is shorter than its header says.
    Truncated {
        /// Bytes the header requires.
        needed: usize,
        /// Bytes present.
        found: usize,
    },
    /// The image is longer than its header says (trailing bytes).
    TrailingBytes {
        /// Bytes the header accounts for.
        expected: usize,
        /// Bytes present.
        found: usize,
    },
    /// The stored CRC-32 does not match the bytes.
    CrcMismatch {
        /// CRC stored in the image.
        stored: u32,
        /// CRC computed over the image.
        computed: u32,
    },
    /// The metadata does not decode (postcard error, unknown enum tag, bad lengths).
    MalformedMeta,
    /// A layer's size does not fit its neighbours, the observation spec or the blob.
    ShapeMismatch {
        /// Index of the offending layer (`255` for the blob as a whole).
        layer: u8,
        /// Size required by the neighbouring parts.
        expected: u32,
        /// Size found.
        found: u32,
    },
    /// The image needs more room than the reader was built for.
    CapacityExceeded {
        /// Which capacity.
        what: Limit,
        /// Room the image needs.
        needed: u32,
        /// Room available.
        capacity: u32,
    },
}

/// Which of a reader's capacities an image exceeds ([`FormatError::CapacityExceeded`]).
///
/// A one-byte tag rather than its name: the robot never prints the error, and names as
/// strings would sit in its SRAM (an AVR copies every constant string there at start-up).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// Layers.
    Layers,
    /// Network input elements (η × frame length, or the codes of a streaming actor).
    NetworkInput,
    /// Elements per frame.
    FrameLength,
    /// Outputs of the widest layer (the activation buffers).
    LayerWidth,
    /// Bytes of the history ring.
    HistoryBytes,
}

impl Limit {
    /// What the limit is called in messages (`"layer width"`).
    pub const fn name(self) -> &'static str {
        match self {
            Limit::Layers => "layers",
            Limit::NetworkInput => "network input",
            Limit::FrameLength => "frame length",
            Limit::LayerWidth => "layer width",
            Limit::HistoryBytes => "history bytes",
        }
    }
}

impl core::fmt::Display for Limit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl core::fmt::Display for FormatError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            FormatError::BadMagic => write!(f, "bad magic: not a policy image (expected \"KPOL\")"),
            FormatError::UnsupportedVersion { found, supported } => write!(
                f,
                "unsupported format version {found} (this build supports up to {supported})"
            ),
            FormatError::Truncated { needed, found } => {
                write!(f, "truncated image: needs {needed} bytes, has {found}")
            }
            FormatError::TrailingBytes { expected, found } => {
                write!(
                    f,
                    "trailing bytes: image is {expected} bytes, file has {found}"
                )
            }
            FormatError::CrcMismatch { stored, computed } => write!(
                f,
                "CRC mismatch: stored {stored:#010x}, computed {computed:#010x} (image corrupted)"
            ),
            FormatError::MalformedMeta => write!(f, "malformed metadata"),
            FormatError::ShapeMismatch {
                layer,
                expected,
                found,
            } => {
                if layer == u8::MAX {
                    write!(
                        f,
                        "shape mismatch in blob: expected {expected} bytes, found {found}"
                    )
                } else {
                    write!(
                        f,
                        "shape mismatch at layer {layer}: expected {expected}, found {found}"
                    )
                }
            }
            FormatError::CapacityExceeded {
                what,
                needed,
                capacity,
            } => write!(
                f,
                "capacity exceeded: {what} needs {needed}, this build has room for {capacity}"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for FormatError {}
