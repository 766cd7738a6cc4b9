//! The page's ES modules (web/**/*.js, without node_modules and vendored
//! three.js) import one another only one way: no chain of imports comes back
//! to the module it started from. A lower module tells the ones above it what
//! happened through state.js's events instead of importing them (issue 34).
//!
//! The imports are read from the source: `import ... from './x.js'`,
//! `import './x.js'`, `export ... from './x.js'` and `import('./x.js')`, outside
//! comments and strings; bare names (`three`) are the import map's, not the page's.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

/// Each module (its path under web/, with `/`) and the modules it imports, in order.
type Graph = BTreeMap<String, Vec<String>>;

#[path = "common/cycles.rs"]
mod cycles;
use cycles::find_cycle;

/// Folders under web/ that are not the page's own modules.
const NOT_THE_PAGES: [&str; 2] = ["node_modules", "vendor"];

#[test]
fn no_page_module_imports_round() {
    let web = Path::new(env!("CARGO_MANIFEST_DIR")).join("web");
    let graph = page_graph(&web);
    assert!(
        graph.contains_key("main.js"),
        "web/main.js was not found among the page's modules: {:?}",
        graph.keys().collect::<Vec<_>>()
    );
    for (module, imports) in &graph {
        for imported in imports {
            assert!(
                graph.contains_key(imported),
                "web/{module} imports {imported}, which is not a module of web/"
            );
        }
    }
    if let Some(cycle) = find_cycle(&graph) {
        let ring: Vec<String> = cycle.iter().map(|m| format!("web/{m}")).collect();
        panic!(
            "the page's modules import each other round: {}; the lower one should tell the \
             ones above it through state.js's events (on/emit) instead of importing them",
            ring.join(" -> ")
        );
    }
}

#[test]
fn the_cycle_finder_names_the_ring_of_a_made_up_graph() {
    let graph = graph_of(&[
        ("main.js", &["a.js", "d.js"]),
        ("a.js", &["b.js"]),
        ("b.js", &["c.js", "d.js"]),
        ("c.js", &["a.js"]),
        ("d.js", &[]),
    ]);
    assert_eq!(
        find_cycle(&graph),
        Some(strings(&["a.js", "b.js", "c.js", "a.js"]))
    );

    let itself = graph_of(&[("a.js", &["a.js"])]);
    assert_eq!(find_cycle(&itself), Some(strings(&["a.js", "a.js"])));

    // a diamond imports d.js twice, by two ways, and runs round nowhere
    let diamond = graph_of(&[
        ("a.js", &["b.js", "c.js"]),
        ("b.js", &["d.js"]),
        ("c.js", &["d.js"]),
        ("d.js", &[]),
    ]);
    assert_eq!(find_cycle(&diamond), None);
}

#[test]
fn every_form_of_import_is_read_and_nothing_else() {
    let source = r#"
// @ts-check
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { a, b as c } from './named.js';
import fallback, { d } from "./default.js";
import {
  e,
  f,
} from './multi-line.js';
import './side-effect.js';
import{g}from'./tight.js';
export { h } from './re-export.js';
export * from '../up.js';
const lazy = () => import('./dynamic.js?token=1');
const here = import.meta.url;
// import './line-comment.js';
/* import('./block-comment.js') */
/** @import { T } from './types.js' */
/**
 * import { x } from './doc-comment.js';
 */
const text = 'import("./in-a-string.js")';
const html = `<b>${escape(`import './in-a-template.js'`)}</b>`;
const quotes = /[&<>"']/g; import { q } from './after-a-regex.js';
const from = 1; export { from };
"#;
    assert_eq!(
        imports_of(source),
        strings(&[
            "three",
            "three/addons/controls/OrbitControls.js",
            "./named.js",
            "./default.js",
            "./multi-line.js",
            "./side-effect.js",
            "./tight.js",
            "./re-export.js",
            "../up.js",
            "./dynamic.js?token=1",
            "./after-a-regex.js",
        ])
    );
}

#[test]
fn imports_resolve_from_the_importing_modules_folder() {
    assert_eq!(
        resolve("main.js", "./nodes.js"),
        Some("nodes.js".to_string())
    );
    assert_eq!(
        resolve("panels/legend.js", "../dom.js?token=t#x"),
        Some("dom.js".to_string())
    );
    assert_eq!(
        resolve("panels/legend.js", "./swatch.js"),
        Some("panels/swatch.js".to_string())
    );
    assert_eq!(
        resolve("main.js", "/state.js"),
        Some("state.js".to_string())
    );
    assert_eq!(resolve("main.js", "three"), None);
    assert_eq!(
        resolve("main.js", "/vendor/three/build/three.module.js"),
        None
    );
}

// ---------------------------------------------------------------- the graph

/// Every page module under `web` and the page modules it imports.
fn page_graph(web: &Path) -> Graph {
    let mut files = Vec::new();
    collect_modules(web, &mut files);
    let mut graph = Graph::new();
    for file in files {
        let module = relative_name(web, &file);
        let source = std::fs::read_to_string(&file)
            .unwrap_or_else(|e| panic!("{}: cannot be read: {e}", file.display()));
        let imports = imports_of(&source)
            .iter()
            .filter_map(|specifier| resolve(&module, specifier))
            .collect();
        graph.insert(module, imports);
    }
    graph
}

fn collect_modules(dir: &Path, files: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: cannot be listed: {e}", dir.display()));
    for entry in entries {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            if !NOT_THE_PAGES.contains(&name.as_str()) {
                collect_modules(&path, files);
            }
        } else if name.ends_with(".js") {
            files.push(path);
        }
    }
}

