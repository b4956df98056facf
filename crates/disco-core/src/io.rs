//! Whole-or-absent file writes: every result, saved run and table goes
//! through [`write_atomic`], so a file on disk is either complete or missing,
//! whenever the process is killed.

use std::fs;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use serde::Serialize;

use crate::error::{DiscoError, Result};

/// The suffix of the temporary files atomic writes go through
/// (`<name>.<pid>-<n>.tmp`, beside the target): never a result.
pub const TEMP_SUFFIX: &str = ".tmp";

/// Temporary files made by this process so far (their names' `n`).
static TEMPORARIES: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically: a temporary file in the same folder,
/// then renamed into place, so the file is whole or absent.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let dir = match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => d,
        None => Path::new("."),
    };
    fs::create_dir_all(dir).map_err(|e| DiscoError::io("create folder", dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // A fresh name: a temporary that a killed process of the same pid left
    // behind is stepped over, never reused or removed.
    let mut attempts = 0;
    let (tmp, mut file) = loop {
        let n = TEMPORARIES.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!("{name}.{}-{n}{TEMP_SUFFIX}", std::process::id()));
        attempts += 1;
        match fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempts < 1000 => continue,
            Err(e) => return Err(DiscoError::io("create a temporary file in", dir, e)),
        }
    };
    if let Err(e) = file.write_all(bytes) {
        let _ = fs::remove_file(&tmp);
        return Err(DiscoError::io("write", tmp, e));
    }
    drop(file);
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        DiscoError::io("move into place", path, e)
    })
}

/// Writes a value as pretty JSON, atomically (saved runs, resolved configs).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let json = serde_json::to_string_pretty(value).map_err(|e| DiscoError::Table(e.to_string()))?;
    write_atomic(path, json.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replace_the_file_whole_and_leave_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/run.json");
        write_atomic(&path, b"first").unwrap();
        write_json(&path, &vec![1, 2, 3]).unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "[\n  1,\n  2,\n  3\n]");
        let names: Vec<_> = fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names, ["run.json"]);
    }

    /// Temporaries a killed process of the same pid left behind are stepped
    /// over and left alone.
    #[test]
    fn a_stale_temporary_of_the_same_name_is_stepped_over() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.json");
        let next = TEMPORARIES.load(Ordering::Relaxed);
        let stale: Vec<_> = (next..next + 3)
            .map(|n| {
                dir.path()
                    .join(format!("run.json.{}-{n}{TEMP_SUFFIX}", std::process::id()))
            })
            .collect();
        for s in &stale {
            fs::write(s, b"stale").unwrap();
        }
        write_atomic(&path, b"fresh").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"fresh");
        for s in &stale {
            assert_eq!(fs::read(s).unwrap(), b"stale");
        }
    }

    #[test]
    fn a_folder_in_the_way_is_an_error_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("taken");
        fs::create_dir(&path).unwrap();
        let err = write_atomic(&path, b"x").unwrap_err().to_string();
        assert!(err.contains("taken"), "{err}");
        assert_eq!(
            fs::read_dir(dir.path()).unwrap().count(),
            1,
            "the temporary was removed"
        );
    }
}
