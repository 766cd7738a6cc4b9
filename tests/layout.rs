//! The source tree's layout (issue 34): no loose files at `src/`'s root, no
//! import circle between files or between the top-level parts, and every part
//! imports only what the opening lines of its `mod.rs` say it may.
//!
//! An import is a `crate::`, `super::` or (from the binary) `ibc_dmp::` path,
//! in a `use` or inline in code; comments and string literals are not read. A
//! module's paths into its own children are not counted: the parent declares
//! them. The crate roots (`lib.rs`, `main.rs`) only declare and re-export.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Graph = BTreeMap<String, BTreeSet<String>>;

#[path = "common/cycles.rs"]
mod cycles;
use cycles::find_cycle;

/// A source file: where it is (relative to `src/`), which crate it belongs to
/// and its module path in that crate.
struct Source {
    rel: String,
    bin: bool,
    module: Vec<String>,
    text: String,
}

fn sources(root: &Path) -> Vec<Source> {
    let mut files = Vec::new();
    walk(root, &mut files);
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let rel = path
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            let text = std::fs::read_to_string(&path).unwrap();
            let bin = rel == "main.rs" || rel.starts_with("cli/");
            Source {
                module: module_path(&rel),
                rel,
                bin,
                text,
            }
        })
        .collect()
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            walk(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `rl/agent/mod.rs` -> [rl, agent]; `rl/task.rs` -> [rl, task]; `lib.rs` -> [].
fn module_path(rel: &str) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .trim_end_matches(".rs")
        .split('/')
        .map(String::from)
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// The text with comments, string and character literals blanked out (the
/// same length, newlines kept), so that only code is read.
fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let blank = |out: &mut String, ch: char| out.push(if ch == '\n' { '\n' } else { ' ' });
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                blank(&mut out, c[i]);
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, c[i]);
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (next == Some('"') || next == Some('#'))
            && (i == 0
                || !is_ident(c[i - 1])
                || (c[i - 1] == 'b' && (i < 2 || !is_ident(c[i - 2]))))
        {
            // A raw string r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &ch in &c[i..j.min(c.len())] {
                blank(&mut out, ch);
            }
            i = j;
        } else if c[i] == '"' {
            blank(&mut out, c[i]);
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    blank(&mut out, c[i]);
                    i += 1;
                }
                if i < c.len() {
                    blank(&mut out, c[i]);
                    i += 1;
                }
            }
            if i < c.len() {
                blank(&mut out, c[i]);
                i += 1;
            }
        } else if c[i] == '\'' {
            // A character literal ('x', '\n', '\u{..}'); a lifetime ('a) is code.
            let end = if next == Some('\\') {
                (i + 3..c.len()).find(|&j| c[j] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(end) => {
                    for &ch in &c[i..=end] {
                        blank(&mut out, ch);
                    }
                    i = end + 1;
                }
                None => {
                    out.push(c[i]);
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// How deep in inline modules (`mod tests { .. }`) each byte of `code` is.
fn inline_depths(code: &str) -> Vec<usize> {
    let bytes = code.as_bytes();
    let mut depths = vec![0; bytes.len()];
    // Each open brace: whether it opened an inline module.
    let mut open: Vec<bool> = Vec::new();
    let mut pending_mod = false;
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        if b == b'm'
            && code[i..].starts_with("mod")
            && (i == 0 || !is_ident(bytes[i - 1] as char))
            && bytes.get(i + 3).is_some_and(|&n| n.is_ascii_whitespace())
        {
            pending_mod = true;
        } else if b == b';' {
            pending_mod = false;
        } else if b == b'{' {
            open.push(pending_mod);
            pending_mod = false;
        } else if b == b'}' {
            open.pop();
        }
        depths[i] = open.iter().filter(|&&m| m).count();
        i += 1;
    }
    depths
}

/// The paths a use tree names, from just after its `prefix::`: `a::b`,
/// `{a::b, c::{d, e}}`, `*`. Each comes back as its segments.
fn use_tree(code: &str, prefix: Vec<String>) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    parse_tree(code.as_bytes(), &mut 0, prefix, &mut out);
    out
}

fn parse_tree(s: &[u8], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let skip_space = |i: &mut usize| {
        while *i < s.len() && (s[*i] as char).is_whitespace() {
            *i += 1;
        }
    };
    let mut segments = prefix;
    loop {
        skip_space(i);
        if *i < s.len() && s[*i] == b'{' {
            *i += 1;
            loop {
                parse_tree(s, i, segments.clone(), out);
                skip_space(i);
                match s.get(*i) {
                    Some(b',') => {
                        *i += 1;
                        skip_space(i);
                        if s.get(*i) == Some(&b'}') {
                            *i += 1;
                            return;
                        }
                    }
                    Some(b'}') => {
                        *i += 1;
                        return;
                    }
                    _ => return,
                }
            }
        }
        let start = *i;
        while *i < s.len() && (is_ident(s[*i] as char) || s[*i] == b'*') {
            *i += 1;
        }
        if *i == start {
            break;
        }
        segments.push(String::from_utf8_lossy(&s[start..*i]).into_owned());
        if s[*i..].starts_with(b"::") {
            *i += 2;
            continue;
        }
        break;
    }
    out.push(segments);
}

/// Every path `code` names that starts at a crate root or climbs with
/// `super::`, made absolute: (in the library, not the binary; segments).
fn paths(code: &str, module: &[String], bin: bool) -> Vec<(bool, Vec<String>)> {
    let depths = inline_depths(code);
    let bytes = code.as_bytes();
    let mut out = Vec::new();
    for (at, _) in code.match_indices("::") {
        // The word just before this `::`, if it starts the path.
        let mut start = at;
        while start > 0 && is_ident(bytes[start - 1] as char) {
            start -= 1;
        }
        let word = &code[start..at];
        if start >= 2 && &code[start - 2..start] == "::" {
            continue;
        }
        let in_bin = match word {
            "crate" => bin,
            "ibc_dmp" if bin => false,
            "super" => {
                // Count the whole `super::super::..` chain once, from its start.
                let mut ups = 1;
                let mut rest = at + 2;
                while code[rest..].starts_with("super::") {
                    ups += 1;
                    rest += 7;
                }
                let ups = ups - depths[start].min(ups);
                if ups == 0 {
                    continue;
                }
                let keep = module.len().saturating_sub(ups);
                let base = module[..keep].to_vec();
                for tail in use_tree(&code[rest..], Vec::new()) {
                    let mut full = base.clone();
                    full.extend(tail);
                    out.push((bin, full));
                }
                continue;
            }
            _ => continue,
        };
        for tail in use_tree(&code[at + 2..], Vec::new()) {
            out.push((in_bin, tail));
        }
    }
    for (_, segments) in &mut out {
        segments.retain(|s| s != "self" && s != "*");
    }
    out
}

/// The file a module path lives in: its longest prefix that is a file's module.
fn resolve<'a>(
    modules: &'a BTreeMap<(bool, Vec<String>), String>,
    bin: bool,
    segments: &[String],
) -> Option<&'a String> {
    (0..=segments.len())
        .rev()
        .find_map(|n| modules.get(&(bin, segments[..n].to_vec())))
}

