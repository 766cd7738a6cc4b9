//! Why the core did not do what a view asked: one type, rendered to words in
//! one place (`Display`), for the console's message area and the page's errors.

use std::fmt;

/// The part of the core a refused request was for (a view shows the refusal
/// there: the page's stack panel, its probe panel).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Task {
    /// A run, by name.
    Run(String),
    Evaluation,
    Probe,
    Stack,
    Scan,
}

impl Task {
    pub fn name(&self) -> &str {
        match self {
            Task::Run(name) => name,
            Task::Evaluation => "evaluation",
            Task::Probe => "probe",
            Task::Stack => "stack",
            Task::Scan => "scan",
        }
    }
}

/// A request refused: nothing of it was done.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub task: Task,
    /// Why not (names the input, its value and what was expected).
    pub why: String,
    /// What to do instead, when there is something.
    pub todo: Option<String>,
}

impl Refusal {
    pub fn new(task: Task, why: impl Into<String>) -> Refusal {
        Refusal {
            task,
            why: why.into(),
            todo: None,
        }
    }

    pub fn todo(self, todo: impl Into<String>) -> Refusal {
        Refusal {
            todo: Some(todo.into()),
            ..self
        }
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.task.name(), self.why)?;
        match &self.todo {
            Some(todo) => write!(f, "; {todo}"),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_reads_task_why_and_what_to_do() {
        let r = Refusal::new(Task::Stack, "a plan is running").todo("stop it (e-stop) first");
        assert_eq!(
            r.to_string(),
            "stack: a plan is running; stop it (e-stop) first"
        );
        assert_eq!(
            Refusal::new(Task::Scan, "no scan checked").to_string(),
            "scan: no scan checked"
        );
    }
}
