//! OMG CDR (little-endian, `CDR_LE` encapsulation), the wire format of
//! ROS 2 messages in DDS and in rosbag2 MCAP files. Primitive values are
//! aligned to their size, counted from the byte after the 4-byte
//! encapsulation header.

/// Serialises one message.
#[derive(Debug, Default)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

/// Encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

impl CdrWriter {
    /// A new message, header written.
    pub fn new() -> Self {
        Self {
            buf: CDR_LE_HEADER.to_vec(),
        }
    }

    fn align(&mut self, n: usize) {
        while (self.buf.len() - 4) % n != 0 {
            self.buf.push(0);
        }
    }

    /// An int32.
    pub fn i32(&mut self, x: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&x.to_le_bytes());
        self
    }

    /// A uint32.
    pub fn u32(&mut self, x: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&x.to_le_bytes());
        self
    }

    /// A float64.
    pub fn f64(&mut self, x: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&x.to_le_bytes());
        self
    }

    /// A uint8.
    pub fn u8(&mut self, x: u8) -> &mut Self {
        self.buf.push(x);
        self
    }

    /// A string: uint32 length including the terminating NUL, bytes, NUL.
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// The finished message.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Why a CDR message could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Ran out of bytes.
    #[error("message truncated at byte {0}")]
    Truncated(usize),
    /// Not little-endian plain CDR.
    #[error("unsupported CDR encapsulation {0:?} (expected CDR_LE 00 01 00 00)")]
    Encapsulation([u8; 4]),
    /// A string that is not UTF-8 or not NUL-terminated.
    #[error("invalid string at byte {0}")]
    BadString(usize),
}

/// Deserialises one message.
#[derive(Debug)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header.
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        let head: [u8; 4] = buf
            .get(..4)
            .and_then(|h| h.try_into().ok())
            .ok_or(CdrError::Truncated(0))?;
        if head != CDR_LE_HEADER {
            return Err(CdrError::Encapsulation(head));
        }
        Ok(Self { buf, pos: 4 })
    }

    fn align(&mut self, n: usize) {
        while (self.pos - 4) % n != 0 {
            self.pos += 1;
        }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], CdrError> {
        let b = self
            .buf
            .get(self.pos..self.pos + N)
            .ok_or(CdrError::Truncated(self.pos))?;
        self.pos += N;
        b.try_into().map_err(|_| CdrError::Truncated(self.pos))
    }

    /// An int32.
    pub fn i32(&mut self) -> Result<i32, CdrError> {
        self.align(4);
        Ok(i32::from_le_bytes(self.take()?))
    }

    /// A uint32.
    pub fn u32(&mut self) -> Result<u32, CdrError> {
        self.align(4);
        Ok(u32::from_le_bytes(self.take()?))
    }

    /// A float64.
    pub fn f64(&mut self) -> Result<f64, CdrError> {
        self.align(8);
        Ok(f64::from_le_bytes(self.take()?))
    }

    /// A string.
    pub fn string(&mut self) -> Result<String, CdrError> {
        let n = self.u32()? as usize;
        let start = self.pos;
        let b = self
            .buf
            .get(start..start + n)
            .ok_or(CdrError::Truncated(start))?;
        self.pos += n;
        match b.split_last() {
            Some((0, s)) => std::str::from_utf8(s)
                .map(str::to_string)
                .map_err(|_| CdrError::BadString(start)),
            _ => Err(CdrError::BadString(start)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        // int32 at offset 0, then float64 aligned to 8: 4 bytes of padding.
        let mut w = CdrWriter::new();
        w.i32(7).f64(1.5);
        let b = w.finish();
        assert_eq!(b.len(), 4 + 4 + 4 + 8);
        assert_eq!(&b[..4], &CDR_LE_HEADER);
        assert_eq!(&b[4..8], &7i32.to_le_bytes());
        assert_eq!(&b[12..20], &1.5f64.to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.i32().unwrap(), 7);
        assert_eq!(r.f64().unwrap(), 1.5);
        assert!(r.f64().is_err());
    }

    #[test]
    fn strings_round_trip_with_their_nul() {
        let mut w = CdrWriter::new();
        w.string("base_link").u32(3);
        let b = w.finish();
        assert_eq!(&b[4..8], &10u32.to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.string().unwrap(), "base_link");
        assert_eq!(r.u32().unwrap(), 3);
        assert!(CdrReader::new(&[1, 0, 0, 0]).is_err());
    }
}
