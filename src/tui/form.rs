//! A small modal form: labelled text fields, one focused, checked on submit.

#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub label: &'static str,
    pub value: String,
    /// What the field expects, shown beside it.
    pub hint: &'static str,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormKind {
    /// Start runs: agent, seeds, episodes, preset.
    NewRun,
    /// Change the selected run's hyperparameters.
    Hyper,
    /// Follow run directories on disk.
    Open,
    /// Type the probe's goal and obstacle.
    Probe,
    /// Type a stacking object's position.
    StackEdit,
    /// Mark the runs the Train chart compares.
    Filter,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Form {
    pub kind: FormKind,
    pub title: String,
    pub fields: Vec<Field>,
    pub focus: usize,
    /// Why the last submit was refused, and the field it is about (shown beside it).
    pub error: Option<String>,
    pub error_at: usize,
    /// The values it opened with.
    initial: Vec<String>,
}

impl Form {
    pub fn new(kind: FormKind, title: impl Into<String>, fields: Vec<Field>) -> Form {
        Form {
            kind,
            title: title.into(),
            initial: fields.iter().map(|f| f.value.clone()).collect(),
            fields,
            focus: 0,
            error: None,
            error_at: 0,
        }
    }

    /// The field's value if it differs from the one the form opened with.
    pub fn changed(&self, label: &str) -> Option<&str> {
        let i = self.fields.iter().position(|f| f.label == label)?;
        let value = self.fields[i].value.trim();
        (value != self.initial[i].trim()).then_some(value)
    }

    /// A refused submit: the error goes beside the field it names (by its
    /// label, as every message here starts), else beside the focused one.
    pub fn refuse(&mut self, error: String) {
        let named = self.fields.iter().position(|f| {
            error
                .strip_prefix(f.label)
                .is_some_and(|rest| rest.starts_with([' ', ':']))
        });
        self.error_at = named.unwrap_or(self.focus);
        self.error = Some(error);
    }

    pub fn next(&mut self) {
        self.focus = (self.focus + 1) % self.fields.len();
    }

    pub fn previous(&mut self) {
        self.focus = (self.focus + self.fields.len() - 1) % self.fields.len();
    }

    pub fn type_char(&mut self, c: char) {
        self.fields[self.focus].value.push(c);
    }

    pub fn backspace(&mut self) {
        self.fields[self.focus].value.pop();
    }

    pub fn value(&self, label: &str) -> &str {
        self.fields
            .iter()
            .find(|f| f.label == label)
            .map_or("", |f| f.value.trim())
    }
}

pub fn field(label: &'static str, value: impl Into<String>, hint: &'static str) -> Field {
    Field {
        label,
        value: value.into(),
        hint,
    }
}

/// "1", "1-3", "1,4,7" or a mix: the seeds, in order, without repeats.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let bad = |part: &str| format!("seeds {text:?}: {part:?} is not a seed or a range like 1-10");
    let mut seeds = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (lo, hi) = match part.split_once('-') {
            Some((a, b)) => (
                a.trim().parse::<u64>().map_err(|_| bad(part))?,
                b.trim().parse::<u64>().map_err(|_| bad(part))?,
            ),
            None => {
                let s = part.parse::<u64>().map_err(|_| bad(part))?;
                (s, s)
            }
        };
        if hi < lo || hi - lo >= 100 {
            return Err(format!(
                "seeds {text:?}: range {part:?} must rise and hold at most 100 seeds"
            ));
        }
        for s in lo..=hi {
            if !seeds.contains(&s) {
                seeds.push(s);
            }
        }
    }
    if seeds.is_empty() {
        return Err(format!("seeds {text:?}: expected at least one seed"));
    }
    Ok(seeds)
}

/// A number typed in a field; blank is `None`.
pub fn parse_optional(label: &str, text: &str) -> Result<Option<f64>, String> {
    if text.is_empty() {
        return Ok(None);
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        _ => Err(format!("{label} {text:?}: expected a number")),
    }
}

/// "x, y, z" in metres.
pub fn parse_point(label: &str, text: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let bad = || format!("{label} {text:?}: expected three numbers x, y, z in metres");
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut p = [0.0; 3];
    for (v, s) in p.iter_mut().zip(parts) {
        *v = s
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(bad)?;
    }
    Ok(p)
}

/// A probe's point: "x, y, z" within the workspace the core accepts.
pub fn parse_probe_point(label: &str, text: &str) -> Result<[f64; 3], String> {
    let p = parse_point(label, text)?;
    let w = crate::rl::config::limits::WORKSPACE;
    if p.iter().any(|v| v.abs() > w) {
        return Err(format!(
            "{label} {text:?}: expected each of x, y, z within {w} m of the robot base"
        ));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_as_lists_and_ranges() {
        assert_eq!(parse_seeds("1").unwrap(), [1]);
        assert_eq!(parse_seeds("1-3, 7,2").unwrap(), [1, 2, 3, 7]);
        assert!(parse_seeds("").unwrap_err().contains("at least one"));
        assert!(parse_seeds("3-1").unwrap_err().contains("must rise"));
        assert!(parse_seeds("a").unwrap_err().contains("\"a\""));
        assert!(parse_seeds("1-1000").is_err());
    }

    #[test]
    fn points_and_numbers_parse_or_say_what_was_expected() {
        assert_eq!(
            parse_point("goal", "0.3, 0.2,0.1").unwrap(),
            [0.3, 0.2, 0.1]
        );
        assert!(parse_point("goal", "0.3,0.2")
            .unwrap_err()
            .contains("three numbers"));
        assert!(parse_point("goal", "0.3,0.2,nan").is_err());
        assert_eq!(parse_optional("lambda_bc", "").unwrap(), None);
        assert_eq!(parse_optional("lambda_bc", "0.5").unwrap(), Some(0.5));
        assert!(parse_optional("lambda_bc", "x")
            .unwrap_err()
            .contains("expected a number"));
    }

    #[test]
    fn focus_wraps_and_typing_edits_the_focused_field() {
        let mut f = Form::new(
            FormKind::Open,
            "t",
            vec![field("a", "", ""), field("b", "1", "")],
        );
        f.previous();
        assert_eq!(f.focus, 1);
        f.type_char('2');
        f.next();
        f.type_char('x');
        f.backspace();
        f.backspace();
        assert_eq!(f.value("b"), "12");
        assert_eq!(f.value("a"), "");
    }
}
