//! A test's scratch folder under the system temp dir, removed when the
//! test ends (thousands of them had accumulated in /tmp). A test that
//! fails (panics) keeps its folder, to look at.

use std::path::{Path, PathBuf};

/// The folder; derefs to its path. Dropped: removed with what it holds,
/// unless the thread is panicking.
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl TempDir {
    /// `temp_dir()/NAME`, emptied and created (NAME should carry the pid).
    pub fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(name);
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
        TempDir(d)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for TempDir {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
