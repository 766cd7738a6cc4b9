//! Input quoted in error messages: short, and with control characters escaped,
//! so junk can neither flood nor garble the terminal.

/// At most this many characters of an input are quoted.
pub const MAX_CHARS: usize = 40;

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

/// `s` with its control characters escaped: for a whole message that quotes input
/// (a parser's error), whose length the parser already bounds.
pub fn escape_controls(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_debug().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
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
        assert_eq!(escape_controls("a\u{7}b\nc"), "a\\u{7}b\\nc");
        assert_eq!(escape_controls("plain é"), "plain é");
    }
}
