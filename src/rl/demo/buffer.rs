//! The demo buffer on disk: a small binary format (the default, fast) and the
//! authors' 25-column CSV (obs(10), act(3), rew(1), obs2(10), done(1)).
//!
//! Binary layout, little-endian: a 32-byte header
//! `magic "IBCDEMO\0" | u32 version | u32 record bytes (100) | u64 count | u64 checksum of the records`
//! (FNV-1a over the records' 64-bit little-endian words)
//! then `count` records of 25 f32 in the CSV's column order (done as 0.0 or 1.0).

use super::{write_atomic, DemoError};
use crate::rl::transition::{Transition, ACT_DIM, OBS_DIM};
use std::fmt::Write as _;
use std::path::Path;

pub const MAGIC: [u8; 8] = *b"IBCDEMO\0";
pub const VERSION: u32 = 1;
/// Columns of a transition row.
pub const COLUMNS: usize = 2 * OBS_DIM + ACT_DIM + 2;
const RECORD: usize = COLUMNS * 4;
const HEADER: usize = 32;

/// FNV-1a over 64-bit little-endian words (the last one zero-padded): a check
/// against corruption, eight bytes per multiply.
fn checksum(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        h ^= u64::from_le_bytes([w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]]);
        h = h.wrapping_mul(0x100000001b3);
    }
    let rest = words.remainder();
    if !rest.is_empty() {
        let mut last = [0u8; 8];
        last[..rest.len()].copy_from_slice(rest);
        h ^= u64::from_le_bytes(last);
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// The 25 values of a transition in column order.
pub fn row(t: &Transition) -> [f32; COLUMNS] {
    t.columns()
}

/// A transition from 25 values; the error names the offending column (1-based).
pub fn from_row(r: &[f32; COLUMNS]) -> Result<Transition, String> {
    if let Some(c) = r.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "column {} ({}) is {}, expected a finite number",
            c + 1,
            column_name(c),
            r[c]
        ));
    }
    let done = r[COLUMNS - 1];
    if done != 0.0 && done != 1.0 {
        return Err(format!("done is {done}, expected 0 or 1"));
    }
    Transition::from_columns(r).ok_or_else(|| "not a transition".to_string())
}

/// The header of the 25-column CSV (`obs_0..obs_9, act_0..act_2, rew,
/// obs2_0..obs2_9, done`), the only first line taken as one.
pub const COLUMN_NAMES: [&str; COLUMNS] = [
    "obs_0", "obs_1", "obs_2", "obs_3", "obs_4", "obs_5", "obs_6", "obs_7", "obs_8", "obs_9",
    "act_0", "act_1", "act_2", "rew", "obs2_0", "obs2_1", "obs2_2", "obs2_3", "obs2_4", "obs2_5",
    "obs2_6", "obs2_7", "obs2_8", "obs2_9", "done",
];

pub fn column_name(c: usize) -> &'static str {
    COLUMN_NAMES[c]
}

pub fn encode_transitions(transitions: &[Transition]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(HEADER + transitions.len() * RECORD);
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(RECORD as u32).to_le_bytes());
    bytes.extend_from_slice(&(transitions.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&[0u8; 8]);
    for t in transitions {
        t.write_le(&mut bytes);
    }
    let sum = checksum(&bytes[HEADER..]);
    bytes[24..32].copy_from_slice(&sum.to_le_bytes());
    bytes
}

