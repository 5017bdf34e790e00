//! Random access to the bytes of a recording, served by the caller.

/// Positioned reads of a recording's bytes.
///
/// The core never opens files: the CLI implements this over a `std::fs::File`,
/// the browser worker over `Blob.slice()` + `FileReaderSync`, tests over memory.
pub trait ByteSource {
    /// Total size in bytes.
    fn size(&self) -> u64;

    /// Fills `buf` with the bytes at `offset..offset + buf.len()`. Reading past
    /// the end is an error.
    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError>;

    /// Reads `len` bytes at `offset` into a new buffer.
    fn read_vec_at(&mut self, offset: u64, len: usize) -> Result<Vec<u8>, SourceError> {
        let end = offset.checked_add(len as u64);
        if end.is_none_or(|end| end > self.size()) {
            return Err(SourceError {
                offset,
                len: len as u64,
                reason: format!("past the end of the {}-byte recording", self.size()),
            });
        }
        let mut buf = vec![0; len];
        self.read_exact_at(offset, &mut buf)?;
        Ok(buf)
    }
}

/// A read the [`ByteSource`] could not serve.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("cannot read {len} bytes at byte {offset}: {reason}")]
pub struct SourceError {
    /// First byte asked for.
    pub offset: u64,
    /// Number of bytes asked for.
    pub len: u64,
    /// What went wrong, from the adapter.
    pub reason: String,
}

/// A recording held in memory.
#[derive(Clone, Debug)]
pub struct MemorySource<B>(pub B);

impl<B: AsRef<[u8]>> ByteSource for MemorySource<B> {
    fn size(&self) -> u64 {
        self.0.as_ref().len() as u64
    }

    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        let bytes = self.0.as_ref();
        let start = usize::try_from(offset).ok().filter(|&s| s <= bytes.len());
        match start.and_then(|s| bytes.get(s..s.checked_add(buf.len())?)) {
            Some(src) => {
                buf.copy_from_slice(src);
                Ok(())
            }
            None => Err(SourceError {
                offset,
                len: buf.len() as u64,
                reason: format!("past the end of the {}-byte recording", bytes.len()),
            }),
        }
    }
}
