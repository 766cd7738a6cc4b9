//! Names with help: what a mistyped name could have meant.

/// "expected one of a, b, c (did you mean b?)": the names, and the nearest to
/// `given` when it is a likely typo (at most two edits, or a third of it).
pub fn expected_one_of(given: &str, names: &[&str]) -> String {
    let list = names.join(", ");
    match nearest(given, names) {
        Some(n) => format!("expected one of {list} (did you mean {n}?)"),
        None => format!("expected one of {list}"),
    }
}

/// The name fewest edits from `given`, if close enough to be a typo.
pub fn nearest<'a>(given: &str, names: &[&'a str]) -> Option<&'a str> {
    let most = 2.max(given.chars().count() / 3);
    names
        .iter()
        .map(|n| (edits(given, n), *n))
        .filter(|(d, _)| *d <= most)
        .min_by_key(|(d, _)| *d)
        .map(|(_, n)| n)
}

/// Levenshtein distance, in characters.
fn edits(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (diagonal + usize::from(ca != *cb))
                .min(above + 1)
                .min(row[j] + 1);
            diagonal = above;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_typo_gets_the_nearest_name_and_junk_only_the_list() {
        let names = ["paper", "quick", "robot", "reference-code"];
        assert_eq!(edits("quikc", "quick"), 2);
        assert_eq!(nearest("quikc", &names), Some("quick"));
        assert_eq!(nearest("robto", &names), Some("robot"));
        assert_eq!(nearest("referenc-cod", &names), Some("reference-code"));
        assert_eq!(nearest("zzzzzz", &names), None);
        assert_eq!(
            expected_one_of("quikc", &names),
            "expected one of paper, quick, robot, reference-code (did you mean quick?)"
        );
        assert_eq!(
            expected_one_of("/tmp/x.toml", &names),
            "expected one of paper, quick, robot, reference-code"
        );
    }
}
