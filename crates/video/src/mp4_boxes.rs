//! A structural check of an MP4 file's box tree before the `mp4` crate parses it: that crate
//! loops forever on a zero-sized box inside a container, so damaged files are refused here.

use std::io::{Read, Seek, SeekFrom};

/// The first damaged box of an MP4 file.
#[derive(Debug, thiserror::Error)]
pub(crate) enum BoxTreeError {
    /// Containers nested too deep to be a real file.
    #[error("boxes nested deeper than 16 levels at byte {at}")]
    TooDeep { at: u64 },
    /// Bytes left over that cannot hold a box header.
    #[error("{count} stray bytes at byte {at} (a box header needs 8)")]
    StrayBytes { count: u64, at: u64 },
    /// A zero-sized box (to the end of the file) where only the top level allows it.
    #[error("box '{name}' at byte {at} has size 0 inside a container")]
    ZeroSize { name: String, at: u64 },
    /// A box larger than its parent's remaining bytes, or smaller than its header.
    #[error("box '{name}' at byte {at} claims {size} bytes, but {remain} remain in its parent")]
    BadSize { name: String, at: u64, size: u64, remain: u64 },
    /// A container shorter than its own fields.
    #[error("box '{name}' at byte {at} is too short for its fields")]
    ShortContainer { name: String, at: u64 },
    /// Seeking failed.
    #[error("seeking to byte {at}: {source}")]
    Seek { at: u64, source: std::io::Error },
    /// Reading failed.
    #[error("reading {len} bytes at byte {at}: {source}")]
    Read { len: usize, at: u64, source: std::io::Error },
}

/// Boxes whose payload is a sequence of child boxes (ISO/IEC 14496-12), and the bytes of
/// fields that precede the children (`meta` is a full box).
fn container_header(kind: &[u8; 4]) -> Option<u64> {
    match kind {
        b"moov" | b"trak" | b"mdia" | b"minf" | b"stbl" | b"dinf" | b"edts" | b"udta" | b"mvex" | b"moof"
        | b"traf" => Some(0),
        b"meta" => Some(4),
        _ => None,
    }
}

/// Checks that every box in `[start, end)` has a valid size that fits in its parent,
/// recursing into containers. Returns the reason for the first damaged box.
pub(crate) fn check_box_tree<R: Read + Seek>(reader: &mut R, file_size: u64) -> Result<(), BoxTreeError> {
    check_range(reader, 0, file_size, 0, true)
}

fn check_range<R: Read + Seek>(
    reader: &mut R,
    start: u64,
    end: u64,
    depth: usize,
    top_level: bool,
) -> Result<(), BoxTreeError> {
    if depth > 16 {
        return Err(BoxTreeError::TooDeep { at: start });
    }
    let mut at = start;
    while at < end {
        if end - at < 8 {
            return Err(BoxTreeError::StrayBytes { count: end - at, at });
        }
        let mut header = [0u8; 8];
        read_at(reader, at, &mut header)?;
        let kind: [u8; 4] = header[4..8].try_into().expect("four bytes");
        let name = String::from_utf8_lossy(&kind).into_owned();
        let (size, header_len) = match u32::from_be_bytes(header[..4].try_into().expect("four bytes")) {
            0 if top_level => (end - at, 8),
            0 => return Err(BoxTreeError::ZeroSize { name, at }),
            1 => {
                let mut large = [0u8; 8];
                read_at(reader, at + 8, &mut large)?;
                (u64::from_be_bytes(large), 16)
            }
            s => (u64::from(s), 8),
        };
        if size < header_len || size > end - at {
            return Err(BoxTreeError::BadSize { name, at, size, remain: end - at });
        }
        if let Some(fields) = container_header(&kind) {
            let children = at + header_len + fields;
            if children > at + size {
                return Err(BoxTreeError::ShortContainer { name, at });
            }
            check_range(reader, children, at + size, depth + 1, false)?;
        }
        at += size;
    }
    Ok(())
}

fn read_at<R: Read + Seek>(reader: &mut R, at: u64, buf: &mut [u8]) -> Result<(), BoxTreeError> {
    reader.seek(SeekFrom::Start(at)).map_err(|source| BoxTreeError::Seek { at, source })?;
    reader.read_exact(buf).map_err(|source| BoxTreeError::Read { len: buf.len(), at, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn boxed(kind: &[u8; 4], payload: &[u8]) -> Vec<u8> {
        let mut b = ((payload.len() + 8) as u32).to_be_bytes().to_vec();
        b.extend_from_slice(kind);
        b.extend_from_slice(payload);
        b
    }

    fn check(bytes: &[u8]) -> Result<(), BoxTreeError> {
        check_box_tree(&mut Cursor::new(bytes), bytes.len() as u64)
    }

    #[test]
    fn accepts_a_well_formed_tree() {
        let file = [boxed(b"ftyp", b"isom0000"), boxed(b"moov", &boxed(b"trak", &boxed(b"tkhd", &[0; 12])))]
            .concat();
        check(&file).unwrap();
    }

    #[test]
    fn refuses_a_zero_sized_child_and_overlong_boxes() {
        let mut zero = boxed(b"mdia", &boxed(b"hdlr", &[0; 8]));
        zero[8..12].copy_from_slice(&0u32.to_be_bytes());
        let file = boxed(b"moov", &boxed(b"trak", &zero));
        let err = check(&file).unwrap_err().to_string();
        assert!(err.contains("'hdlr'") && err.contains("size 0"), "{err}");

        let mut long = boxed(b"moov", &boxed(b"trak", &[0; 4]));
        long[8..12].copy_from_slice(&1000u32.to_be_bytes());
        assert!(matches!(check(&long), Err(BoxTreeError::BadSize { size: 1000, .. })));
        assert!(matches!(check(&[0, 0, 0]), Err(BoxTreeError::StrayBytes { count: 3, at: 0 })));
    }
}
