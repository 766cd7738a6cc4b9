//! Input quoted in error messages: short, and with control characters escaped,
//! so junk can neither flood nor garble the terminal.

/// At most this many characters of an input are quoted.
pub const MAX_CHARS: usize = 40;
/// At most this many characters of a parser's message are shown.
pub const MAX_MESSAGE_CHARS: usize = 200;

/// `"abc"`: at most [`MAX_CHARS`] characters of `s`, quoted, with quotes,
/// backslashes and control characters escaped (`\u{1b}`, `\r`); `…` marks a cut.
pub fn quoted(s: &str) -> String {
    let mut cut = s.char_indices().nth(MAX_CHARS).map_or(s.len(), |(i, _)| i);
    while !s.is_char_boundary(cut) {
        cut -= 1;
    }
    let more = if cut < s.len() { "…" } else { "" };
    format!("{:?}{more}", &s[..cut])
}

/// A whole message that may quote input (a parser's error, a field's path): its
/// control characters escaped, at most [`MAX_MESSAGE_CHARS`] characters of it.
pub fn message(s: &str) -> String {
    cut(s, MAX_MESSAGE_CHARS)
}

/// At most `max` characters of `s`, control characters escaped, `…` where cut.
pub fn cut(s: &str, max: usize) -> String {
    let mut out = String::with_capacity(s.len().min(4 * max));
    for (i, c) in s.chars().enumerate() {
        if i == max {
            out.push('…');
            break;
        }
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

/// At most `max` characters of `line` around character `at` (a parser's error
/// position), control characters escaped, `…` where cut.
pub fn around(line: &str, at: usize, max: usize) -> String {
    let count = line.chars().count();
    let start = at.saturating_sub(max / 2).min(count.saturating_sub(max));
    let body: String = line.chars().skip(start).collect();
    let before = if start > 0 { "…" } else { "" };
    format!("{before}{}", cut(&body, max))
}

/// A TOML error with the position and a short excerpt of the line, never the whole line.
pub(crate) fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let message = message(e.message().trim());
    let Some(span) = e.span() else {
        return format!("TOML parse error: {message}");
    };
    let mut at = span.start.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let line_start = text[..at].rfind(['\n', '\r']).map_or(0, |i| i + 1);
    let line_end = text[at..].find(['\n', '\r']).map_or(text.len(), |i| at + i);
    let line = text[..at].matches('\n').count() + 1;
    let column = text[line_start..at].chars().count();
    let near = around(&text[line_start..line_end], column, MAX_CHARS);
    format!(
        "TOML parse error at line {line}, column {}: {message}; near \"{near}\"",
        column + 1
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_is_cut_and_its_control_characters_escaped() {
        assert_eq!(quoted("abc"), "\"abc\"");
        assert_eq!(quoted("\u{1b}[31mred\r"), "\"\\u{1b}[31mred\\r\"");
        let long = "é".repeat(100);
        assert_eq!(quoted(&long), format!("\"{}\"…", "é".repeat(40)));
        assert_eq!(message("a\u{7}b\nc"), "a\\u{7}b\\nc");
        assert_eq!(message("plain é"), "plain é");
        let long = message(&"x".repeat(1000));
        assert_eq!(long.chars().count(), MAX_MESSAGE_CHARS + 1);
        assert!(long.ends_with("x…"));
    }

    #[test]
    fn around_shows_the_neighbourhood_of_a_position() {
        assert_eq!(around("abc", 1, 80), "abc");
        let line = "a".repeat(500) + "HERE" + &"b".repeat(500);
        let w = around(&line, 500, 40);
        assert!(
            w.starts_with('…') && w.ends_with('…') && w.contains("HERE"),
            "{w}"
        );
        assert!(w.chars().count() <= 42);
        assert_eq!(around("x\ry", 0, 10), "x\\ry");
    }
}