/// The file graph: each file (relative to `src/`) and the files it imports.
fn file_graph(sources: &[Source]) -> Graph {
    let modules: BTreeMap<(bool, Vec<String>), String> = sources
        .iter()
        .map(|s| ((s.bin, s.module.clone()), s.rel.clone()))
        .collect();
    let mut graph = Graph::new();
    for s in sources {
        if s.module.is_empty() {
            continue;
        }
        let code = code_only(&s.text);
        let edges = graph.entry(s.rel.clone()).or_default();
        for (bin, segments) in paths(&code, &s.module, s.bin) {
            let Some(target) = resolve(&modules, bin, &segments) else {
                continue;
            };
            let target_module = &sources.iter().find(|t| &t.rel == target).unwrap().module;
            let own_child = bin == s.bin
                && target_module.len() > s.module.len()
                && target_module.starts_with(&s.module);
            if target != &s.rel && !target_module.is_empty() && !own_child {
                edges.insert(target.clone());
            }
        }
    }
    graph
}

/// The top-level part of a file: the first component under `src/`.
fn part(rel: &str) -> String {
    rel.split('/')
        .next()
        .unwrap()
        .trim_end_matches(".rs")
        .to_string()
}

fn part_graph(files: &Graph) -> Graph {
    let mut graph = Graph::new();
    for (from, targets) in files {
        let edges = graph.entry(part(from)).or_default();
        for to in targets {
            if part(to) != part(from) {
                edges.insert(part(to));
            }
        }
    }
    graph
}

