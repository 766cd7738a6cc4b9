//! Where a command may write: never over one of its inputs, and over an existing
//! file of another kind only when asked (`--force`).

use super::buffer::{COLUMNS, COLUMN_NAMES, MAGIC};
use super::format::{TABLE_HEADER, TRAJECTORY_HEADER};
use super::DemoError;
use std::io::Read;
use std::path::Path;

/// What a file holds, judged from its first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// A demo buffer, binary or 25-column CSV.
    DemoBuffer,
    /// Hand trajectories (`trial,t,x,y,z`).
    Trajectories,
    /// A per-trial table of goal and obstacle.
    TrialTable,
    /// Zero bytes: nothing to lose.
    Empty,
    /// Never replaced, not even with `--force`.
    Directory,
    Other,
}

impl FileKind {
    pub fn describe(self) -> &'static str {
        match self {
            FileKind::DemoBuffer => "a demo buffer",
            FileKind::Trajectories => "hand trajectories",
            FileKind::TrialTable => "a per-trial table",
            FileKind::Empty => "nothing",
            FileKind::Directory => "a directory",
            FileKind::Other => "something else (not written by ibcdmp)",
        }
    }
}

/// The kind of an existing file; `None` when there is no file at `path`.
pub fn file_kind(path: &Path) -> Option<FileKind> {
    let meta = std::fs::metadata(path).ok()?;
    if meta.is_dir() {
        return Some(FileKind::Directory);
    }
    if !meta.is_file() {
        return Some(FileKind::Other);
    }
    let mut head = Vec::with_capacity(4096);
    let read = std::fs::File::open(path).and_then(|f| f.take(4096).read_to_end(&mut head));
    Some(match read {
        Err(_) => FileKind::Other,
        Ok(_) => kind_of(&head),
    })
}

fn kind_of(head: &[u8]) -> FileKind {
    if head.is_empty() {
        return FileKind::Empty;
    }
    if head.starts_with(&MAGIC) {
        return FileKind::DemoBuffer;
    }
    let text = String::from_utf8_lossy(head);
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let Some(first) = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
    else {
        return FileKind::Other;
    };
    let fields: Vec<&str> = first.split(',').map(str::trim).collect();
    let named = |header: &[&str]| {
        fields.len() == header.len()
            && fields
                .iter()
                .zip(header)
                .all(|(f, h)| f.eq_ignore_ascii_case(h))
    };
    if named(&TRAJECTORY_HEADER) {
        FileKind::Trajectories
    } else if named(&TABLE_HEADER) {
        FileKind::TrialTable
    } else if named(&COLUMN_NAMES)
        || (fields.len() == COLUMNS && fields.iter().all(|f| f.parse::<f64>().is_ok()))
    {
        FileKind::DemoBuffer
    } else {
        FileKind::Other
    }
}

/// Whether two paths name the same file (after resolving `.`, `..` and links).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return (x.dev(), x.ino()) == (y.dev(), y.ino());
        }
    }
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Checks that `out` may receive a file of `kind`: it is none of `inputs`, and an
/// existing file there holds the same kind (or nothing), unless `force`.
pub fn check_output(
    out: &Path,
    kind: FileKind,
    inputs: &[&Path],
    force: bool,
) -> Result<(), DemoError> {
    let refuse = |message: String| DemoError::Output {
        path: out.display().to_string(),
        message,
    };
    if let Some(input) = inputs.iter().find(|i| same_file(out, i)) {
        return Err(refuse(format!(
            "it is an input of this command ({}); choose another output",
            input.display()
        )));
    }
    match file_kind(out) {
        None | Some(FileKind::Empty) => Ok(()),
        Some(FileKind::Directory) => Err(refuse(format!(
            "it is a directory, expected the path of {} to write",
            kind.describe()
        ))),
        Some(found) if found == kind || force => Ok(()),
        Some(found) => Err(refuse(format!(
            "it holds {}, not {}; --force overwrites it",
            found.describe(),
            kind.describe()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::demo::buffer;

    #[test]
    fn kinds_are_told_from_the_first_line() {
        let buffer = buffer::encode_transitions(&[]);
        let csv = buffer::transitions_csv(&[]);
        let row = format!("{}\n", vec!["0"; COLUMNS].join(","));
        let table = TABLE_HEADER.join(",");
        let cases: [(&[u8], FileKind); 9] = [
            (&buffer, FileKind::DemoBuffer),
            (csv.as_bytes(), FileKind::DemoBuffer),
            (row.as_bytes(), FileKind::DemoBuffer),
            (
                b"# synthetic\n\ntrial,t,x,y,z\n1,0,0,0,0\n",
                FileKind::Trajectories,
            ),
            ("\u{feff}TRIAL,T,X,Y,Z\n".as_bytes(), FileKind::Trajectories),
            (table.as_bytes(), FileKind::TrialTable),
            (b"", FileKind::Empty),
            (b"my notes\n", FileKind::Other),
            (b"1,2,3\n", FileKind::Other),
        ];
        for (head, want) in cases {
            assert_eq!(kind_of(head), want, "{:?}", String::from_utf8_lossy(head));
        }
    }

    #[test]
    fn an_input_is_never_an_output_and_another_kind_needs_force() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join("t.csv");
        std::fs::write(&t, "trial,t,x,y,z\n").unwrap();
        let linked = dir.path().join("link.csv");
        std::fs::hard_link(&t, &linked).unwrap();
        for out in [t.clone(), dir.path().join("./t.csv"), linked] {
            let e = check_output(&out, FileKind::DemoBuffer, &[&t], true)
                .unwrap_err()
                .to_string();
            assert!(e.contains("is an input"), "{e}");
        }
        let e = check_output(&t, FileKind::DemoBuffer, &[], false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t.csv") && e.contains("hand trajectories") && e.contains("--force"),
            "{e}"
        );
        assert!(check_output(&t, FileKind::DemoBuffer, &[], true).is_ok());
        assert!(check_output(&t, FileKind::Trajectories, &[], false).is_ok());
        assert!(check_output(&dir.path().join("new"), FileKind::DemoBuffer, &[&t], false).is_ok());
        let e = check_output(dir.path(), FileKind::DemoBuffer, &[], true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a directory"), "{e}");
    }
}
