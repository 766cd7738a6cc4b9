//! Files that survive a crash (write to a temporary file, fsync, rename), and
//! reading a file with a cap on its size.

use std::io::{Read, Write};
use std::path::Path;

/// Caps on what a loader reads: far above any real file of its kind, far below the
/// machine's memory, so `/dev/zero` or a runaway file is an error, not a hang.
pub const MAX_PRESET_BYTES: u64 = 1 << 20;
/// run.json.
pub const MAX_RUN_INFO_BYTES: u64 = 1 << 20;
/// A policy file (JSON).
pub const MAX_POLICY_BYTES: u64 = 64 << 20;
/// A CSV: hand trajectories, per-trial table, action rows, 25-column transitions.
pub const MAX_CSV_BYTES: u64 = 256 << 20;
/// A binary demo buffer (about 5 million transitions).
pub const MAX_DEMO_BUFFER_BYTES: u64 = 512 << 20;
/// A checkpoint (networks, Adam moments and both buffers).
pub const MAX_CHECKPOINT_BYTES: u64 = 16 << 30;

/// Reads a whole file of at most `cap` bytes; a larger (or endless) one is an
/// `InvalidData` error that names the cap. The caller names the file.
pub fn read_capped(path: &Path, cap: u64) -> std::io::Result<Vec<u8>> {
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
    }
}
