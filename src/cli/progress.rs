//! Progress of long work on stderr: a bar with its ETA on a terminal, else a
//! plain line at every tenth of the work (logs, CI, pipes).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

pub struct Progress {
    what: String,
    unit: String,
    total: u64,
    bar: Option<ProgressBar>,
    /// The tenth of the work whose plain line is said next.
    next_tenth: AtomicU64,
    started: Instant,
}

impl Progress {
    /// `total` steps of `what`, counted in `unit`s ("test episodes").
    pub fn new(what: &str, unit: &str, total: usize) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(total as u64);
            let template = format!("{what} {{bar:40.cyan/blue}} {{pos}}/{{len}} {unit}  {{msg}} [{{elapsed}} < {{eta}}]");
            b.set_style(ProgressStyle::with_template(&template).expect("a valid template"));
            b
        });
        Progress {
            what: what.into(),
            unit: unit.into(),
            total: total as u64,
            bar,
            next_tenth: AtomicU64::new(1),
            started: Instant::now(),
        }
    }

    /// `done` steps are done, and what is under way (for the bar's message).
    pub fn at(&self, done: usize, doing: &str) {
        let done = done as u64;
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(doing.to_string());
            return;
        }
        let tenth = done * 10 / self.total.max(1);
        let next = self.next_tenth.load(Ordering::SeqCst);
        if tenth >= next
            && self
                .next_tenth
                .compare_exchange(next, tenth + 1, Ordering::SeqCst, Ordering::SeqCst)
                .is_ok()
        {
            eprintln!("{}", self.line(done, doing));
        }
    }

    /// The plain line: how far, how long, how long left.
    fn line(&self, done: u64, doing: &str) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = if done > 0 {
            format!(
                ", about {:.0} s left",
                elapsed * (self.total - done.min(self.total)) as f64 / done as f64
            )
        } else {
            String::new()
        };
        let doing = if doing.is_empty() {
            String::new()
        } else {
            format!(" ({doing})")
        };
        format!(
            "{}: {done}/{} {} ({:.0} %){doing}, {elapsed:.0} s{left}",
            self.what,
            self.total,
            self.unit,
            100.0 * done as f64 / self.total.max(1) as f64
        )
    }

    /// The work is over: the bar goes.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_lines_come_once_per_tenth_with_what_is_left() {
        let p = Progress {
            bar: None,
            ..Progress::new("eval", "steps", 20)
        };
        let line = p.line(5, "test episodes");
        assert!(
            line.starts_with("eval: 5/20 steps (25 %) (test episodes), "),
            "{line}"
        );
        assert!(line.contains("s left"), "{line}");
        // A tenth is said once: after 2 of 20, the next line is at 4.
        p.at(2, "");
        assert_eq!(p.next_tenth.load(Ordering::SeqCst), 2);
        p.at(3, "");
        assert_eq!(p.next_tenth.load(Ordering::SeqCst), 2);
        p.at(20, "");
        assert_eq!(p.next_tenth.load(Ordering::SeqCst), 11);
    }
}