/// The parts a folder's `mod.rs` says it may import: the backticked names in
/// its opening lines' "May import" sentence, up to the first `;` or `.`.
fn declared_imports(text: &str) -> Option<BTreeSet<String>> {
    let opening: String = text
        .lines()
        .take_while(|l| l.starts_with("//!") && l.trim() != "//!")
        .map(|l| l.trim_start_matches("//!").trim())
        .collect::<Vec<_>>()
        .join(" ");
    let at = opening.find("May import")?;
    let sentence = &opening[at..];
    let sentence = &sentence[..sentence.find([';', '.']).unwrap_or(sentence.len())];
    Some(
        sentence
            .split('`')
            .skip(1)
            .step_by(2)
            .map(String::from)
            .collect(),
    )
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn src_root_holds_only_the_crate_roots() {
    let loose: Vec<String> = std::fs::read_dir(src())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "rs"))
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .filter(|name| name != "lib.rs" && name != "main.rs")
        .collect();
    assert!(
        loose.is_empty(),
        "src/ holds {loose:?}: expected only lib.rs and main.rs; put each module in the folder of its part (rl/, store/, util/, ...)"
    );
}

#[test]
fn no_file_imports_a_circle() {
    let graph = file_graph(&sources(&src()));
    assert!(graph.len() > 100, "only {} files read", graph.len());
    if let Some(cycle) = find_cycle(&graph) {
        panic!(
            "files import each other in a circle: {}; move what they share into a module both can import",
            cycle.join(" -> ")
        );
    }
}

