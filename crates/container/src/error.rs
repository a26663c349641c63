//! Why a container could not be read.

/// A container file is not readable: wrong magic or version, damaged, truncated or ill-formed.
/// Messages leave out the path; the format's own error adds it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ContainerError {
    /// The file does not start with the format's magic.
    #[error("missing the {magic} magic at the start (not a {name} file)")]
    BadMagic {
        /// Format name.
        name: &'static str,
        /// The expected magic as text.
        magic: String,
    },
    /// The file has another layout version than this build reads.
    #[error("unsupported version {found} (this build reads {name} version {supported}): {remedy} to write one this build reads")]
    UnsupportedVersion {
        /// Format name.
        name: &'static str,
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        supported: u32,
        /// What to do.
        remedy: &'static str,
    },
    /// The file is shorter than header and checksum.
    #[error("truncated: {len} bytes is shorter than the header and checksum ({min} bytes)")]
    TooShort {
        /// Bytes in the file.
        len: usize,
        /// Fewest bytes of a valid file.
        min: usize,
    },
    /// The stored checksum does not match the content.
    #[error("checksum mismatch (file truncated or damaged)")]
    Checksum,
    /// A field runs past the end of the data.
    #[error("truncated at byte {at} while reading {what}")]
    Truncated {
        /// Offset of the field in the body, bytes.
        at: usize,
        /// The field.
        what: &'static str,
    },
    /// A count field asks for more bytes than remain.
    #[error("truncated: {what} needs {needed} bytes but only {remaining} remain")]
    CountTooLarge {
        /// What the count sizes.
        what: &'static str,
        /// Bytes the count asks for (`usize::MAX` on overflow).
        needed: usize,
        /// Bytes left.
        remaining: usize,
    },
    /// Bytes are left after the last field.
    #[error("{count} unexpected bytes after {after}")]
    TrailingBytes {
        /// How many.
        count: usize,
        /// The last field read.
        after: &'static str,
    },
    /// A text field is not UTF-8.
    #[error("{what} is not UTF-8")]
    NotUtf8 {
        /// The field.
        what: &'static str,
    },
    /// A NUL-terminated text field has no NUL.
    #[error("{what} is not NUL-terminated")]
    Unterminated {
        /// The field.
        what: &'static str,
    },
}