/// Decodes a binary demo buffer; `name` is used in error messages.
pub fn decode_transitions(bytes: &[u8], name: &str) -> Result<Vec<Transition>, DemoError> {
    let err = |message: String| DemoError::File {
        path: name.to_string(),
        message,
    };
    if bytes.len() < HEADER || bytes[..8] != MAGIC {
        return Err(err(format!(
            "not an ibcdmp demo buffer (expected the magic \"IBCDEMO\" and a {HEADER}-byte header; {} bytes)",
            bytes.len()
        )));
    }
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap_or([0; 4]));
    let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().unwrap_or([0; 8]));
    let version = u32_at(8);
    if version != VERSION {
        return Err(err(format!("format version {version}, expected {VERSION}")));
    }
    let record = u32_at(12) as usize;
    if record != RECORD {
        return Err(err(format!(
            "records of {record} bytes, expected {RECORD} ({COLUMNS} f32)"
        )));
    }
    let count = u64_at(16);
    let expected = usize::try_from(count)
        .ok()
        .and_then(|c| c.checked_mul(RECORD))
        .and_then(|b| b.checked_add(HEADER));
    if expected != Some(bytes.len()) {
        return Err(err(format!(
            "header says {count} transitions ({} bytes), but the file has {} bytes (truncated or corrupt)",
            expected.map_or("too many".to_string(), |e| e.to_string()),
            bytes.len()
        )));
    }
    let sum = checksum(&bytes[HEADER..]);
    if sum != u64_at(24) {
        return Err(err(format!(
            "checksum {sum:016x} does not match the header's {:016x} (corrupt)",
            u64_at(24)
        )));
    }
    let mut out = Vec::with_capacity(count as usize);
    for (i, chunk) in bytes[HEADER..].chunks_exact(RECORD).enumerate() {
        let mut r = [0.0f32; COLUMNS];
        for (c, v) in chunk.chunks_exact(4).enumerate() {
            r[c] = f32::from_le_bytes([v[0], v[1], v[2], v[3]]);
        }
        out.push(from_row(&r).map_err(|m| err(format!("transition {i}: {m}")))?);
    }
    Ok(out)
}

/// Writes the binary demo buffer atomically.
pub fn save_transitions(path: &Path, transitions: &[Transition]) -> Result<(), DemoError> {
    write_atomic(path, &encode_transitions(transitions))
}

pub fn load_transitions(path: &Path) -> Result<Vec<Transition>, DemoError> {
    let shown = path.display().to_string();
    let bytes = crate::util::fsutil::read_capped(path, crate::util::fsutil::MAX_DEMO_BUFFER_BYTES)
        .map_err(|error| DemoError::Read {
            path: shown.clone(),
            error,
        })?;
    decode_transitions(&bytes, &shown)
}

/// The 25-column CSV text with a header; floats in their shortest exact form.
pub fn transitions_csv(transitions: &[Transition]) -> String {
    let mut out = String::with_capacity(64 + transitions.len() * 220);
    out.push_str(&COLUMN_NAMES.join(","));
    out.push('\n');
    for t in transitions {
        let r = row(t);
        for (c, v) in r.iter().enumerate() {
            if c > 0 {
                out.push(',');
            }
            if c == COLUMNS - 1 {
                out.push(if t.done { '1' } else { '0' });
            } else {
                let _ = write!(out, "{v}");
            }
        }
        out.push('\n');
    }
    out
}

pub fn write_transitions_csv(path: &Path, transitions: &[Transition]) -> Result<(), DemoError> {
    write_atomic(path, transitions_csv(transitions).as_bytes())
}

/// Reads the authors' 25-column format: every value finite and within f32 range,
/// done 0 or 1; a header line is optional.
pub fn read_transitions_csv(path: &Path) -> Result<Vec<Transition>, DemoError> {
    let table = crate::util::csv::read_table(path, &COLUMN_NAMES)?;
    rows_to_transitions(&table, &path.display().to_string())
}

pub fn parse_transitions_csv(text: &str, name: &str) -> Result<Vec<Transition>, DemoError> {
    let table = crate::util::csv::parse_table(text, &COLUMN_NAMES, name)?;
    rows_to_transitions(&table, name)
}

