//! Files that survive a crash (write to a temporary file, fsync, rename), and
//! reading a file with a cap on its size.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Caps on what a loader reads: far above any real file of its kind, far below the
/// machine's memory, so `/dev/zero` or a runaway file is an error, not a hang.
pub const MAX_PRESET_BYTES: u64 = 1 << 20;
/// run.json.
pub const MAX_RUN_INFO_BYTES: u64 = 1 << 20;
/// A policy file (JSON).
pub const MAX_POLICY_BYTES: u64 = 64 << 20;
/// A run's summary.json (its evaluation: 100 episodes of path metrics, the fixed-goal path).
pub const MAX_SUMMARY_BYTES: u64 = 64 << 20;
/// A CSV: hand trajectories, per-trial table, action rows, 25-column transitions.
pub const MAX_CSV_BYTES: u64 = 256 << 20;
/// A binary demo buffer (about 5 million transitions).
pub const MAX_DEMO_BUFFER_BYTES: u64 = 512 << 20;
/// A checkpoint (networks, Adam moments and both buffers).
pub const MAX_CHECKPOINT_BYTES: u64 = 16 << 30;

/// Reads a whole file of at most `cap` bytes; a larger (or endless) one is an
/// `InvalidData` error that names the cap. The caller names the file.
pub fn read_capped(path: &Path, cap: u64) -> std::io::Result<Vec<u8>> {
    refuse_pipes(path)?;
    let file = std::fs::File::open(path)?;
    let too_large = || {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "larger than the cap of {} for this kind of file",
                show_bytes(cap)
            ),
        )
    };
    let known = file
        .metadata()
        .ok()
        .filter(|m| m.is_file())
        .map(|m| m.len());
    if known.is_some_and(|len| len > cap) {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(known.unwrap_or(0).min(cap) as usize);
    // One byte past the cap tells a file of exactly `cap` bytes from a larger one.
    file.take(cap.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(too_large());
    }
    Ok(bytes)
}

/// A FIFO or a socket would block the reader until some writer came (forever):
/// an `InvalidInput` error instead. Devices are read (to the cap).
fn refuse_pipes(path: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::FileTypeExt;
    let kind = std::fs::metadata(path)?.file_type();
    let what = if kind.is_fifo() {
        "a FIFO"
    } else if kind.is_socket() {
        "a socket"
    } else {
        return Ok(());
    };
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("{what}, not a regular file: expected a file"),
    ))
}

