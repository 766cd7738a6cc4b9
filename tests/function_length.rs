//! No function in src/ is longer than [`LIMIT`] lines (issue 34): a longer one
//! is usually several ideas that want names. Counted from the line holding
//! `fn` to the line holding its closing brace, test functions in src/ included.

use std::path::{Path, PathBuf};

const LIMIT: usize = 120;

/// One `fn` item with a body: where it starts and how many lines it spans.
#[derive(Debug, Clone, PartialEq)]
struct FnSpan {
    name: String,
    line: usize,
    lines: usize,
}

/// `src` with every comment, string, raw string and char literal blanked to
/// spaces (newlines kept), so braces and `fn` left in it are code.
fn code_only(src: &str) -> String {
    let chars: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    // Pushes chars[from..to] as blanks, keeping line breaks.
    let blank = |out: &mut String, from: usize, to: usize| {
        for &c in &chars[from..to.min(chars.len())] {
            out.push(if c == '\n' { '\n' } else { ' ' });
        }
    };
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        let end = if c == '/' && next == Some('/') {
            line_comment_end(&chars, i)
        } else if c == '/' && next == Some('*') {
            block_comment_end(&chars, i)
        } else if c == '"' {
            string_end(&chars, i)
        } else if let Some(end) = raw_string_end(&chars, i) {
            end
        } else if c == '\'' {
            char_literal_end(&chars, i).unwrap_or(i)
        } else {
            i
        };
        if end > i {
            blank(&mut out, i, end);
            i = end;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// End (exclusive) of a `//` comment starting at `i`: its line break stays code.
fn line_comment_end(chars: &[char], i: usize) -> usize {
    (i..chars.len())
        .find(|&j| chars[j] == '\n')
        .unwrap_or(chars.len())
}

/// End of a `/* */` comment starting at `i`; Rust's block comments nest.
fn block_comment_end(chars: &[char], i: usize) -> usize {
    let mut depth = 0;
    let mut j = i;
    while j < chars.len() {
        match (chars[j], chars.get(j + 1)) {
            ('/', Some('*')) => {
                depth += 1;
                j += 2;
            }
            ('*', Some('/')) => {
                depth -= 1;
                j += 2;
                if depth == 0 {
                    return j;
                }
            }
            _ => j += 1,
        }
    }
    chars.len()
}

/// End of a `"..."` string whose opening quote is at `i`, escapes skipped.
fn string_end(chars: &[char], i: usize) -> usize {
    let mut j = i + 1;
    while j < chars.len() {
        match chars[j] {
            '\\' => j += 2,
            '"' => return j + 1,
            _ => j += 1,
        }
    }
    chars.len()
}

/// End of a raw string (`r"..."`, `r#"..."#`, `br##"..."##`) starting at `i`,
/// or `None` when `i` does not start one (a raw identifier `r#type` is code).
fn raw_string_end(chars: &[char], i: usize) -> Option<usize> {
    if i > 0 && is_ident(chars[i - 1]) {
        return None;
    }
    let mut j = i;
    if chars.get(j) == Some(&'b') || chars.get(j) == Some(&'c') {
        j += 1;
    }
    if chars.get(j) != Some(&'r') {
        return None;
    }
    j += 1;
    let hashes = chars[j..].iter().take_while(|&&c| c == '#').count();
    j += hashes;
    if chars.get(j) != Some(&'"') {
        return None;
    }
    j += 1;
    while j < chars.len() {
        let closing_hashes = chars[j + 1..]
            .iter()
            .take(hashes)
            .take_while(|&&c| c == '#');
        if chars[j] == '"' && closing_hashes.count() == hashes {
            return Some(j + 1 + hashes);
        }
        j += 1;
    }
    Some(chars.len())
}

/// End of a char literal (`'x'`, `'\''`, `'\u{7f}'`) at `i`, or `None` for a
/// lifetime or label (`'a`, `'static`, `'outer:`).
fn char_literal_end(chars: &[char], i: usize) -> Option<usize> {
    match chars.get(i + 1) {
        Some('\\') => {
            let close = (i + 3..chars.len()).find(|&j| chars[j] == '\'')?;
            Some(close + 1)
        }
        Some(_) if chars.get(i + 2) == Some(&'\'') => Some(i + 3),
        _ => None,
    }
}

/// Every `fn` item with a body in `src` (free, method, nested, in tests), with
/// its span; declarations without a body (`fn f();`) and `fn(..)` pointer types
/// are not items and are skipped.
fn functions(src: &str) -> Vec<FnSpan> {
    let code: Vec<char> = code_only(src).chars().collect();
    let line_of = {
        let mut lines = Vec::with_capacity(code.len());
        let mut line = 1;
        for &c in &code {
            lines.push(line);
            if c == '\n' {
                line += 1;
            }
        }
        lines
    };
    let mut spans = Vec::new();
    for i in 0..code.len() {
        let keyword = code[i..].starts_with(&['f', 'n'])
            && (i == 0 || !is_ident(code[i - 1]))
            && code.get(i + 2).is_some_and(|c| c.is_whitespace());
        if !keyword {
            continue;
        }
        let name_start = (i + 2..code.len()).find(|&j| !code[j].is_whitespace());
        let Some(name_start) = name_start.filter(|&j| is_ident(code[j])) else {
            continue;
        };
        let name: String = code[name_start..]
            .iter()
            .take_while(|&&c| is_ident(c))
            .collect();
        let Some(open) = body_start(&code, name_start) else {
            continue;
        };
        let Some(close) = matching_brace(&code, open) else {
            continue;
        };
        spans.push(FnSpan {
            name,
            line: line_of[i],
            lines: line_of[close] - line_of[i] + 1,
        });
    }
    spans
}

/// The body's `{` after a signature starting at `from`, or `None` when a `;`
/// ends it first; brackets and parens are skipped (`[u8; 4]` is a type).
fn body_start(code: &[char], from: usize) -> Option<usize> {
    let mut depth = 0i32;
    for (j, &c) in code.iter().enumerate().skip(from) {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            '{' if depth == 0 => return Some(j),
            ';' if depth == 0 => return None,
            _ => {}
        }
    }
    None
}

/// The `}` closing the `{` at `open`.
fn matching_brace(code: &[char], open: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (j, &c) in code.iter().enumerate().skip(open) {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(j);
                }
            }
            _ => {}
        }
    }
    None
}

