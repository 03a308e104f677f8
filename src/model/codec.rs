//! Little-endian byte writer and bounds-checked reader for the model file payload.

/// Appends little-endian values to a byte buffer.
pub(crate) struct Writer {
    pub(crate) buf: Vec<u8>,
}

impl Writer {
    pub(crate) fn new() -> Self {
        Writer { buf: Vec::new() }
    }
    pub(crate) fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn len(&mut self, v: usize) {
        self.u64(v as u64);
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn str(&mut self, s: &str) {
        self.len(s.len());
        self.buf.extend_from_slice(s.as_bytes());
    }
    pub(crate) fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        self.buf.reserve(8 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub(crate) fn opt_len(&mut self, v: Option<usize>) {
        match v {
            Some(x) => {
                self.u8(1);
                self.len(x);
            }
            None => self.u8(0),
        }
    }
}

/// Reads little-endian values; every failure names the payload offset.
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pub(crate) pos: usize,
}

/// A decoding failure: (payload offset, what).
pub(crate) type DecodeError = (usize, String);

impl<'a> Reader<'a> {
    pub(crate) fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }
    pub(crate) fn fail<T>(&self, what: impl Into<String>) -> Result<T, DecodeError> {
        Err((self.pos, what.into()))
    }
    pub(crate) fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return self.fail(format!(
                "{what}: needs {n} bytes, {} left",
                self.remaining()
            ));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub(crate) fn u8(&mut self, what: &str) -> Result<u8, DecodeError> {
        Ok(self.take(1, what)?[0])
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, DecodeError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    pub(crate) fn u64(&mut self, what: &str) -> Result<u64, DecodeError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    /// A count of items of `item_size` bytes each that must fit in the rest of the payload.
    pub(crate) fn count(&mut self, item_size: usize, what: &str) -> Result<usize, DecodeError> {
        let at = self.pos;
        let n = self.u64(what)?;
        let fits = usize::try_from(n).ok().filter(|&n| {
            n.checked_mul(item_size.max(1))
                .is_some_and(|b| b <= self.remaining())
        });
        match fits {
            Some(n) => Ok(n),
            None => Err((at, format!("{what}: count {n} exceeds the payload"))),
        }
    }
    pub(crate) fn f64(&mut self, what: &str) -> Result<f64, DecodeError> {
        let v = f64::from_bits(self.u64(what)?);
        if !v.is_finite() {
            return Err((self.pos - 8, format!("{what}: non-finite value")));
        }
        Ok(v)
    }
    pub(crate) fn str(&mut self, what: &str) -> Result<String, DecodeError> {
        let n = self.count(1, what)?;
        let at = self.pos;
        let b = self.take(n, what)?;
        String::from_utf8(b.to_vec()).map_err(|_| (at, format!("{what}: not UTF-8")))
    }
    pub(crate) fn f64s(&mut self, what: &str) -> Result<Vec<f64>, DecodeError> {
        let n = self.count(8, what)?;
        let b = self.take(8 * n, what)?;
        let start = self.pos - 8 * n;
        let mut v = Vec::with_capacity(n);
        for (i, c) in b.chunks_exact(8).enumerate() {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            let x = f64::from_le_bytes(a);
            if !x.is_finite() {
                return Err((start + 8 * i, format!("{what}: non-finite value")));
            }
            v.push(x);
        }
        Ok(v)
    }
    pub(crate) fn opt_len(&mut self, what: &str) -> Result<Option<usize>, DecodeError> {
        match self.u8(what)? {
            0 => Ok(None),
            1 => Ok(Some(self.u64(what)? as usize)),
            t => self.fail(format!("{what}: bad option tag {t}")),
        }
    }
}
