//! A recording file served to the core by positioned reads.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use rovmap_core::recording::{ByteSource, SourceError};

/// A file opened for positioned reads.
pub struct FileSource {
    file: File,
    len: u64,
}

impl FileSource {
    /// Opens `path`.
    pub fn open(path: &Path) -> std::io::Result<FileSource> {
        let file = File::open(path)?;
        let len = file.metadata()?.len();
        Ok(FileSource { file, len })
    }

    /// File size in bytes.
    pub fn len(&self) -> u64 {
        self.len
    }
}

impl ByteSource for FileSource {
    fn size(&self) -> u64 {
        self.len
    }

    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        let fail = |e: std::io::Error| SourceError { offset, len: buf.len() as u64, reason: e.to_string() };
        self.file.seek(SeekFrom::Start(offset)).map_err(fail)?;
        self.file.read_exact(buf).map_err(|e| SourceError { offset, len: buf.len() as u64, reason: e.to_string() })
    }
}
