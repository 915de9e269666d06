//! A streaming byte buffer for binary decoding: refills from the file in large blocks and
//! hands out slices, so fixed-stride records decode straight from the buffer.

use std::io::{self, Read};

/// Bytes read from the file per refill.
const BLOCK_BYTES: usize = 1 << 20;

pub(crate) struct Chunks<R> {
    inner: R,
    buf: Vec<u8>,
    start: usize,
    end: usize,
    eof: bool,
}

impl<R: Read> Chunks<R> {
    pub fn new(inner: R, initial: &[u8]) -> Self {
        let mut buf = vec![0; BLOCK_BYTES.max(initial.len())];
        buf[..initial.len()].copy_from_slice(initial);
        Chunks {
            inner,
            buf,
            start: 0,
            end: initial.len(),
            eof: false,
        }
    }

    pub fn available(&self) -> usize {
        self.end - self.start
    }

    /// Makes at least `n` bytes available; `Ok(false)` when the file ends first.
    pub fn ensure(&mut self, n: usize) -> io::Result<bool> {
        if self.available() >= n {
            return Ok(true);
        }
        if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
        if self.buf.len() < n {
            self.buf.resize(n.max(BLOCK_BYTES), 0);
        }
        while self.end < n && !self.eof {
            let target = self.buf.len();
            match self.inner.read(&mut self.buf[self.end..target]) {
                Ok(0) => self.eof = true,
                Ok(k) => self.end += k,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(self.end >= n)
    }

    /// The next `n` bytes; call [`Chunks::ensure`] first.
    pub fn take(&mut self, n: usize) -> &[u8] {
        let s = self.start;
        self.start += n;
        &self.buf[s..s + n]
    }

    /// The bytes left in the file after the current position (reads to the end).
    pub fn rest(&mut self) -> io::Result<Vec<u8>> {
        let mut rest = self.buf[self.start..self.end].to_vec();
        self.inner.read_to_end(&mut rest)?;
        self.start = self.end;
        Ok(rest)
    }
}
