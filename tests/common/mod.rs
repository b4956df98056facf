//! What several integration tests share.

use std::path::Path;

/// A fresh folder (tempfile), removed when dropped; used as a path.
pub struct Tmp(tempfile::TempDir);

impl AsRef<Path> for Tmp {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

impl std::ops::Deref for Tmp {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

/// A fresh folder whose name starts with `prefix`.
pub fn tmp(prefix: &str) -> Tmp {
    Tmp(tempfile::Builder::new()
        .prefix(&format!("{prefix}-"))
        .tempdir()
        .expect("a temporary folder"))
}
