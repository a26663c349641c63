//! The binary container shared by the markerless files (`tracks.bin`, `scene.bin`).
//!
//! A file is
//!
//! | field | type | meaning |
//! |---|---|---|
//! | magic | 8 bytes | names the format, e.g. `MLTRACKS` |
//! | version | u32 | version of the body layout |
//! | body | … | format-specific, little-endian |
//! | checksum | u64 | FNV-1a 64 of every preceding byte |
//!
//! [`Format::writer`] starts a file and [`Writer::finish`] seals it; [`Format::open`] checks
//! magic, version and checksum and hands back a [`Reader`] over the body. The reader is bounds
//! checked: truncated or garbage input is an error, never a panic, and [`Reader::ensure_items`]
//! lets a decoder bound an allocation sized by a count field by the bytes that remain.

mod error;
mod reader;
mod writer;

pub use error::ContainerError;
pub use reader::Reader;
pub use writer::Writer;

/// Bytes of the header: magic and version.
pub const HEADER_LEN: usize = 12;
/// Bytes of the trailing checksum.
pub const CHECKSUM_LEN: usize = 8;

/// FNV-1a 64-bit hash of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a64::default();
    h.update(bytes);
    h.finish()
}

/// FNV-1a 64-bit hash fed in pieces (a file read in chunks): the same value as [`fnv1a64`] of
/// all pieces joined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fnv1a64(u64);

impl Default for Fnv1a64 {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a64 {
    /// Feeds `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        self.0 = bytes.iter().fold(self.0, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    }

    /// The hash of everything fed so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// One file format: its magic, the version this build writes and reads, and how a user gets a
/// file this build can read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Format {
    /// File name used in messages, e.g. `"tracks.bin"`.
    pub name: &'static str,
    /// The 8 bytes at the start of the file.
    pub magic: &'static [u8; 8],
    /// The body layout version.
    pub version: u32,
    /// What to do with an unreadable file, e.g. "re-run `markerless track`".
    pub remedy: &'static str,
}

impl Format {
    /// A writer holding the header (magic and version).
    pub fn writer(&self, capacity: usize) -> Writer {
        let mut w = Writer::with_capacity(HEADER_LEN + capacity + CHECKSUM_LEN);
        w.bytes(self.magic);
        w.u32(self.version);
        w
    }

    /// Checks magic, version and checksum of `bytes` and returns a reader over the body (after
    /// the header, before the checksum).
    pub fn open<'a>(&self, bytes: &'a [u8]) -> Result<Reader<'a>, ContainerError> {
        if bytes.len() < HEADER_LEN || &bytes[..8] != self.magic {
            return Err(ContainerError::BadMagic {
                name: self.name,
                magic: String::from_utf8_lossy(self.magic.strip_suffix(b"\0").unwrap_or(self.magic))
                    .into_owned(),
            });
        }
        let version = Reader::new(&bytes[8..HEADER_LEN]).u32("version")?;
        if version != self.version {
            return Err(ContainerError::UnsupportedVersion {
                name: self.name,
                found: version,
                supported: self.version,
                remedy: self.remedy,
            });
        }
        if bytes.len() < HEADER_LEN + CHECKSUM_LEN {
            return Err(ContainerError::TooShort { len: bytes.len(), min: HEADER_LEN + CHECKSUM_LEN });
        }
        let (body, tail) = bytes.split_at(bytes.len() - CHECKSUM_LEN);
        let stored = Reader::new(tail).u64("checksum")?;
        if fnv1a64(body) != stored {
            return Err(ContainerError::Checksum);
        }
        Ok(Reader::new(&body[HEADER_LEN..]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEST: Format =
        Format { name: "test.bin", magic: b"MLTEST\0\0", version: 3, remedy: "write it again" };

    #[test]
    fn fnv1a64_matches_the_published_vectors() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
        let mut pieces = Fnv1a64::default();
        pieces.update(b"foo");
        pieces.update(b"bar");
        assert_eq!(pieces.finish(), fnv1a64(b"foobar"));
    }

    #[test]
    fn a_sealed_file_opens_to_its_body() {
        let mut w = TEST.writer(13);
        w.u8(7);
        w.u32(0xdead_beef);
        w.f64(-1.25);
        let bytes = w.finish();
        assert_eq!(&bytes[..8], b"MLTEST\0\0");
        assert_eq!(bytes.len(), HEADER_LEN + 13 + CHECKSUM_LEN);
        let mut r = TEST.open(&bytes).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.u32("b").unwrap(), 0xdead_beef);
        assert_eq!(r.f64("c").unwrap(), -1.25);
        r.finish("the last field").unwrap();
    }

    #[test]
    fn another_version_names_the_file_and_the_remedy() {
        let mut bytes = TEST.writer(0).finish();
        bytes[8] = 4;
        let err = TEST.open(&bytes).unwrap_err();
        assert_eq!(
            err,
            ContainerError::UnsupportedVersion {
                name: "test.bin",
                found: 4,
                supported: 3,
                remedy: "write it again"
            }
        );
        let msg = err.to_string();
        assert!(
            msg.contains("version 4") && msg.contains("version 3") && msg.contains("write it again"),
            "{msg}"
        );
    }
}
