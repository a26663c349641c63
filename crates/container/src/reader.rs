//! Bounds-checked little-endian byte reader.

use crate::ContainerError;

/// Little-endian cursor whose errors name the field and the offset; it never reads past the end.
#[derive(Clone, Debug)]
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

macro_rules! read_le {
    ($name:ident, $t:ty) => {
        #[doc = concat!("A little-endian `", stringify!($t), "`, `what` naming it in errors.")]
        pub fn $name(&mut self, what: &'static str) -> Result<$t, ContainerError> {
            self.array(what).map(<$t>::from_le_bytes)
        }
    };
}

impl<'a> Reader<'a> {
    /// A reader at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0 }
    }

    /// Offset of the next byte.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], ContainerError> {
        if self.remaining() < n {
            return Err(ContainerError::Truncated { at: self.pos, what });
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], ContainerError> {
        let mut out = [0; N];
        out.copy_from_slice(self.take(N, what)?);
        Ok(out)
    }

    /// Fails unless `count` items of at least `item_size` bytes each fit in the bytes left:
    /// bounds an allocation sized by a count field read from the file.
    pub fn ensure_items(
        &self,
        count: usize,
        item_size: usize,
        what: &'static str,
    ) -> Result<(), ContainerError> {
        let needed = count.saturating_mul(item_size);
        if needed > self.remaining() {
            return Err(ContainerError::CountTooLarge { what, needed, remaining: self.remaining() });
        }
        Ok(())
    }

    /// A `u32` count whose items (at least `item_size` bytes each) fit in the bytes left.
    pub fn count_u32(&mut self, item_size: usize, what: &'static str) -> Result<usize, ContainerError> {
        let n = self.u32(what)? as usize;
        self.ensure_items(n, item_size, what)?;
        Ok(n)
    }

    /// A `u64` count whose items (at least `item_size` bytes each) fit in the bytes left.
    pub fn count_u64(&mut self, item_size: usize, what: &'static str) -> Result<usize, ContainerError> {
        let n = usize::try_from(self.u64(what)?).unwrap_or(usize::MAX);
        self.ensure_items(n, item_size, what)?;
        Ok(n)
    }

    /// A UTF-8 string of `len` bytes.
    pub fn str(&mut self, len: usize, what: &'static str) -> Result<&'a str, ContainerError> {
        std::str::from_utf8(self.take(len, what)?).map_err(|_| ContainerError::NotUtf8 { what })
    }

    /// A NUL-terminated UTF-8 string (the NUL is consumed, not returned).
    pub fn cstr(&mut self, what: &'static str) -> Result<&'a str, ContainerError> {
        let rest = &self.bytes[self.pos..];
        let n = rest.iter().position(|&b| b == 0).ok_or(ContainerError::Unterminated { what })?;
        let s = std::str::from_utf8(&rest[..n]).map_err(|_| ContainerError::NotUtf8 { what })?;
        self.pos += n + 1;
        Ok(s)
    }

    /// Fails when bytes remain after `after`, the last field.
    pub fn finish(&self, after: &'static str) -> Result<(), ContainerError> {
        match self.remaining() {
            0 => Ok(()),
            count => Err(ContainerError::TrailingBytes { count, after }),
        }
    }

    read_le!(u8, u8);
    read_le!(u32, u32);
    read_le!(i32, i32);
    read_le!(u64, u64);
    read_le!(f32, f32);
    read_le!(f64, f64);
}