#[test]
fn no_top_level_part_imports_a_circle_or_what_it_may_not() {
    let sources = sources(&src());
    let files = file_graph(&sources);
    let parts = part_graph(&files);
    if let Some(cycle) = find_cycle(&parts) {
        panic!(
            "the parts of src/ import each other in a circle: {}",
            cycle.join(" -> ")
        );
    }
    let mut wrong = Vec::new();
    for s in sources
        .iter()
        .filter(|s| s.module.len() == 1 && s.rel.ends_with("/mod.rs"))
    {
        let name = &s.module[0];
        let Some(allowed) = declared_imports(&s.text) else {
            wrong.push(format!("src/{}: its opening lines do not say what it may import (\"May import `a`, `b`; ...\")", s.rel));
            continue;
        };
        for (from, targets) in &files {
            if &part(from) != name {
                continue;
            }
            for to in targets {
                let to_part = part(to);
                if to_part != *name && !allowed.contains(&to_part) {
                    wrong.push(format!(
                        "src/{from} imports src/{to}, but src/{} may import only {allowed:?}",
                        s.rel
                    ));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn every_module_opens_by_saying_what_it_is() {
    let missing: Vec<String> = sources(&src())
        .into_iter()
        .filter(|s| !s.text.starts_with("//!"))
        .map(|s| format!("src/{}", s.rel))
        .collect();
    assert!(
        missing.is_empty(),
        "these do not open with a `//!` line: {missing:?}"
    );
}

// The checker's own parts, on made-up inputs.

fn graph(edges: &[(&str, &str)]) -> Graph {
    let mut g = Graph::new();
    for &(a, b) in edges {
        g.entry(a.to_string()).or_default().insert(b.to_string());
        g.entry(b.to_string()).or_default();
    }
    g
}

#[test]
fn the_cycle_finder_names_a_circle_and_passes_a_layered_graph() {
    let layered = graph(&[
        ("app", "rl"),
        ("app", "util"),
        ("rl", "util"),
        ("store", "rl"),
    ]);
    assert_eq!(find_cycle(&layered), None);
    let circle = graph(&[
        ("app", "rl"),
        ("rl", "store"),
        ("store", "util"),
        ("store", "rl"),
    ]);
    assert_eq!(
        find_cycle(&circle),
        Some(vec![
            "rl".to_string(),
            "store".to_string(),
            "rl".to_string()
        ])
    );
    let long = graph(&[("a", "b"), ("b", "c"), ("c", "d"), ("d", "b"), ("a", "d")]);
    let cycle = find_cycle(&long).unwrap();
    assert_eq!(cycle.first(), cycle.last());
    assert_eq!(cycle.len(), 4, "{cycle:?}");
}

#[test]
fn paths_are_read_from_use_trees_super_and_inline_code_but_not_comments() {
    let text = r#"//! `crate::not::this` in a doc line.
use crate::rl::{config::Preset, task::{self, Env}};
use super::plan::Trajectory;
use super::super::util::json;
fn f() -> crate::geom::Pose {
    let s = "crate::nor::this";
    let c = '{';
    crate::util::stats::percentile(&[1.0], 0.5);
}
mod tests {
    use super::*;
    use super::super::sibling::Thing;
}
"#;
    let module: Vec<String> = ["stack", "refine"].map(String::from).to_vec();
    let code = code_only(text);
    let found: Vec<String> = paths(&code, &module, false)
        .into_iter()
        .map(|(_, p)| p.join("::"))
        .collect();
    assert_eq!(
        found,
        [
            "rl::config::Preset",
            "rl::task",
            "rl::task::Env",
            "stack::plan::Trajectory",
            "util::json",
            "geom::Pose",
            "util::stats::percentile",
            "stack::sibling::Thing",
        ]
    );
}

#[test]
fn a_reintroduced_circle_between_files_is_caught() {
    let source = |rel: &str, text: &str| Source {
        rel: rel.to_string(),
        bin: false,
        module: module_path(rel),
        text: text.to_string(),
    };
    let sources = [
        source("lib.rs", "pub mod rl;\npub mod tui;\n"),
        source("rl/mod.rs", "//! x\npub mod config;\npub mod task;\n"),
        source("rl/config.rs", "use crate::rl::task::OBS_DIM;\n"),
        source("rl/task.rs", "use super::config::Preset;\n"),
        source(
            "tui/mod.rs",
            "use crate::rl::config;\nmod chart;\nuse chart::Chart;\n",
        ),
        source("tui/chart.rs", "use super::Ui;\n"),
    ];
    let files = file_graph(&sources);
    assert_eq!(
        find_cycle(&files),
        Some(
            ["rl/config.rs", "rl/task.rs", "rl/config.rs"]
                .map(String::from)
                .to_vec()
        )
    );
    // The parent naming its own child is not an edge; the child's `super::` is.
    assert_eq!(files["tui/mod.rs"], ["rl/config.rs".to_string()].into());
    assert_eq!(files["tui/chart.rs"], ["tui/mod.rs".to_string()].into());
    assert_eq!(part_graph(&files)["tui"], ["rl".to_string()].into());
}

#[test]
fn a_mod_rs_says_what_it_may_import() {
    let text =
        "//! The learning core.\n//! May import `util` and `geom`; never `store`.\n\npub mod x;\n";
    assert_eq!(
        declared_imports(text),
        Some(["util", "geom"].map(String::from).into())
    );
    assert_eq!(declared_imports("//! Nothing said.\n"), None);
}