/// [`read_capped`] for text: not UTF-8 is an `InvalidData` error naming the offset.
pub fn read_text_capped(path: &Path, cap: u64) -> std::io::Result<String> {
    String::from_utf8(read_capped(path, cap)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// "64 MiB (67108864 bytes)".
fn show_bytes(n: u64) -> String {
    if n >= 1 << 20 && n.is_multiple_of(1 << 20) {
        format!("{} MiB ({n} bytes)", n >> 20)
    } else {
        format!("{n} bytes")
    }
}

/// Replaces `path` with `bytes` atomically: readers see the old or the new file, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_all(&[(path, bytes)]).map_err(|(_, e)| e)
}

/// Replaces several files together: each is written to a temporary and synced
/// first, then they are renamed in order; when a rename fails, the files already
/// renamed get their old contents back. Only a crash between two renames leaves
/// the first files new and the rest old, so put first the file that lets a reader
/// tell (`demo::write_trials` puts the trajectories, which carry the table's
/// checksum). The error names the file that failed.
pub fn write_atomic_all<'a>(files: &[(&'a Path, &[u8])]) -> Result<(), (&'a Path, std::io::Error)> {
    let mut temporaries: Vec<PathBuf> = Vec::with_capacity(files.len());
    let remove_all = |paths: &[PathBuf]| {
        for p in paths {
            let _ = std::fs::remove_file(p);
        }
    };
    for &(path, bytes) in files {
        let written = sibling(path, "tmp").and_then(|tmp| {
            temporaries.push(tmp.clone());
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(bytes)?;
            f.sync_all()
        });
        if let Err(e) = written {
            remove_all(&temporaries);
            return Err((path, e));
        }
    }
    // What each file was before its rename, to put it back if a later one fails.
    enum Before {
        Absent,
        Kept(PathBuf),
        Lost,
    }
    let mut before: Vec<Before> = Vec::with_capacity(files.len());
    for (i, (&(path, _), tmp)) in files.iter().zip(&temporaries).enumerate() {
        let last = i + 1 == files.len();
        let state = if !path.is_file() {
            Before::Absent
        } else if last {
            Before::Lost
        } else {
            match sibling(path, "old.tmp") {
                Ok(old) if std::fs::hard_link(path, &old).is_ok() => Before::Kept(old),
                _ => Before::Lost,
            }
        };
        if let Err(e) = std::fs::rename(tmp, path) {
            if let Before::Kept(old) = &state {
                let _ = std::fs::remove_file(old);
            }
            for (&(done, _), was) in files.iter().zip(&before) {
                let _ = match was {
                    Before::Absent => std::fs::remove_file(done),
                    Before::Kept(old) => std::fs::rename(old, done),
                    Before::Lost => Ok(()),
                };
            }
            remove_all(&temporaries[i..]);
            return Err((path, e));
        }
        before.push(state);
    }
    for was in &before {
        if let Before::Kept(old) = was {
            let _ = std::fs::remove_file(old);
        }
    }
    // Persist the renames themselves.
    for &(path, _) in files {
        if let Ok(d) = std::fs::File::open(directory(path)) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

fn directory(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// `DIR/.NAME.PID.SUFFIX`, a hidden file beside `path` that this process owns.
fn sibling(path: &Path, suffix: &str) -> std::io::Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    Ok(directory(path).join(format!(
        ".{}.{}.{suffix}",
        name.to_string_lossy(),
        std::process::id()
    )))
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

    #[test]
    fn a_failed_rename_puts_the_files_already_replaced_back() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        write_atomic_all(&[(&a, b"a1"), (&b, b"b1")]).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"a1");
        assert_eq!(std::fs::read(&b).unwrap(), b"b1");
        // The second target becomes a directory: the first keeps its old contents.
        std::fs::remove_file(&b).unwrap();
        std::fs::create_dir_all(b.join("inside")).unwrap();
        let (failed, _) = write_atomic_all(&[(&a, b"a2"), (&b, b"b2")]).unwrap_err();
        assert_eq!(failed, b.as_path());
        assert_eq!(std::fs::read(&a).unwrap(), b"a1");
        // A first file that did not exist before is removed again.
        let c = dir.path().join("c");
        assert!(write_atomic_all(&[(&c, b"c"), (&b, b"b2")]).is_err());
        assert!(!c.exists());
        let mut names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        assert_eq!(names, ["a", "b"], "temporaries left behind");
    }

    #[test]
    fn reading_stops_at_the_cap() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        std::fs::write(&p, b"12345").unwrap();
        assert_eq!(read_capped(&p, 5).unwrap(), b"12345");
        let e = read_capped(&p, 4).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert_eq!(
            e.to_string(),
            "larger than the cap of 4 bytes for this kind of file"
        );
        // An endless file: the cap, not the end, stops the read.
        let e = read_capped(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(e.to_string().contains("1 MiB (1048576 bytes)"), "{e}");
        std::fs::write(&p, b"ok\xff").unwrap();
        let e = read_text_capped(&p, 10).unwrap_err().to_string();
        assert!(e.contains("offset 2"), "{e}");
        assert!(read_capped(&dir.path().join("missing"), 9).is_err());
        // A FIFO nobody writes to: refused at once, not waited on.
        let fifo = dir.path().join("fifo");
        assert!(std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
        let e = read_capped(&fifo, 9).unwrap_err();
        assert_eq!(e.to_string(), "a FIFO, not a regular file: expected a file");
    }
}
