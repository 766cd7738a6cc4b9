//! Text that fits (issue 32: nothing cut without a mark): titles shortened
//! to a width, words wrapped, and the position of a list that scrolls.

use std::cell::Cell;

/// The first of `choices` that fits in `width` columns; else the last, cut with "…".
pub fn fit(choices: &[String], width: usize) -> String {
    match choices.iter().find(|c| c.chars().count() <= width) {
        Some(c) => c.clone(),
        None => cut(choices.last().map_or("", String::as_str), width),
    }
}

/// `text` in at most `width` columns, its end replaced by "…" if it was longer.
pub fn cut(text: &str, width: usize) -> String {
    if text.chars().count() <= width {
        return text.to_string();
    }
    let mut s: String = text.chars().take(width.saturating_sub(1)).collect();
    if width > 0 {
        s.push('…');
    }
    s
}

/// `text` wrapped at spaces into lines of at most `width` columns (a word
/// longer than a line is split); one empty line for empty text.
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let width = width.max(1);
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let mut word: Vec<char> = word.chars().collect();
        loop {
            let used = line.chars().count();
            let gap = usize::from(used > 0);
            if used + gap + word.len() <= width {
                if gap == 1 {
                    line.push(' ');
                }
                line.extend(word.iter());
                break;
            }
            if used > 0 {
                lines.push(std::mem::take(&mut line));
                continue;
            }
            // A word longer than a whole line: its head fills one.
            lines.push(word[..width].iter().collect());
            word.drain(..width);
            if word.is_empty() {
                break;
            }
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

/// The first line shown of a list that scrolls. The view records the last
/// first line it could show when it drew (`fit`), so that keys stop there.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scroll {
    top: usize,
    limit: Cell<usize>,
}

impl Scroll {
    /// Scrolled to the end (the newest messages).
    pub fn at_end() -> Scroll {
        Scroll {
            top: usize::MAX,
            limit: Cell::new(usize::MAX),
        }
    }

    pub fn top(&self) -> usize {
        self.top.min(self.limit.get())
    }

    /// Moves by `lines` (up is negative), within what was last drawn.
    pub fn by(&mut self, lines: isize) {
        self.top = self.top().saturating_add_signed(lines);
        self.top = self.top();
    }

    /// `total` lines in `visible` rows: the first to show, kept for the keys.
    pub fn fit(&self, total: usize, visible: usize) -> usize {
        self.limit.set(total.saturating_sub(visible));
        self.top()
    }
}

/// "rows 3-6 of 6 ↑" for a list of `total` shown from `top` in `visible`
/// rows; empty when all of it is shown.
pub fn position(what: &str, top: usize, visible: usize, total: usize) -> String {
    if total <= visible {
        return String::new();
    }
    let up = if top > 0 { "↑" } else { "" };
    let down = if top + visible < total { "↓" } else { "" };
    let last = (top + visible).min(total);
    format!("{what} {}-{last} of {total} {up}{down}", top + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_every_word_within_the_width() {
        assert_eq!(wrap("a bb ccc", 4), ["a bb", "ccc"]);
        assert_eq!(wrap("abcdefgh", 3), ["abc", "def", "gh"]);
        assert_eq!(wrap("", 5), [""]);
        let text = "stopped in trajectory 1 of 6 (HOME -> via red): the operator's e-stop";
        let lines = wrap(text, 20);
        assert!(lines.iter().all(|l| l.chars().count() <= 20), "{lines:?}");
        assert_eq!(lines.join(" "), text);
    }

    #[test]
    fn fit_picks_the_first_that_fits_and_marks_a_cut() {
        let choices = ["long title".to_string(), "short".to_string()];
        assert_eq!(fit(&choices, 10), "long title");
        assert_eq!(fit(&choices, 6), "short");
        assert_eq!(fit(&choices, 3), "sh…");
    }

    #[test]
    fn a_scroll_stops_at_what_was_drawn_and_says_where_it_is() {
        let mut s = Scroll::default();
        assert_eq!(s.fit(6, 4), 0);
        s.by(5);
        assert_eq!(s.top(), 2);
        s.by(-1);
        assert_eq!(s.top(), 1);
        assert_eq!(position("rows", 0, 4, 6), "rows 1-4 of 6 ↓");
        assert_eq!(position("rows", 2, 4, 6), "rows 3-6 of 6 ↑");
        assert_eq!(position("rows", 0, 6, 6), "");
        let end = Scroll::at_end();
        assert_eq!(end.fit(30, 10), 20);
    }
}
