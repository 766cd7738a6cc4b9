//! Files that survive a crash: write to a temporary file, fsync, rename.

use std::io::Write;
use std::path::Path;

/// Replaces `path` with `bytes` atomically: readers see the old or the new file, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // Persist the rename itself.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Removes the temporaries `write_atomic` leaves in `dir` when its process is
/// killed (`.NAME.PID.tmp`); only safe while no other process writes there.
pub fn remove_orphan_temporaries(dir: &Path) -> std::io::Result<usize> {
    let mut removed = 0;
    for entry in std::fs::read_dir(dir)? {
        let name = entry?.file_name();
        let name = name.to_string_lossy();
        let Some(inner) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else {
            continue;
        };
        let from_write_atomic = inner
            .rsplit_once('.')
            .is_some_and(|(file, pid)| !file.is_empty() && pid.parse::<u32>().is_ok());
        if from_write_atomic {
            std::fs::remove_file(dir.join(name.as_ref()))?;
            removed += 1;
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(write_atomic(&dir.path().join("missing/a.bin"), b"x").is_err());
    }

    #[test]
    fn orphan_temporaries_go_and_other_files_stay() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            ".checkpoint.bin.4242.tmp",
            "notes.tmp",
            ".hidden.tmp",
            "run.json",
        ] {
            std::fs::write(dir.path().join(name), b"x").unwrap();
        }
        assert_eq!(remove_orphan_temporaries(dir.path()).unwrap(), 1);
        assert!(!dir.path().join(".checkpoint.bin.4242.tmp").exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
    }
}