fn rows_to_transitions(
    table: &crate::util::csv::Table,
    name: &str,
) -> Result<Vec<Transition>, DemoError> {
    if table.rows.is_empty() {
        return Err(DemoError::File {
            path: name.to_string(),
            message: format!("no transitions, expected rows of {COLUMNS} numbers"),
        });
    }
    let mut out = Vec::with_capacity(table.rows.len());
    for (row, &line) in table.rows.iter().zip(&table.lines) {
        let mut r = [0.0f32; COLUMNS];
        for (c, &v) in row.iter().enumerate() {
            r[c] = v as f32;
            if !r[c].is_finite() {
                return Err(DemoError::Line {
                    path: name.to_string(),
                    line,
                    message: format!(
                        "column {} ({}) is {v:e}, beyond the f32 range",
                        c + 1,
                        column_name(c),
                    ),
                });
            }
        }
        let t = from_row(&r).map_err(|message| DemoError::Line {
            path: name.to_string(),
            line,
            message,
        })?;
        out.push(t);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: usize) -> Vec<Transition> {
        (0..n)
            .map(|i| {
                let f = i as f32;
                Transition {
                    obs: std::array::from_fn(|k| f * 0.1 + k as f32 * 1e-3 - 0.2),
                    action: [5.0, -5.0, f.sin()],
                    reward: -(f * 0.37).powi(2) - 1e-7,
                    next_obs: std::array::from_fn(|k| f * 0.1 + k as f32 * 1e-3 + 1.0 / 3.0),
                    done: i % 7 == 6,
                }
            })
            .collect()
    }

    #[test]
    fn binary_round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("demo.bin");
        let ts = sample(300);
        save_transitions(&path, &ts).unwrap();
        assert_eq!(load_transitions(&path).unwrap(), ts);
        assert_eq!(std::fs::metadata(&path).unwrap().len(), 32 + 300 * 100);
        save_transitions(&path, &[]).unwrap();
        assert!(load_transitions(&path).unwrap().is_empty());
        // No temporary file is left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn csv_round_trip_is_exact() {
        let ts = sample(50);
        let text = transitions_csv(&ts);
        assert!(text.starts_with("obs_0,"));
        assert!(text.lines().next().unwrap().ends_with(",obs2_9,done"));
        assert_eq!(parse_transitions_csv(&text, "a.csv").unwrap(), ts);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("demo.csv");
        write_transitions_csv(&path, &ts).unwrap();
        assert_eq!(read_transitions_csv(&path).unwrap(), ts);
    }

    #[test]
    fn corrupt_or_foreign_binaries_are_clear_errors() {
        let good = encode_transitions(&sample(10));
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (vec![], "not an ibcdmp demo buffer"),
            (b"obs_0,obs_1\n1,2\n".to_vec(), "not an ibcdmp demo buffer"),
            (good[..good.len() - 3].to_vec(), "truncated"),
            (
                {
                    let mut b = good.clone();
                    b[8] = 9;
                    b
                },
                "version 9",
            ),
            (
                {
                    let mut b = good.clone();
                    b[100] ^= 0x40;
                    b
                },
                "checksum",
            ),
            (
                {
                    let mut b = good.clone();
                    b[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
                    b
                },
                "truncated or corrupt",
            ),
        ];
        for (bytes, want) in cases {
            let e = decode_transitions(&bytes, "x.bin").unwrap_err().to_string();
            assert!(
                e.starts_with("x.bin: ") && e.contains(want),
                "{e:?} lacks {want:?}"
            );
        }
        let e = load_transitions(Path::new("/nonexistent/x.bin"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/x.bin"), "{e}");
    }

    #[test]
    fn malformed_csv_is_a_clear_error() {
        let text = transitions_csv(&sample(3));
        let mut lines: Vec<&str> = text.lines().collect();
        let truncated = format!("{}\n{}", lines[..3].join("\n"), &lines[3][..20]);
        let nan = text.replacen("5,-5", "NaN,-5", 1);
        lines.truncate(1);
        let header_only = lines.join("\n");
        let huge = text.replacen("5,-5", "1e300,-5", 1);
        let cases = [
            (truncated, "columns, expected 25"),
            (nan, "finite"),
            (header_only, "no transitions"),
            (String::new(), "no transitions"),
            (huge, "beyond the f32 range"),
            ("1,2,3\n".to_string(), "3 columns, expected 25"),
        ];
        for (t, want) in cases {
            let e = parse_transitions_csv(&t, "a.csv").unwrap_err().to_string();
            assert!(
                e.contains("a.csv") && e.contains(want),
                "{e:?} lacks {want:?}"
            );
        }
        // A done value other than 0/1 names its line (sample 6 is the first done).
        let text = transitions_csv(&sample(8));
        let e = parse_transitions_csv(&text.replace(",1\n", ",0.5\n"), "a.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 8") && e.contains("done is 0.5"), "{e}");
    }
}