fn relative_name(web: &Path, file: &Path) -> String {
    let parts: Vec<String> = file
        .strip_prefix(web)
        .unwrap()
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.join("/")
}

/// The module (under web/) that `specifier` in `module` names, or None for a
/// bare name (the import map's) or a file outside the page's own modules.
fn resolve(module: &str, specifier: &str) -> Option<String> {
    let path = specifier.split(['?', '#']).next().unwrap();
    let joined = if let Some(rooted) = path.strip_prefix('/') {
        rooted.to_string()
    } else if path.starts_with("./") || path.starts_with("../") {
        match module.rsplit_once('/') {
            Some((folder, _)) => format!("{folder}/{path}"),
            None => path.to_string(),
        }
    } else {
        return None;
    };
    let mut resolved: Vec<&str> = Vec::new();
    for part in joined.split('/') {
        match Path::new(part).components().next() {
            Some(Component::ParentDir) => {
                resolved.pop();
            }
            Some(Component::CurDir) | None => {}
            _ => resolved.push(part),
        }
    }
    if resolved.iter().any(|p| NOT_THE_PAGES.contains(p)) {
        return None;
    }
    Some(resolved.join("/"))
}

// ---------------------------------------------------------------- reading a module

/// What a module's source is made of, as far as finding its imports needs.
#[derive(Debug, PartialEq)]
enum Token {
    Word(String),
    Text(String), // a string literal's value
    Value,        // a template literal or a regular expression
    Mark(char),   // any other character outside comments, strings, templates and regexes
}

/// The specifiers a module imports, in the order they are written.
fn imports_of(source: &str) -> Vec<String> {
    let tokens = tokens_of(source);
    let word = |i: usize, w: &str| matches!(tokens.get(i), Some(Token::Word(x)) if x == w);
    let mark = |i: usize, c: char| matches!(tokens.get(i), Some(Token::Mark(x)) if *x == c);
    let text = |i: usize| match tokens.get(i) {
        Some(Token::Text(t)) => Some(t.clone()),
        _ => None,
    };
    // the specifier after the `from` that ends the declaration starting at `i`
    let from_after = |i: usize| {
        let mut j = i;
        while j < tokens.len()
            && !mark(j, ';')
            && !(j > i && (word(j, "import") || word(j, "export")))
        {
            if word(j, "from") {
                if let Some(t) = text(j + 1) {
                    return Some(t);
                }
            }
            j += 1;
        }
        None
    };
    let mut imports = Vec::new();
    for i in 0..tokens.len() {
        if i > 0 && mark(i - 1, '.') {
            continue; // a property of that name
        }
        let specifier = if word(i, "import") {
            if mark(i + 1, '(') {
                text(i + 2)
            } else if mark(i + 1, '.') {
                None // import.meta
            } else if let Some(t) = text(i + 1) {
                Some(t)
            } else {
                from_after(i + 1)
            }
        } else if word(i, "export") && (mark(i + 1, '{') || mark(i + 1, '*')) {
            from_after(i + 1)
        } else {
            None
        };
        imports.extend(specifier);
    }
    imports
}