fn rust_files(dir: &Path, found: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(&path, found);
        } else if path.extension().is_some_and(|ext| ext == "rs") {
            found.push(path);
        }
    }
}

#[test]
fn no_function_in_src_is_over_the_limit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    assert!(
        !files.is_empty(),
        "no .rs files under {}",
        root.join("src").display()
    );
    let mut all = Vec::new();
    for path in &files {
        let src = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
        let shown = path
            .strip_prefix(root)
            .unwrap_or(path)
            .display()
            .to_string();
        all.extend(
            functions(&src)
                .into_iter()
                .map(|span| (shown.clone(), span)),
        );
    }
    all.sort_by_key(|(_, span)| std::cmp::Reverse(span.lines));
    let (file, longest) = all.first().expect("src/ has functions");
    println!(
        "longest function in src/: {file}:{} `{}` {} lines ({} functions scanned)",
        longest.line,
        longest.name,
        longest.lines,
        all.len()
    );
    let over: Vec<String> = all
        .iter()
        .filter(|(_, span)| span.lines > LIMIT)
        .map(|(file, span)| format!("{file}:{} `{}` {} lines", span.line, span.name, span.lines))
        .collect();
    assert!(
        over.is_empty(),
        "{} function(s) in src/ over {LIMIT} lines; split each into named steps:\n{}",
        over.len(),
        over.join("\n")
    );
}

#[cfg(test)]
mod counter {
    use super::*;

    fn spans(src: &str) -> Vec<(String, usize, usize)> {
        functions(src)
            .into_iter()
            .map(|s| (s.name, s.line, s.lines))
            .collect()
    }

    #[test]
    fn plain_and_nested_functions_are_each_measured() {
        let src = "fn outer() {\n    fn inner() {\n        let x = 1;\n    }\n}\n\nimpl A {\n    pub fn m(&self) -> u8 { 1 }\n}\n";
        assert_eq!(
            spans(src),
            vec![
                ("outer".into(), 1, 5),
                ("inner".into(), 2, 3),
                ("m".into(), 8, 1)
            ]
        );
    }

    #[test]
    fn braces_in_strings_and_chars_are_not_counted() {
        let src = "fn f() {\n    let s = \"}}} \\\" }\";\n    let c = '}';\n    let d = '\\'';\n    let e = '{';\n}\nfn g() {}\n";
        assert_eq!(spans(src), vec![("f".into(), 1, 6), ("g".into(), 7, 1)]);
    }

    #[test]
    fn braces_in_comments_are_not_counted() {
        let src = "fn f() {\n    // }\n    /* } /* nested } */ still comment } */\n    /// doc }\n}\nfn g() {\n}\n";
        assert_eq!(spans(src), vec![("f".into(), 1, 5), ("g".into(), 6, 2)]);
    }

    #[test]
    fn raw_strings_hide_quotes_and_braces() {
        let src = "fn f() {\n    let r = r#\"a \" } fn no() {\"#;\n    let b = br##\"}\"#}\"##;\n    let r#type = 1;\n}\n";
        assert_eq!(spans(src), vec![("f".into(), 1, 5)]);
    }

    #[test]
    fn lifetimes_are_not_char_literals() {
        let src = "fn f<'a>(x: &'a str) -> &'a str {\n    'outer: loop { break 'outer; }\n    x\n}\nfn g() {}\n";
        assert_eq!(spans(src), vec![("f".into(), 1, 4), ("g".into(), 5, 1)]);
    }

    #[test]
    fn declarations_and_pointer_types_are_not_items() {
        let src = "trait T {\n    fn decl(&self) -> [u8; 4];\n    fn with_default(&self) {\n    }\n}\nfn h(f: fn(u8) -> u8) -> u8 {\n    f(1)\n}\n";
        assert_eq!(
            spans(src),
            vec![("with_default".into(), 3, 2), ("h".into(), 6, 3)]
        );
    }

    #[test]
    fn a_long_function_is_reported() {
        let body: String = (0..130).map(|i| format!("    let x{i} = {i};\n")).collect();
        let src = format!("fn long() {{\n{body}}}\n");
        assert_eq!(spans(&src), vec![("long".into(), 1, 132)]);
    }
}
