//! Reading text files (BOM, CRLF, UTF-8 errors with a line) and writing
//! atomically (temporary file in the same folder, then rename).

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Largest input file (bytes): 256 MiB holds some 2.5 million measurement
/// rows, far beyond any tracker campaign, and bounds the memory a run takes
/// (the text, then the parsed data, a few times the file's size).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Largest robot or study file (bytes): such files are a few kilobytes; the
/// TOML parser needs many times a file's size in memory.
pub const MAX_TOML_BYTES: u64 = 16 << 20;

/// Longest line of a CSV or TOML input (bytes): a measurement row is under
/// 1 KiB; a longer line is not data (JSON inputs have no line limit: a
/// result written on one line is valid).
pub const MAX_LINE_BYTES: usize = 64 << 10;

/// The path that means standard input (or, for `--out`, standard output).
pub fn is_stdio(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Reads a UTF-8 CSV or TOML input (`-` = standard input) within
/// [`MAX_FILE_BYTES`] and [`MAX_LINE_BYTES`], dropping a byte-order mark.
/// A missing or unreadable file is bad input (exit 2) naming its path.
pub fn read_text(path: &Path) -> Result<String> {
    read_text_with(path, MAX_FILE_BYTES, Some(MAX_LINE_BYTES))
}

/// [`read_text`] with a size limit and an optional line-length limit.
pub fn read_text_with(path: &Path, max_bytes: u64, max_line: Option<usize>) -> Result<String> {
    text_of(path, read_bytes(path, max_bytes)?, max_line)
}

/// The bytes of an input (`-` = standard input) as they are on disk, within
/// `max_bytes` (the first half of [`read_text_with`]: the provenance hashes
/// these bytes, the parser reads [`text_of`] them; one read of the file).
pub fn read_bytes(path: &Path, max_bytes: u64) -> Result<Vec<u8>> {
    let refuse = |msg: String| Error::input(path, None, msg);
    let too_big =
        || refuse(format!("larger than {} MiB: not an axcal input (the limit bounds memory; see docs/formats.md)", max_bytes >> 20));
    let mut bytes = Vec::new();
    {
        use std::io::Read;
        let reader: Box<dyn Read> = if is_stdio(path) {
            Box::new(std::io::stdin().lock())
        } else {
            let f = std::fs::File::open(path).map_err(|e| refuse(format!("cannot read the file: {}", io_reason(&e))))?;
            let meta = f.metadata().map_err(|e| refuse(format!("cannot read the file: {}", io_reason(&e))))?;
            if meta.is_dir() {
                return Err(refuse("is a folder, not a file".into()));
            }
            if meta.is_file() && meta.len() > max_bytes {
                return Err(too_big());
            }
            // The whole file in one read (and one end-of-file probe) where
            // read_to_end alone starts at 32 bytes and doubles: 12 reads and
            // as many copies for 40 KB, and a 128 MiB buffer for 78 MB.
            if meta.is_file() {
                bytes.reserve_exact(meta.len() as usize + 1);
            }
            Box::new(f)
        };
        reader.take(max_bytes + 1).read_to_end(&mut bytes).map_err(|e| refuse(format!("cannot read the file: {}", io_reason(&e))))?;
    }
    if bytes.len() as u64 > max_bytes {
        return Err(too_big());
    }
    Ok(bytes)
}

/// An input's bytes as text (the second half of [`read_text_with`]): a
/// byte-order mark dropped, lines within `max_line`, valid UTF-8.
pub fn text_of(path: &Path, mut bytes: Vec<u8>, max_line: Option<usize>) -> Result<String> {
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        bytes.drain(..3);
    }
    // A line too long is refused before invalid UTF-8 (the first check in
    // the file's order): on valid text the lines are found by `str`'s
    // memchr search, on invalid text byte by byte.
    let long_line = |max: usize, lines: &mut dyn Iterator<Item = usize>| -> Result<()> {
        match (1..).zip(lines).find(|(_, len)| *len > max) {
            Some((line, _)) => Err(Error::input(path, Some(line), format!("line longer than {} KiB: not a row of data", max >> 10))),
            None => Ok(()),
        }
    };
    // A CSV or TOML file whose lines end in a carriage return alone (classic
    // Mac OS) is one line to every reader here: said as such, not as the
    // "empty file" or "line too long" it would otherwise be (issue #25).
    // JSON (no line limit) takes any whitespace, so it is left alone.
    if max_line.is_some() && !bytes.contains(&b'\n') && bytes.trim_ascii_end().contains(&b'\r') {
        return Err(Error::input(
            path,
            Some(1),
            "its lines end in a carriage return alone (classic Mac OS line endings): save it with LF or CRLF line endings",
        ));
    }
    // (A file no longer than the limit has no line longer than it.)
    let max_line = max_line.filter(|&max| bytes.len() > max);
    match String::from_utf8(bytes) {
        Ok(s) => {
            if let Some(max) = max_line {
                long_line(max, &mut s.split('\n').map(str::len))?;
            }
            Ok(s)
        }
        Err(e) => {
            let bytes = e.as_bytes();
            if let Some(max) = max_line {
                long_line(max, &mut bytes.split(|&b| b == b'\n').map(<[u8]>::len))?;
            }
            let line = 1 + bytes[..e.utf8_error().valid_up_to()].iter().filter(|&&b| b == b'\n').count();
            Err(Error::input(path, Some(line), "not valid UTF-8 text (save the file as UTF-8)"))
        }
    }
}