/// Words, string values and other characters, without comments, template
/// literals' text or regular expressions (a `/` after an operator starts one).
fn tokens_of(source: &str) -> Vec<Token> {
    let chars: Vec<char> = source.chars().collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    read_code(&chars, &mut i, &mut tokens, false);
    tokens
}

/// Reads code from `i` to the end, or to the `}` that closes a template's `${`.
fn read_code(chars: &[char], i: &mut usize, tokens: &mut Vec<Token>, in_template: bool) {
    let mut depth = 0; // braces opened inside this code
    while *i < chars.len() {
        let c = chars[*i];
        let next = chars.get(*i + 1).copied();
        match c {
            '/' if next == Some('/') => {
                while *i < chars.len() && chars[*i] != '\n' {
                    *i += 1;
                }
            }
            '/' if next == Some('*') => {
                *i += 2;
                while *i < chars.len() && !(chars[*i] == '*' && chars.get(*i + 1) == Some(&'/')) {
                    *i += 1;
                }
                *i += 2;
            }
            '/' if regex_may_start(tokens) => {
                *i += 1;
                let mut in_class = false;
                while *i < chars.len() && chars[*i] != '\n' {
                    match chars[*i] {
                        '\\' => *i += 1,
                        '[' => in_class = true,
                        ']' => in_class = false,
                        '/' if !in_class => break,
                        _ => {}
                    }
                    *i += 1;
                }
                *i += 1;
                tokens.push(Token::Value);
            }
            '\'' | '"' => {
                *i += 1;
                let mut value = String::new();
                while *i < chars.len() && chars[*i] != c && chars[*i] != '\n' {
                    if chars[*i] == '\\' {
                        *i += 1;
                    }
                    if let Some(&ch) = chars.get(*i) {
                        value.push(ch);
                    }
                    *i += 1;
                }
                *i += 1;
                tokens.push(Token::Text(value));
            }
            '`' => {
                *i += 1;
                read_template(chars, i, tokens);
                tokens.push(Token::Value);
            }
            '{' => {
                depth += 1;
                tokens.push(Token::Mark(c));
                *i += 1;
            }
            '}' if in_template && depth == 0 => {
                *i += 1;
                return;
            }
            '}' => {
                depth -= 1;
                tokens.push(Token::Mark(c));
                *i += 1;
            }
            _ if c.is_alphanumeric() || c == '_' || c == '$' => {
                let start = *i;
                while *i < chars.len()
                    && (chars[*i].is_alphanumeric() || chars[*i] == '_' || chars[*i] == '$')
                {
                    *i += 1;
                }
                tokens.push(Token::Word(chars[start..*i].iter().collect()));
            }
            _ if c.is_whitespace() => *i += 1,
            _ => {
                tokens.push(Token::Mark(c));
                *i += 1;
            }
        }
    }
}

/// Skips a template literal's text from after its opening backtick; the code in its `${}` is read.
fn read_template(chars: &[char], i: &mut usize, tokens: &mut Vec<Token>) {
    while *i < chars.len() {
        match chars[*i] {
            '\\' => *i += 2,
            '`' => {
                *i += 1;
                return;
            }
            '$' if chars.get(*i + 1) == Some(&'{') => {
                *i += 2;
                read_code(chars, i, tokens, true);
            }
            _ => *i += 1,
        }
    }
}

/// Whether a `/` here starts a regular expression rather than dividing: not after a value.
fn regex_may_start(tokens: &[Token]) -> bool {
    const BEFORE_AN_EXPRESSION: [&str; 10] = [
        "return", "typeof", "case", "do", "else", "in", "of", "new", "throw", "void",
    ];
    match tokens.last() {
        None => true,
        Some(Token::Word(w)) => BEFORE_AN_EXPRESSION.contains(&w.as_str()),
        Some(Token::Text(_) | Token::Value) => false,
        Some(Token::Mark(c)) => !matches!(c, ')' | ']' | '}'),
    }
}

// ---------------------------------------------------------------- made-up graphs

fn graph_of(edges: &[(&str, &[&str])]) -> Graph {
    edges
        .iter()
        .map(|(module, imports)| (module.to_string(), strings(imports)))
        .collect()
}

fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| s.to_string()).collect()
}
