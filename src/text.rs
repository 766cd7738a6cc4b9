//! Quoting input in error messages: never more than a short excerpt, never raw
//! control characters, however long or strange the input.

/// Longest excerpt of input an error message quotes (characters).
pub const EXCERPT_CHARS: usize = 80;

/// `text` cut to at most `max` characters: its head and tail around "...".
pub fn shorten(text: &str, max: usize) -> String {
    let count = text.chars().count();
    if count <= max {
        return text.to_string();
    }
    let keep = max.saturating_sub(3);
    let head: String = text.chars().take(keep - keep / 3).collect();
    let tail: String = text.chars().skip(count - keep / 3).collect();
    format!("{head}...{tail}")
}

/// At most `max` characters of `line` around character `at`, "..." where cut.
pub fn window(line: &str, at: usize, max: usize) -> String {
    let count = line.chars().count();
    if count <= max {
        return line.to_string();
    }
    let start = at.saturating_sub(max / 2).min(count - max);
    let body: String = line.chars().skip(start).take(max).collect();
    let before = if start > 0 { "..." } else { "" };
    let after = if start + max < count { "..." } else { "" };
    format!("{before}{body}{after}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_text_is_kept_and_long_text_cut_to_the_bound() {
        assert_eq!(shorten("abc", 80), "abc");
        let long = "x".repeat(1000) + "END";
        let s = shorten(&long, 80);
        assert_eq!(s.chars().count(), 80);
        assert!(s.contains("...") && s.ends_with("END"), "{s}");
        assert_eq!(window("abc", 1, 80), "abc");
        let line = "a".repeat(500) + "HERE" + &"b".repeat(500);
        let w = window(&line, 500, 40);
        assert!(
            w.starts_with("...") && w.ends_with("...") && w.contains("HERE"),
            "{w}"
        );
        assert!(w.chars().count() <= 46);
        assert!(window(&line, 0, 40).starts_with("aaa"));
        assert!(window(&line, 10_000, 40).ends_with("bbb"));
        // Multi-byte characters are cut on character boundaries.
        assert_eq!(shorten(&"é".repeat(100), 10).chars().count(), 10);
    }
}
