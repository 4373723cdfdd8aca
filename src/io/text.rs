//! Reading text files (BOM, CRLF, UTF-8 errors with a line) and writing
//! atomically (temporary file in the same folder, then rename).

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Reads a UTF-8 text file, dropping a byte-order mark.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
    match std::str::from_utf8(bytes) {
        Ok(s) => Ok(s.to_string()),
        Err(e) => {
            let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
            Err(Error::input(path, Some(line), "not valid UTF-8 text (save the file as UTF-8)"))
        }
    }
}

/// 1-based line of byte offset `off` in `text`.
pub fn line_of_offset(text: &str, off: usize) -> usize {
    1 + text.as_bytes()[..off.min(text.len())].iter().filter(|&&b| b == b'\n').count()
}

/// Writes `contents` to `path` atomically: a failed run leaves no half-written file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(contents))
}

/// [`write_atomic`] for output produced by `fill` as it is written (through a
/// buffer, without the whole text in memory first): a temporary file in the
/// same folder, then renamed over `path` (INTERFACE.md); on any error the
/// temporary file is removed and `path` is untouched. Readers see the old
/// file or the whole new one, never a part.
///
/// No fsync before the rename: it cost 0.4-1.8 ms of every run here (a
/// sixth of a whole `identify` on 720 points) for durability across a power
/// cut in the seconds after a run, which ext4 (`auto_da_alloc`) and btrfs
/// give the rename-over pattern anyway (they flush a file renamed over
/// another before the rename commits); elsewhere the worst case is the last
/// result missing, and the inputs, never written, reproduce it in
/// milliseconds.
pub fn write_atomic_with(path: &Path, fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>) -> Result<()> {
    let io_err = |source| Error::Io { path: path.to_path_buf(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| Error::Options(format!("'{}' is not a file path", path.display())))?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut w = std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(&tmp)?);
        fill(&mut w)?;
        w.into_inner().map_err(|e| e.into_error())?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io_err)
}
