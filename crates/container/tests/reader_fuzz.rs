//! The reader on damaged input: every truncation, single bit flip and foreign version of a valid
//! file is an error, never a panic, and garbage never makes a decoder allocate beyond its input.

use markerless_container::{ContainerError, Format, Reader};
use proptest::prelude::*;

const FORMAT: Format =
    Format { name: "sample.bin", magic: b"MLSAMPLE", version: 1, remedy: "write it again" };

/// A small format of counted, nested records like the real ones: `n × (id u64, name, m × f32)`.
#[derive(Clone, Debug, PartialEq)]
struct Record {
    id: u64,
    name: String,
    values: Vec<f32>,
}

fn encode(records: &[Record]) -> Vec<u8> {
    let mut w = FORMAT.writer(0);
    w.u32(records.len() as u32);
    for r in records {
        w.u64(r.id);
        w.u32(r.name.len() as u32);
        w.bytes(r.name.as_bytes());
        w.u32(r.values.len() as u32);
        r.values.iter().for_each(|&v| w.f32(v));
    }
    w.finish()
}

fn decode_body(r: &mut Reader) -> Result<Vec<Record>, ContainerError> {
    let n = r.count_u32(16, "record count")?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let id = r.u64("id")?;
        let len = r.u32("name length")? as usize;
        let name = r.str(len, "name")?.to_owned();
        let m = r.count_u32(4, "value count")?;
        let mut values = Vec::with_capacity(m);
        for _ in 0..m {
            values.push(r.f32("value")?);
        }
        out.push(Record { id, name, values });
    }
    r.finish("the last record")?;
    Ok(out)
}

fn decode(bytes: &[u8]) -> Result<Vec<Record>, ContainerError> {
    decode_body(&mut FORMAT.open(bytes)?)
}

fn records() -> impl Strategy<Value = Vec<Record>> {
    prop::collection::vec(
        (any::<u64>(), "[a-z]{0,6}", prop::collection::vec(any::<f32>(), 0..5))
            .prop_map(|(id, name, values)| Record { id, name, values }),
        0..5,
    )
}

fn same(a: &[Record], b: &[Record]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.id == y.id
                && x.name == y.name
                && x.values.iter().map(|v| v.to_bits()).eq(y.values.iter().map(|v| v.to_bits()))
        })
}

proptest! {
    #[test]
    fn valid_files_round_trip(recs in records()) {
        prop_assert!(same(&decode(&encode(&recs)).unwrap(), &recs));
    }

    #[test]
    fn every_truncation_is_an_error(recs in records()) {
        let bytes = encode(&recs);
        for len in 0..bytes.len() {
            prop_assert!(decode(&bytes[..len]).is_err(), "{} of {} bytes decoded", len, bytes.len());
        }
    }

    #[test]
    fn every_bit_flip_is_an_error(recs in records(), bit in 0usize..8) {
        let bytes = encode(&recs);
        for at in 0..bytes.len() {
            let mut b = bytes.clone();
            b[at] ^= 1 << bit;
            prop_assert!(decode(&b).is_err(), "flip of bit {} at byte {} decoded", bit, at);
        }
    }

    #[test]
    fn another_version_is_named(recs in records(), version in 2u32..) {
        let mut bytes = encode(&recs);
        bytes[8..12].copy_from_slice(&version.to_le_bytes());
        let err = decode(&bytes).unwrap_err();
        prop_assert_eq!(err, ContainerError::UnsupportedVersion { name: "sample.bin", found: version, supported: 1, remedy: "write it again" });
    }

    /// Garbage bodies (as if the checksum had been forged) fail or decode without panicking,
    /// and counts larger than the input are refused before anything is allocated.
    #[test]
    fn garbage_bodies_never_panic(body in prop::collection::vec(any::<u8>(), 0..64)) {
        let _ = decode_body(&mut Reader::new(&body));
        let mut r = Reader::new(&body);
        let _ = r.cstr("text");
        let _ = r.count_u64(1, "count");
        let _ = r.take(usize::MAX, "everything");
        prop_assert!(r.remaining() <= body.len());
    }

    #[test]
    fn garbage_files_are_errors(bytes in prop::collection::vec(any::<u8>(), 0..64)) {
        prop_assert!(decode(&bytes).is_err());
    }
}

#[test]
fn a_huge_count_is_refused_before_allocating() {
    let mut w = FORMAT.writer(4);
    w.u32(u32::MAX);
    let err = decode(&w.finish()).unwrap_err();
    assert!(matches!(err, ContainerError::CountTooLarge { what: "record count", remaining: 0, .. }), "{err}");
    let mut r = Reader::new(&[0xff; 8]);
    assert!(matches!(r.count_u64(8, "count"), Err(ContainerError::CountTooLarge { needed: usize::MAX, .. })));
}
