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

/// The environment variable of the fault hook (off when unset): the chaos
/// check (`scripts/chaos-check.sh`) kills a process inside a write with it.
/// `write:K` aborts the process (as a kill would: no unwinding, no cleanup)
/// in the middle of its K-th atomic write (1-based), the temporary file
/// made and part of the bytes (or none yet, still buffered) in it;
/// `recording:K` in its K-th recording's finish, the
/// file written whole but not yet moved into place ([`fault_point`]).
pub const FAULT_ENV: &str = "DISCO_FAULT";

/// Events of each fault kind so far (`write`, `recording`).
static FAULT_EVENTS: [AtomicU64; 2] = [AtomicU64::new(0), AtomicU64::new(0)];

/// The fault hook: counts an event of `kind` (`"write"` or `"recording"`)
/// and aborts the process if [`FAULT_ENV`] names this event. Off (one
/// environment lookup, cached) unless the variable is set.
pub fn fault_point(kind: &str) {
    static TARGET: std::sync::OnceLock<Option<(String, u64)>> = std::sync::OnceLock::new();
    let target = TARGET.get_or_init(|| {
        let v = std::env::var(FAULT_ENV).ok()?;
        let (k, n) = v.split_once(':')?;
        Some((k.to_string(), n.parse().ok()?))
    });
    let Some((k, n)) = target else {
        return;
    };
    let slot = match kind {
        "write" => 0,
        "recording" => 1,
        _ => return,
    };
    let count = FAULT_EVENTS[slot].fetch_add(1, Ordering::SeqCst) + 1;
    if k == kind && count == *n {
        eprintln!("{FAULT_ENV}={k}:{n}: aborting inside {kind} {count}");
        std::process::abort();
    }
}

/// Removes the temporaries of [`write_atomic`] under `dir` (recursively,
/// not following links; only files named as it names them,
/// `<name>.<pid>-<n>.tmp`) that no live write will rename: those of a
/// process that no longer runs on this machine, ten seconds old, and any ten
/// minutes old. An atomic write renames its temporary within a second, so a
/// slice on another machine that shares the folder (its pid unknown here)
/// loses one only if its write takes ten seconds. Returns how many it removed.
pub fn remove_orphan_temporaries(dir: &Path) -> Result<usize> {
    let Ok(rd) = fs::read_dir(dir) else {
        return Ok(0);
    };
    let mut n = 0;
    for e in rd.flatten() {
        let p = e.path();
        let Ok(kind) = e.file_type() else {
            continue;
        };
        if kind.is_dir() {
            n += remove_orphan_temporaries(&p)?;
            continue;
        }
        if !kind.is_file() {
            continue;
        }
        let name = p
            .file_name()
            .map(|x| x.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some(stem) = name.strip_suffix(TEMP_SUFFIX) else {
            continue;
        };
        let Some(pid) = stem
            .rsplit_once('.')
            .and_then(|(_, tag)| tag.split_once('-'))
            .filter(|(_, k)| k.parse::<u64>().is_ok())
            .and_then(|(pid, _)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        let age = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .unwrap_or_default();
        // (Where there is no /proc, only the age decides.)
        let gone = pid != std::process::id()
            && Path::new("/proc/self").exists()
            && !Path::new("/proc").join(pid.to_string()).exists();
        let orphan = age.as_secs() >= 600 || (gone && age.as_secs() >= 10);
        if orphan {
            fs::remove_file(&p).map_err(|err| DiscoError::io("remove", &p, err))?;
            n += 1;
        }
    }
    Ok(n)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder,
/// then renamed into place, so the file is whole or absent.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    write_atomic_with(path, |file| {
        let half = bytes.len() / 2;
        file.write_all(&bytes[..half])?;
        fault_point("write");
        file.write_all(&bytes[half..])
    })
}

/// Writes `path` atomically as [`write_atomic`] does, its bytes streamed by
/// `write` into a buffered temporary (so a large file is never whole in
/// memory); a `write` that fails leaves no temporary.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<fs::File>) -> std::io::Result<()>,
) -> Result<()> {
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
    let (tmp, file) = loop {
        let n = TEMPORARIES.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!("{name}.{}-{n}{TEMP_SUFFIX}", std::process::id()));
        attempts += 1;
        match fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempts < 1000 => continue,
            Err(e) => return Err(DiscoError::io("create a temporary file in", dir, e)),
        }
    };
    let mut file = std::io::BufWriter::new(file);
    if let Err(e) = write(&mut file).and_then(|()| file.flush()) {
        drop(file);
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
    use std::io::Write as _;
    write_atomic_with(path, |file| {
        serde_json::to_writer_pretty(&mut *file, value).map_err(std::io::Error::other)?;
        // (Flushed first, so a fault here leaves a temporary with the bytes.)
        file.flush()?;
        fault_point("write");
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A streamed write is the file whole once it returns, and a failed one
    /// leaves neither the file nor a temporary (nor replaces an older file).
    #[test]
    fn a_streamed_write_is_whole_or_leaves_nothing() {
        use std::io::Write as _;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.json");
        write_atomic_with(&path, |w| w.write_all(&[b'x'; 100_000])).unwrap();
        assert_eq!(fs::read(&path).unwrap().len(), 100_000);
        let e = write_atomic_with(&path, |w| {
            w.write_all(&[b'y'; 50_000])?;
            Err(std::io::Error::other("the writer gave up"))
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("the writer gave up"), "{e}");
        assert_eq!(fs::read(&path).unwrap(), vec![b'x'; 100_000], "the older file stays");
        let names: Vec<_> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["t.json"], "no temporary is left");
    }

    /// A temporary is removed when its process is gone and it is ten seconds
    /// old, or when it is ten minutes old; a fresh one, one of a live process
    /// and every other file (a `.tmp` not named as ours included) stay.
    #[test]
    fn only_orphaned_temporaries_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let ago = |secs: u64| std::time::SystemTime::now() - std::time::Duration::from_secs(secs);
        let make = |name: &str, secs: u64| {
            let p = dir.path().join("sub").join(name);
            fs::create_dir_all(p.parent().unwrap()).unwrap();
            let f = fs::File::create(&p).unwrap();
            f.set_modified(ago(secs)).unwrap();
            p
        };
        // (pid 1 always runs; 4294967 is above Linux's largest pid.)
        let dead_old = make("a.json.4294967-0.tmp", 12);
        let dead_fresh = make("b.json.4294967-1.tmp", 0);
        let live_old = make("c.json.1-2.tmp", 60);
        let ours = make(&format!("d.json.{}-3.tmp", std::process::id()), 60);
        let ancient = make("e.json.1-4.tmp", 700);
        let result = make("f.json", 700);
        let foreign = make("notes.tmp", 700);
        assert_eq!(remove_orphan_temporaries(dir.path()).unwrap(), 2);
        for (p, kept) in [
            (dead_old, false),
            (dead_fresh, true),
            (live_old, true),
            (ours, true),
            (ancient, false),
            (result, true),
            (foreign, true),
        ] {
            assert_eq!(p.exists(), kept, "{}", p.display());
        }
    }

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
