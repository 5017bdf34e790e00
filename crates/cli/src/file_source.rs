//! A recording's file (or a split bag's files, one after the other) served
//! to the core by positioned reads.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::PathBuf;

use rovmap_core::recording::{ByteSource, PartSpan, SourceError};

/// Files opened for positioned reads, addressed as one byte range.
pub struct FileSource {
    /// Each file, its first byte in the range, its length.
    files: Vec<(File, u64, u64)>,
    len: u64,
}

impl FileSource {
    /// Opens `paths`, served one after the other.
    pub fn open_all(paths: &[PathBuf]) -> std::io::Result<FileSource> {
        let mut files = Vec::new();
        let mut len = 0;
        for path in paths {
            // Checked before opening: opening a FIFO blocks until a writer
            // appears, and a device or socket has no size to read by range.
            if !std::fs::metadata(path)?.is_file() {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "not a regular file (a FIFO, device or socket cannot be read by byte range)",
                ));
            }
            let file = File::open(path)?;
            let size = file.metadata()?.len();
            files.push((file, len, size));
            len += size;
        }
        Ok(FileSource { files, len })
    }

    /// Total size in bytes.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Where each file lies in the range.
    pub fn spans(&self) -> Vec<PartSpan> {
        self.files.iter().map(|&(_, offset, len)| PartSpan { offset, len }).collect()
    }
}

impl ByteSource for FileSource {
    fn size(&self) -> u64 {
        self.len
    }

    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        let wanted = buf.len() as u64;
        let fail = |reason: String| SourceError { offset, len: wanted, reason };
        let mut done = 0usize;
        while done < buf.len() {
            let at = offset + done as u64;
            let (file, start, size) = self
                .files
                .iter_mut()
                .find(|(_, start, size)| at >= *start && at < start + size)
                .ok_or_else(|| fail(format!("past the end of the {}-byte recording", self.len)))?;
            let n = ((*start + *size - at) as usize).min(buf.len() - done);
            file.seek(SeekFrom::Start(at - *start)).map_err(|e| fail(e.to_string()))?;
            file.read_exact(&mut buf[done..done + n]).map_err(|e| fail(e.to_string()))?;
            done += n;
        }
        Ok(())
    }
}
