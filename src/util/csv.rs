//! Reading numeric CSV files with errors that name the file, the line and the value.

use crate::util::excerpt::quoted;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("cannot read {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("{path} line {line}: {message}")]
    Row {
        path: String,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    File { path: String, message: String },
}

/// The header of an action file (`rollout --actions`): one force row per step.
pub const ACTION_HEADER: [&str; 3] = ["fx", "fy", "fz"];

/// A numeric table: rows of finite numbers, one per column of its header. The
/// first line may be the header (its names, in any case); any other first line
/// that is not numeric is an error, not a row to drop. A UTF-8 BOM is stripped;
/// blank lines are skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub header: Option<Vec<String>>,
    pub rows: Vec<Vec<f64>>,
    /// The 1-based file line of each row, for error messages downstream.
    pub lines: Vec<usize>,
}

pub fn read_table(path: &Path, header: &[&str]) -> Result<Table, CsvError> {
    let shown = path.display().to_string();
    let bytes = crate::util::fsutil::read_capped(path, crate::util::fsutil::MAX_CSV_BYTES)
        .map_err(|cause| CsvError::Read {
            path: shown.clone(),
            cause,
        })?;
    let text = String::from_utf8(bytes).map_err(|e| CsvError::File {
        path: shown.clone(),
        message: format!(
            "not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ),
    })?;
    parse_table(&text, header, &shown)
}

pub fn parse_table(text: &str, header: &[&str], path: &str) -> Result<Table, CsvError> {
    let columns = header.len();
    let mut table = Table {
        header: None,
        rows: Vec::new(),
        lines: Vec::new(),
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        let fields: Vec<&str> = raw.split(',').map(str::trim).collect();
        let first_content = table.rows.is_empty() && table.header.is_none();
        if first_content && fields.iter().any(|f| f.parse::<f64>().is_err()) {
            let named = fields.len() == columns
                && fields
                    .iter()
                    .zip(header)
                    .all(|(f, h)| f.eq_ignore_ascii_case(h));
            if !named {
                return Err(row_error(
                    path,
                    line,
                    format!(
                        "{} is neither the header \"{}\" nor a row of {columns} numbers",
                        quoted(raw),
                        header.join(",")
                    ),
                ));
            }
            table.header = Some(fields.iter().map(|f| f.to_string()).collect());
            continue;
        }
        if fields.len() != columns {
            return Err(row_error(
                path,
                line,
                format!("{} columns, expected {columns}", fields.len()),
            ));
        }
        let mut row = Vec::with_capacity(columns);
        for (c, f) in fields.iter().enumerate() {
            let v: f64 = f.parse().map_err(|_| {
                row_error(
                    path,
                    line,
                    format!("column {} is {}, expected a number", c + 1, quoted(f)),
                )
            })?;
            if !v.is_finite() {
                return Err(row_error(
                    path,
                    line,
                    format!(
                        "column {} is {}, expected a finite number",
                        c + 1,
                        quoted(f)
                    ),
                ));
            }
            row.push(v);
        }
        table.rows.push(row);
        table.lines.push(line);
    }
    Ok(table)
}

fn row_error(path: &str, line: usize, message: String) -> CsvError {
    CsvError::Row {
        path: path.to_string(),
        line,
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_optional() {
        let t = parse_table("fx,fy,fz\n1,2,3\n\n4,5,6\n", &ACTION_HEADER, "a.csv").unwrap();
        assert_eq!(t.header.unwrap(), ["fx", "fy", "fz"]);
        assert_eq!(t.rows, vec![vec![1.0, 2.0, 3.0], vec![4.0, 5.0, 6.0]]);
        assert_eq!(t.lines, vec![2, 4]);
        assert!(parse_table("1,2,3\n", &ACTION_HEADER, "a.csv")
            .unwrap()
            .header
            .is_none());
    }

    #[test]
    fn errors_name_file_line_and_value() {
        let e = parse_table("1,2,3\n1,x,3\n", &ACTION_HEADER, "a.csv")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "a.csv line 2: column 2 is \"x\", expected a number");
        let e = parse_table("1,2,3\n1,NaN,3\n", &ACTION_HEADER, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("finite"), "{e}");
        let e = parse_table("1,2\n", &ACTION_HEADER, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 1") && e.contains("2 columns, expected 3"),
            "{e}"
        );
        let e = parse_table("1,2,3\nfx,fy,fz\n", &ACTION_HEADER, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn only_the_documented_header_counts_and_a_bom_is_stripped() {
        let t = parse_table("\u{feff}FX, fy ,Fz\n1,2,3\n", &ACTION_HEADER, "a.csv").unwrap();
        assert_eq!(t.rows, vec![vec![1.0, 2.0, 3.0]]);
        let t = parse_table("\u{feff}1,2,3\n", &ACTION_HEADER, "a.csv").unwrap();
        assert_eq!((t.rows.len(), t.lines[0]), (1, 1));
        for first in [
            "1,2,3x",
            "fx,fy,fw",
            "a,b,c",
            "\u{feff}\u{feff}fx,fy,fz",
            "fx,fy",
        ] {
            let e = parse_table(&format!("{first}\n1,2,3\n"), &ACTION_HEADER, "a.csv")
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("a.csv line 1: ") && e.contains("neither the header \"fx,fy,fz\""),
                "{e}"
            );
        }
        let e = parse_table("1,2,3\n1,\u{1b}[2J,3\n", &ACTION_HEADER, "a.csv")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "a.csv line 2: column 2 is \"\\u{1b}[2J\", expected a number"
        );
    }
}