/// An I/O error's reason without the "(os error N)" tail.
fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => e.to_string(),
    }
}

/// Refuses an `--out` path that is not a regular file or absent: a FIFO, a
/// device, a folder, a symbolic link (the rename would replace the link, not
/// its target), a read-only file, a path ending in `/`, or a folder that does
/// not exist. `-` (standard output) passes.
pub fn check_out_path(path: &Path) -> Result<()> {
    if is_stdio(path) {
        return Ok(());
    }
    let refuse = |why: &str| Err(Error::Options(format!("--out {}: {why}", path.display())));
    let text = path.as_os_str().to_string_lossy();
    if text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR) || path.file_name().is_none() {
        return refuse("is a folder path; give a file name");
    }
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => {
            return refuse("is a symbolic link; axcal replaces files atomically and would replace the link, so give the real path")
        }
        Ok(m) if m.is_dir() => return refuse("is a folder; give a file name"),
        Ok(m) if !m.is_file() => return refuse("is not a regular file (a FIFO or a device?); axcal writes only regular files"),
        Ok(m) if m.permissions().readonly() => return refuse("is read-only; axcal does not replace read-only files"),
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return refuse(&io_reason(&e)),
    }
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return refuse("its folder does not exist");
    }
    Ok(())
}

/// Refuses an output folder (`report --out`, `simulate --out-dir`) that
/// exists but is not a folder.
pub fn check_out_dir(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(m) if m.file_type().is_symlink() && path.is_dir() => Ok(()),
        Ok(_) => Err(Error::Options(format!("--out {}: exists and is not a folder", path.display()))),
        Err(_) => Ok(()),
    }
}

/// 1-based line of byte offset `off` in `text`.
pub fn line_of_offset(text: &str, off: usize) -> usize {
    1 + text.as_bytes()[..off.min(text.len())].iter().filter(|&&b| b == b'\n').count()
}

/// Writes `contents` to `path` atomically: a failed run leaves no half-written file.
/// `-` writes to standard output.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    if is_stdio(path) {
        let mut out = std::io::stdout().lock();
        return out.write_all(contents).and_then(|_| out.flush()).map_err(|source| Error::Io { path: path.to_path_buf(), source });
    }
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
    check_out_path(path)?;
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

#[cfg(test)]
mod tests {
    use super::read_text_with;
    use crate::error::Error;

    /// The line-length and UTF-8 checks, each naming its line; a long line
    /// is refused first wherever the invalid byte is (the order of the
    /// checks before the memchr search); a byte-order mark is dropped.
    #[test]
    fn long_lines_and_bad_utf8_name_their_line() {
        let dir = std::env::temp_dir().join(format!("axcal-text-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("t.csv");
        let read = |bytes: &[u8]| {
            std::fs::write(&f, bytes).unwrap();
            match read_text_with(&f, 1 << 20, Some(16)) {
                Ok(s) => Ok(s),
                Err(Error::Input { line, msg, .. }) => Err((line, msg)),
                Err(e) => panic!("{e}"),
            }
        };
        let long = |r: Result<String, (Option<usize>, String)>, at: usize| {
            let (line, msg) = r.unwrap_err();
            assert_eq!(line, Some(at), "{msg}");
            assert!(msg.contains("longer than"), "{msg}");
        };
        let bad = |r: Result<String, (Option<usize>, String)>, at: usize| {
            let (line, msg) = r.unwrap_err();
            assert_eq!(line, Some(at), "{msg}");
            assert!(msg.contains("UTF-8"), "{msg}");
        };
        assert_eq!(read(b"\xEF\xBB\xBFa,b\r\n1,2\n").unwrap(), "a,b\r\n1,2\n");
        assert_eq!(read("é,ü\n".repeat(10).as_bytes()).unwrap(), "é,ü\n".repeat(10));
        // 16 bytes pass, 17 do not (a file under 16 bytes is never scanned).
        assert_eq!(read(b"0123456789abcdef\n0123456789abcdef").unwrap().len(), 33);
        long(read(b"a\nb\n0123456789abcdefg\nc\n"), 3);
        long(read(b"a\nb\nc\n0123456789abcdefg"), 4);
        long(read(b"\xEF\xBB\xBF0123456789abcdefg\n"), 1);
        bad(read(b"a\nb\xFF\nc\n0123456789abcdef\n"), 2);
        long(read(b"a\nb\xFF\nc\n0123456789abcdefg\n"), 4);
        long(read(b"a\n0123456789abcdefg\nb\xFF\n"), 2);
        bad(read(b"\xC3"), 1);
    }
}
